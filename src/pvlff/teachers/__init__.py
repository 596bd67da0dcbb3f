"""Frozen 2D teachers: dense vision-language features, text encoders, class-agnostic masks."""
