"""Built-in procedural indoor scenes: rooms of box-part furniture, ray cast analytically."""
