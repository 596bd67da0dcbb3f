"""Readers from scene layouts on disk into `data_modules.scene.Scene`."""
