"""Eye Servo's code: ``servo`` (the mathematics, numpy only) and ``rig`` (Blender glue)."""
