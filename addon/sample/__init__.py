"""The sample humanoid that ships with the add-on (Add > Armature > Eye Servo Humanoid), and that the
sample scenes, tests and benchmarks build (``sample_scenes/humanoid.py`` is this module)."""
