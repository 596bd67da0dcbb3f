"""Scene data for pvlff: the Scene type, readers of scene layouts, and the procedural scenes."""
