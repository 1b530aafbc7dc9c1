"""The third-party humanoids of ``tests/third_party_rigs.py`` in Blender: each imported with Blender's
own importer, and where its face truly looks, told from the asset itself (its toes, or its face
texture), not by the add-on's rules."""

import os
import sys

import bpy
import numpy as np
import pytest

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
import third_party_rigs  # noqa: E402  (tests/third_party_rigs.py: no bpy)

#: name: (importer, importer options, how the truth is told, bones setup should find (eye, root),
#: where it should put the camera)
RIGS = {
    "cmu_01_01": ("bvh", {"global_scale": 0.056}, "toes", ("Head", "LowerBack"), "at the eyes estimated from the stature"),
    "cmu_boxing": ("bvh", {"global_scale": 0.01}, "toes", ("Head", "Ab"), "at the eyes estimated from the stature"),
    "bcn_epileptic": ("gltf", {}, "toes", ("B_Neck", "B_Spine1"), "between the eye bones"),
    "minetest": ("gltf", {}, "face_texture", ("Head", "Body"), "at the eyes estimated in the head's mesh"),
    "soma_usd": ("usd", {}, "toes", ("Head", "Spine1"), "between the eye bones"),
    "soma_bvh": ("bvh", {"global_scale": 0.01}, "toes", ("Head", "Spine1"), "between the eye bones"),
}

#: the Minetest player's skin: the face is the 8 x 8 pixels at (8, 8) of the 64 x 32 texture
FACE_PIXELS = ((8, 16), (8, 16), (64, 32))


def rig_path(name):
    """The fetched file of rig ``name``, or a skip saying why there is none."""
    found = third_party_rigs.fetched()
    if found is None and not getattr(bpy.app, "binary_path", ""):
        found = third_party_rigs.fetch()               # with the wheel, fetch here; a real Blender can't
    if found is None:
        pytest.skip("the third-party rigs were not fetched: run python tests/third_party_rigs.py first")
    entry = found.get(name, {"missing": f"{name} is not among the fetched rigs"})
    if "missing" in entry:
        pytest.skip(f"{name}: {entry['missing']}")
    if not os.path.exists(entry["path"]):
        pytest.skip(f"{name}: {entry['path']} is missing")
    return entry["path"]


def import_rig(name):
    """Rig ``name`` imported into the current (empty) scene: its armature object."""
    import addon_utils
    importer, options = RIGS[name][:2]
    path = rig_path(name)
    if importer == "usd" and not getattr(bpy.app.build_options, "usd", True):
        pytest.skip(f"{name}: this Blender was built without USD (Debian's Blender is)")
    if importer == "bvh":
        addon_utils.enable("io_anim_bvh", default_set=True)
        bpy.ops.import_anim.bvh(filepath=path, rotate_mode="NATIVE", update_scene_fps=True,
                                update_scene_duration=True, **options)
    elif importer == "gltf":
        addon_utils.enable("io_scene_gltf2", default_set=True)
        bpy.ops.import_scene.gltf(filepath=path, **options)
    elif importer == "usd":
        bpy.ops.wm.usd_import(filepath=path, **options)
    armatures = [o for o in bpy.context.scene.objects if o.type == "ARMATURE"]
    assert len(armatures) == 1, armatures
    return armatures[0]


def top_object(obj):
    """The topmost ancestor of ``obj`` (an importer's empty, or ``obj``)."""
    while obj.parent is not None:
        obj = obj.parent
    return obj


def true_forward(name, armature):
    """Where the face of rig ``name`` looks in the world at the current frame (a horizontal unit vector)."""
    truth = RIGS[name][2]
    world = np.array(armature.matrix_world)
    if truth == "toes":                               # the feet point forward: ankle -> toe tip
        forward = np.zeros(3)
        for bone in armature.pose.bones:
            if "toe" in bone.name.lower() and not bone.children:
                heel = bone.parent.parent if "base" in bone.parent.name.lower() else bone.parent
                forward += (world @ np.append(bone.tail, 1.0))[:3] - (world @ np.append(heel.head, 1.0))[:3]
    else:                                             # the face: the head polygons whose texture is the face
        (u0, u1), (v0, v1), (width, height) = FACE_PIXELS
        forward = np.zeros(3)
        for mesh in (o for o in bpy.context.scene.objects if o.type == "MESH"):
            evaluated = mesh.evaluated_get(bpy.context.evaluated_depsgraph_get())
            data = evaluated.data
            uv = data.uv_layers.active.data
            normal_matrix = np.array(evaluated.matrix_world.to_3x3().inverted().transposed())
            for polygon in data.polygons:
                u = np.mean([uv[i].uv[0] for i in polygon.loop_indices]) * width
                v = (1.0 - np.mean([uv[i].uv[1] for i in polygon.loop_indices])) * height
                if u0 < u < u1 and v0 < v < v1:
                    forward += normal_matrix @ np.array(polygon.normal) * polygon.area
    forward[2] = 0.0
    assert np.linalg.norm(forward) > 1e-9, f"{name}: no truth found"
    return forward / np.linalg.norm(forward)
