"""Blender glue: the only code that reads the scene into arrays and writes poses and keys back."""
