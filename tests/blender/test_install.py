"""The built extension zip: Blender's own tool validates and builds it, and a fresh Blender
session installs it from disk and bakes with it (as ``bl_ext.user_default.eye_servo``)."""

import glob
import os
import subprocess
import sys
import tempfile

import bpy

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

SESSION = r'''
import sys, bpy
sys.path.insert(0, {tests!r})
bpy.ops.extensions.package_install_files(filepath={zip!r}, repo="user_default", enable_on_install=True)
import importlib
module = importlib.import_module("bl_ext.user_default.eye_servo")
assert hasattr(bpy.ops.eye_servo, "bake"), "operators not registered"
from rigs import rig_with_ball
from bpy_extras.object_utils import world_to_camera_view
scene = bpy.context.scene
for obj in list(scene.objects):
    bpy.data.objects.remove(obj)
armature, camera, ball = rig_with_ball(scene)
assert bpy.ops.eye_servo.bake(frame_start=1, frame_end=60) == {{"FINISHED"}}
scene.frame_set(60)
v = world_to_camera_view(scene, camera, ball.matrix_world.translation)
assert abs(v.x - 0.5) < 1e-3 and abs(v.y - 0.5) < 1e-3, (v.x, v.y)
print("INSTALLED-OK", module.__name__)
'''


def extension_cli():
    scripts = bpy.utils.system_resource("SCRIPTS")
    found = glob.glob(os.path.join(scripts, "addons_core", "bl_pkg", "cli", "blender_ext.py"))
    assert found, f"Blender's extension tool is not under {scripts}"
    return found[0]


def blender_command(script_path):
    if bpy.app.binary_path and not bpy.app.binary_path.endswith(".so"):
        return [bpy.app.binary_path, "--background", "--factory-startup", "--python-exit-code", "1", "--python", script_path]
    return [sys.executable, script_path]     # the bpy wheel: Blender is a Python module


def python_for_cli():
    return sys.executable if not bpy.app.binary_path else (getattr(sys, "_base_executable", None) or "python3")


def test_validate_build_install_and_bake():
    with tempfile.TemporaryDirectory() as work:
        cli = extension_cli()
        runner = [bpy.app.binary_path, "--background", "--factory-startup", "--command", "extension"] \
            if bpy.app.binary_path else [sys.executable, cli]
        validated = subprocess.run(runner + ["validate", ROOT], capture_output=True, text=True)
        assert validated.returncode == 0 and "Success" in validated.stdout + validated.stderr, validated.stdout + validated.stderr
        out = os.path.join(work, "dist")
        os.makedirs(out)
        built = subprocess.run(runner + ["build", "--source-dir", ROOT, "--output-dir", out], capture_output=True, text=True)
        assert built.returncode == 0, built.stdout + built.stderr
        zips = glob.glob(os.path.join(out, "*.zip"))
        assert len(zips) == 1
        import zipfile
        names = zipfile.ZipFile(zips[0]).namelist()
        assert "blender_manifest.toml" in names and "__init__.py" in names and "addon/servo/law.py" in names
        assert not any(n.startswith(("tests/", "bench/", ".venv", ".git/")) for n in names)
        script = os.path.join(work, "session.py")
        with open(script, "w") as handle:
            handle.write(SESSION.format(tests=os.path.join(ROOT, "tests", "blender"), zip=zips[0]))
        env = dict(os.environ, HOME=work, BLENDER_USER_RESOURCES=os.path.join(work, "user"))
        env.pop("PYTHONPATH", None)
        run = subprocess.run(blender_command(script), capture_output=True, text=True, env=env, cwd=work, timeout=300)
        assert run.returncode == 0 and "INSTALLED-OK bl_ext.user_default.eye_servo" in run.stdout, run.stdout[-3000:] + run.stderr[-3000:]
