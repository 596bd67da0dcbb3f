"""Table III and the per-scene tables of a pvlff-train multirun."""
