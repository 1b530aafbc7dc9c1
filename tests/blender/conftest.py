"""Blender-side tests: need ``bpy`` (the PyPI wheel, or a real Blender running pytest)."""

import os
import sys

import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
if HERE not in sys.path:
    sys.path.insert(0, HERE)      # the helpers of this folder (``import rigs``)

bpy = pytest.importorskip("bpy", reason="these tests run inside Blender or with the bpy wheel")


#: A CMU motion-capture clip from Debian's assimp-testmodels (``make mocap`` installs it).
CLIP = "/usr/share/assimp/models/BVH/01_01.bvh"


@pytest.fixture
def rigify():
    """Blender's bundled Rigify, enabled for one test (the bpy 4.2 module crashes at exit if it is left on)."""
    import addon_utils
    addon_utils.enable("rigify", default_set=True)
    yield
    addon_utils.disable("rigify", default_set=True)


@pytest.fixture
def bvh(empty_scene):
    """The CMU clip imported (BVH importer, 0.056 scale, the clip's fps): its armature."""
    if not os.path.exists(CLIP):
        pytest.skip(f"{CLIP} is missing: install Debian's assimp-testmodels (make mocap)")
    import addon_utils
    addon_utils.enable("io_anim_bvh", default_set=True)
    bpy.ops.import_anim.bvh(filepath=CLIP, global_scale=0.056, rotate_mode="NATIVE", update_scene_fps=True,
                            update_scene_duration=True)
    yield bpy.context.active_object
    addon_utils.disable("io_anim_bvh", default_set=True)


@pytest.fixture
def empty_scene():
    """A fresh, empty factory scene."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    return bpy.context.scene


ROOT = os.path.dirname(os.path.dirname(HERE))


def import_addon():
    """The repository imported as the package ``eye_servo`` (as Blender imports an extension)."""
    import importlib
    import tempfile
    if "eye_servo" in sys.modules:
        return sys.modules["eye_servo"]
    folder = tempfile.mkdtemp(prefix="eye_servo_pkg_")
    os.symlink(ROOT, os.path.join(folder, "eye_servo"))
    sys.path.insert(0, folder)
    return importlib.import_module("eye_servo")


@pytest.fixture(scope="session", autouse=True)
def addon():
    """The add-on, registered for the whole Blender test session."""
    module = import_addon()
    module.register()
    yield module
    module.unregister()


# The bpy 4.2 module (PyPI wheel) crashes when Python exits if some classes were ever
# registered (Rigify's, or a PointerProperty with a poll callback), after every test has run
# and been reported. Leave at once with pytest's own exit status instead of going through
# that teardown; Blender 4.3+ and real Blender binaries exit normally.
_EXIT_STATUS = {}


def _exit_crashes():
    return not bpy.app.binary_path and bpy.app.version < (4, 3, 0)


def pytest_sessionfinish(session, exitstatus):
    _EXIT_STATUS["status"] = int(exitstatus)


def pytest_unconfigure(config):
    if _exit_crashes() and "status" in _EXIT_STATUS:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(_EXIT_STATUS["status"])
