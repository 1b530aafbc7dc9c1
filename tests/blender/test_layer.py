"""``addon.rig.layer``: the gaze as an NLA layer (Combine) over motion that is already there.

The motion is the CMU clip 01_01 (a child jumping forward and turning round, 2,752 frames
at 120 fps) from Debian's ``assimp-testmodels`` (``apt-get install assimp-testmodels``),
imported with Blender's bundled BVH importer. Checked: the evaluated pose with the gaze
track on is base and layer combined (against the same channels set on an unanimated copy
of the armature), with the track muted it is the base pose bit for bit, and the base
action's keys are bit for bit what the importer wrote.
"""

import os

import addon_utils
import bpy
import numpy as np
import pytest
from mathutils import Euler, Matrix, Quaternion

from addon.rig import layer as gaze
from addon.rig.errors import RigError
from addon.rig.keys import channel_key_state, fcurves_of

CLIP = "/usr/share/assimp/models/BVH/01_01.bvh"
#: The CMU skeleton from the hips up to the head (Spine1 is a zero-length joint).
CHAIN = ("LowerBack", "Spine", "Spine1", "Neck", "Neck1", "Head")
FRAMES = np.arange(100.0, 161.0)
SLOTTED = hasattr(bpy.types, "ActionSlot")

needs_clip = pytest.mark.skipif(
    not os.path.exists(CLIP),
    reason=f"needs the CMU motion-capture clip {CLIP} (Debian: apt-get install assimp-testmodels)")


@pytest.fixture
def bvh_importer(empty_scene):
    """Blender's bundled BVH importer, enabled for one test."""
    addon_utils.enable("io_anim_bvh", default_set=True)
    yield
    addon_utils.disable("io_anim_bvh", default_set=True)


def import_clip(rotate_mode):
    result = bpy.ops.import_anim.bvh(filepath=CLIP, rotate_mode=rotate_mode, global_scale=0.056,
                                     frame_start=1, use_fps_scale=False, update_scene_fps=False,
                                     update_scene_duration=False)
    assert result == {"FINISHED"}
    armature = bpy.context.active_object
    assert armature.type == "ARMATURE" and armature.animation_data.action is not None
    return armature


def rotation_path(pose_bone):
    return f'pose.bones["{pose_bone.name}"].' + {
        "QUATERNION": "rotation_quaternion", "AXIS_ANGLE": "rotation_axis_angle"}.get(
            pose_bone.rotation_mode, "rotation_euler")


def evaluated(armature, frame):
    """(channels {attribute: (bones, n) float32}, matrices (bones, 4, 4)) of the evaluated pose."""
    scene = bpy.context.scene
    scene.frame_set(int(frame))
    bones = armature.evaluated_get(bpy.context.evaluated_depsgraph_get()).pose.bones
    channels = {}
    for attribute, width in (("location", 3), ("rotation_euler", 3), ("rotation_quaternion", 4),
                             ("rotation_axis_angle", 4), ("scale", 3)):
        values = np.empty(len(bones) * width, dtype=np.float32)
        bones.foreach_get(attribute, values)
        channels[attribute] = values.reshape(-1, width)
    return channels, pose_matrices(bones)


def pose_matrices(bones):
    """(bones, 4, 4) float32 armature-space matrices, rows as ``np.array(Matrix)`` gives them."""
    matrices = np.empty(len(bones) * 16, dtype=np.float32)
    bones.foreach_get("matrix", matrices)           # column after column
    return matrices.reshape(-1, 4, 4).transpose(0, 2, 1)


def reference_pose(reference, channels, overrides):
    """Matrices of the unanimated copy posed with ``channels``, chain rotations ``overrides``."""
    bones = reference.pose.bones
    for attribute, values in channels.items():
        values = values.astype(np.float64)
        for name, value in overrides.get(attribute, {}).items():
            values[bones.find(name)] = value
        bones.foreach_set(attribute, values.ravel())
    reference.update_tag()
    bpy.context.view_layer.update()
    return pose_matrices(bones)


def gaze_totals(armature, paths, base, frames):
    """What the servo might want: the base turned by a smooth look around, per chain bone.

    Each bone's basis rotation becomes ``base @ R(t)`` (R about a tilted axis, up to ~17
    degrees), written in the bone's own rotation mode, continuous with the base.
    """
    totals = np.empty_like(base)
    column = 0
    for index, name in enumerate(CHAIN):
        mode = armature.pose.bones[name].rotation_mode
        width = 4 if mode in ("QUATERNION", "AXIS_ANGLE") else 3
        for row, frame in enumerate(frames):
            b = base[row, column:column + width]
            angle = 0.3 * np.sin(0.05 * frame + index)
            turn = Matrix.Rotation(angle, 3, (0.3 * index - 0.5, 1.0, 0.4))
            if mode == "QUATERNION":
                q = Quaternion(b).normalized() @ turn.to_quaternion()
                q.make_compatible(Quaternion(b))
                totals[row, column:column + width] = q
            else:
                m = Euler(b, mode).to_matrix() @ turn
                totals[row, column:column + width] = m.to_euler(mode, Euler(b, mode))
        column += width
    return totals


def quaternion_close(a, b, atol):
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    return min(np.abs(a - b).max(), np.abs(a + b).max()) <= atol


#: Largest differences allowed: matrices of every bone against the same channels set on an
#: unanimated copy, and the chain's channels against the totals wanted.
TOLERANCE = {"matrix": 1e-5, "channel": 1e-6}
#: Blender's quaternion Combine takes each quaternion's angle from acos(w) in float32
#: (``pow_qt_fl_normalized``, even at influence 1), so a near-identity rotation moves by up
#: to ~1e-3 rad. It hits the layer's offsets with blend Combine, and the clip's own
#: quaternions whenever the clip is the active action in Combine (measured on this clip and
#: range: Combine 9.6e-6 / 2.0e-5, Add over the active clip 2.2e-6 / 6.5e-6, Add over the
#: pushed-down clip 3.0e-7 / 2.4e-7; Euler: 1.5e-8 / 1.2e-7 in every arrangement).
QUATERNION_TOLERANCE = {("COMBINE", "active"): {"matrix": 1e-4, "channel": 5e-5},
                        ("ADD", "active"): {"matrix": 1e-5, "channel": 1e-5}}


@needs_clip
@pytest.mark.parametrize("rotate_mode", ["NATIVE", "QUATERNION"])
@pytest.mark.parametrize("blend,arrangement", [("COMBINE", "active"), ("ADD", "active"), ("ADD", "pushed")])
def test_gaze_layer_over_the_cmu_clip(bvh_importer, rotate_mode, blend, arrangement):
    armature = import_clip(rotate_mode)
    anim = armature.animation_data
    base_action = anim.action
    base_slot = anim.action_slot if SLOTTED else None
    mode = "ZYX" if rotate_mode == "NATIVE" else "QUATERNION"
    width = 4 if mode == "QUATERNION" else 3
    assert all(armature.pose.bones[name].rotation_mode == mode for name in CHAIN)
    before_keys = channel_key_state(armature)
    bones = len(armature.pose.bones)
    assert len(before_keys) == 3 + width * bones          # the hips location, every rotation
    checked = list(FRAMES[::15]) + [1.0, 2752.0]
    before = {f: evaluated(armature, f) for f in checked}

    paths = [rotation_path(armature.pose.bones[name]) for name in CHAIN]
    attribute = paths[0].rsplit(".", 1)[1]
    if arrangement == "pushed":
        base_track = gaze.push_down_base(armature)
        assert anim.action is None and base_track.strips[0].action == base_action
        for f, (channels, matrices) in before.items():        # nothing changed
            now_channels, now_matrices = evaluated(armature, f)
            assert np.array_equal(now_matrices, matrices)
    base = gaze.base_channels(armature, paths, FRAMES)
    # the base values are the clip's, equal to the evaluated pose bit for bit
    for f in FRAMES[::15]:
        row = int(f - FRAMES[0])
        for i, name in enumerate(CHAIN):
            expected = before[f][0][attribute][armature.pose.bones.find(name)]
            assert np.array_equal(base[row, i * width:(i + 1) * width].astype(np.float32), expected)
    totals = gaze_totals(armature, paths, base, FRAMES)
    layer, values = gaze.key_totals(armature, paths, FRAMES, totals, base=base, blend=blend)

    # the arrangement: the gaze track on top, its strip playing the gaze action over the range
    assert layer.action.name == f"{armature.name} Gaze"
    assert anim.nla_tracks[len(anim.nla_tracks) - 1] == layer.track and layer.track.name == "Eye Servo Gaze"
    assert layer.strip.blend_type == blend and layer.strip.action == layer.action
    assert (layer.strip.frame_start, layer.strip.frame_end) == (FRAMES[0], FRAMES[-1])
    if SLOTTED:
        assert layer.slot is not None and layer.strip.action_slot == layer.slot
    if arrangement == "active":     # the clip still the active action, in Combine, same slot
        assert anim.action == base_action and anim.action_blend_type == "COMBINE"
        assert not SLOTTED or anim.action_slot == base_slot
        assert len(anim.nla_tracks) == 1
    else:
        assert anim.action is None and len(anim.nla_tracks) == 2
    assert gaze.combine_below(armature, paths) == [arrangement == "active"] * len(paths)
    assert gaze.gaze_layer(armature, create=False) == layer
    # the layer's keys are its values, one per frame
    state = gaze.layer_key_state(armature)
    assert len(state) == len(values[0])
    frames_read, first = gaze.read_layer_keys(armature, paths[0], 0)
    np.testing.assert_array_equal(frames_read, FRAMES)
    np.testing.assert_array_equal(first, values[:, 0].astype(np.float32))

    reference = armature.copy()
    reference.animation_data_clear()
    bpy.context.scene.collection.objects.link(reference)
    worst_matrix = worst_channel = 0.0
    for f in FRAMES[::5]:
        row = int(f - FRAMES[0])
        channels, matrices = evaluated(armature, f)
        for i, name in enumerate(CHAIN):         # the chain shows the totals wanted
            got = channels[attribute][armature.pose.bones.find(name)]
            want = totals[row, i * width:(i + 1) * width]
            error = np.abs(got - want).max()
            if mode == "QUATERNION":
                error = min(error, np.abs(got + want).max())
            worst_channel = max(worst_channel, float(error))
        with gaze.gaze_muted(armature):
            base_now, _ = evaluated(armature, f)
        overrides = {attribute: {name: totals[row, i * width:(i + 1) * width] for i, name in enumerate(CHAIN)}}
        expected = reference_pose(reference, base_now, overrides)
        worst_matrix = max(worst_matrix, float(np.abs(matrices - expected).max()))
    tolerance = QUATERNION_TOLERANCE.get((blend, arrangement), TOLERANCE) if mode == "QUATERNION" else TOLERANCE
    print(f"\n{rotate_mode} {blend} {arrangement}: worst chain channel {worst_channel:.2e}, "
          f"worst matrix {worst_matrix:.2e}")
    assert worst_channel < tolerance["channel"], worst_channel
    assert worst_matrix < tolerance["matrix"], worst_matrix

    # the head really turned: the layer is not nothing
    _, on = evaluated(armature, FRAMES[0] + 30)
    with gaze.gaze_muted(armature):
        _, off = evaluated(armature, FRAMES[0] + 30)
    head = armature.pose.bones.find("Head")
    assert np.abs(on[head, :3, :3] - off[head, :3, :3]).max() > 0.05

    # muted: the base pose, bit for bit, at every checked frame (in and out of the range)
    layer.track.mute = True
    for f, (channels, matrices) in before.items():
        now_channels, now_matrices = evaluated(armature, f)
        assert np.array_equal(now_matrices, matrices)
        for name in channels:
            assert np.array_equal(now_channels[name], channels[name])
    layer.track.mute = False
    for f in (FRAMES[0], 1.0):
        pose = gaze.base_pose_at(armature, f)
        assert set(pose) == {b.name for b in armature.pose.bones} and not layer.track.mute
        np.testing.assert_array_equal(np.array([pose[b.name] for b in armature.pose.bones], dtype=np.float32),
                                      before[f][1])

    # the clip's keys: bit for bit what the importer wrote
    after_keys = channel_key_state(gaze._ActionTarget(base_action, base_slot))
    assert after_keys.keys() == before_keys.keys()
    for channel, keys in before_keys.items():
        assert np.array_equal(after_keys[channel], keys), channel

    # removing the layer gives the arrangement back
    assert gaze.remove_gaze_layer(armature)
    assert gaze.gaze_layer(armature, create=False) is None
    if arrangement == "active":
        assert anim.action_blend_type == "REPLACE" and len(anim.nla_tracks) == 0
    channels, matrices = evaluated(armature, FRAMES[0])
    assert np.array_equal(matrices, before[FRAMES[0]][1])


def small_rig(scene):
    """Bones e (Euler XZY), q (quaternion), a (axis-angle) in a chain, each keyed at 1..21."""
    data = bpy.data.armatures.new("Small")
    armature = bpy.data.objects.new("Small", data)
    scene.collection.objects.link(armature)
    bpy.context.view_layer.objects.active = armature
    bpy.ops.object.mode_set(mode="EDIT")
    parent = None
    for i, name in enumerate("eqa"):
        bone = data.edit_bones.new(name)
        bone.head, bone.tail = (0, 0.1 * i, i), (0.2, 0, i + 1)
        bone.parent = parent
        parent = bone
    bpy.ops.object.mode_set(mode="OBJECT")
    bones = armature.pose.bones
    bones["e"].rotation_mode, bones["q"].rotation_mode, bones["a"].rotation_mode = "XZY", "QUATERNION", "AXIS_ANGLE"
    rng = np.random.default_rng(7)
    for frame in range(1, 22, 4):
        bones["e"].rotation_euler = rng.normal(size=3)
        bones["e"].location = rng.normal(size=3) * 0.1
        q = rng.normal(size=4)
        bones["q"].rotation_quaternion = q / np.linalg.norm(q)
        axis = rng.normal(size=3)
        bones["a"].rotation_axis_angle = (rng.normal(), *(axis / np.linalg.norm(axis)))
        for name, path in (("e", "rotation_euler"), ("e", "location"), ("q", "rotation_quaternion"),
                           ("a", "rotation_axis_angle")):
            bones[name].keyframe_insert(path, frame=frame, group=name)
    return armature


SMALL_PATHS = ['pose.bones["e"].rotation_euler', 'pose.bones["e"].location',
               'pose.bones["q"].rotation_quaternion', 'pose.bones["a"].rotation_axis_angle']


def random_totals(base, seed=3):
    rng = np.random.default_rng(seed)
    totals = base + rng.normal(size=base.shape) * 0.3
    totals[:, 6:10] /= np.linalg.norm(totals[:, 6:10], axis=1, keepdims=True)
    totals[:, 11:14] /= np.linalg.norm(totals[:, 11:14], axis=1, keepdims=True)
    return totals


def evaluated_rows(armature, frames):
    rows = []
    for f in frames:
        bpy.context.scene.frame_set(int(f))
        ev = armature.evaluated_get(bpy.context.evaluated_depsgraph_get())
        rows.append([v for path in SMALL_PATHS for v in ev.path_resolve(path)])
    return np.array(rows)


def assert_rows_close(got, want):
    np.testing.assert_allclose(got[:, :6], want[:, :6], atol=2e-6)
    assert all(quaternion_close(g, w, 2e-6) for g, w in zip(got[:, 6:10], want[:, 6:10]))
    # axis-angle: the same rotation (the layer may key the equal (-angle, -axis))
    for g, w in zip(got[:, 10:], want[:, 10:]):
        rg = Matrix.Rotation(g[0], 3, g[1:]) if np.linalg.norm(g[1:]) else Matrix.Identity(3)
        rw = Matrix.Rotation(w[0], 3, w[1:])
        np.testing.assert_allclose(np.array(rg), np.array(rw), atol=2e-6)


@pytest.mark.parametrize("blend", ["ADD", "COMBINE"])
@pytest.mark.parametrize("arrangement", ["active action", "pushed down"])
def test_every_rotation_mode_in_either_arrangement(empty_scene, arrangement, blend):
    armature = small_rig(empty_scene)
    anim = armature.animation_data
    frames = np.arange(3.0, 20.0)
    base = gaze.base_channels(armature, SMALL_PATHS, frames)
    np.testing.assert_array_equal(base.astype(np.float32), evaluated_rows(armature, frames).astype(np.float32))
    if arrangement == "pushed down":
        action = anim.action
        anim.action = None
        track = anim.nla_tracks.new()
        track.strips.new("Walk", 1, action)
        assert gaze.base_channels(armature, SMALL_PATHS, frames).tolist() == base.tolist()
    totals = random_totals(base)
    layer, values = gaze.key_totals(armature, SMALL_PATHS, frames, totals, blend=blend)
    assert layer.strip.blend_type == blend
    below = arrangement == "active action"
    assert gaze.combine_below(armature, SMALL_PATHS) == [below] * 4
    modes = ["XZY", "LOCATION", "QUATERNION", "AXIS_ANGLE"]
    composed = gaze.compose_values(base, values, modes, below, blend=layer.strip.blend_type)
    np.testing.assert_allclose(composed[:, :6], totals[:, :6], atol=1e-12)
    assert all(quaternion_close(c, t, 1e-12) for c, t in zip(composed[:, 6:10], totals[:, 6:10]))
    assert_rows_close(evaluated_rows(armature, frames), totals)
    with gaze.gaze_muted(armature):
        np.testing.assert_array_equal(evaluated_rows(armature, frames).astype(np.float32), base.astype(np.float32))
    # the quaternion order matters: the other one would be wrong here
    wrong = gaze.compose_values(base, values, modes, not below, blend=layer.strip.blend_type)
    assert not all(quaternion_close(g, w, 1e-3) for g, w in zip(wrong[:, 6:10], totals[:, 6:10]))


def test_offsets_stay_continuous():
    frames = 50
    t = np.linspace(0, 1, frames)
    base = np.zeros((frames, 3))
    base[:, 0] = np.where(t < 0.5, 3.1, 3.1 - 2 * np.pi)      # the base's Euler X jumps a turn
    total = np.zeros((frames, 3))
    total[:, 0] = 3.1 + 0.1 * t                      # the total goes on smoothly
    offsets = gaze.offset_values(base, total, ["XYZ"])
    assert np.abs(np.diff(offsets[:, 0])).max() < 0.01
    np.testing.assert_allclose(np.array([Euler(o + b).to_matrix() for o, b in zip(offsets, base)]),
                               np.array([Euler(r).to_matrix() for r in total]), atol=1e-6)
    q = np.array([Quaternion((0, 0, 1), a) for a in np.linspace(0, 6, frames)])
    base_q = np.tile([1.0, 0, 0, 0], (frames, 1))
    layer = gaze.offset_values(base_q, q, ["QUATERNION"], blend="COMBINE")
    assert np.all(np.sum(layer[1:] * layer[:-1], axis=1) > 0)      # one hemisphere
    assert layer[0][0] > 0
    added = gaze.offset_values(base_q, q, ["QUATERNION"], blend="ADD") + [1.0, 0, 0, 0]
    np.testing.assert_allclose(added, layer, atol=1e-15)             # Add: the offset - identity
    with pytest.raises(RigError, match="rows have"):
        gaze.offset_values(np.zeros((2, 4)), np.zeros((2, 4)), ["XYZ"])
    with pytest.raises(RigError, match="rotations and locations only"):
        gaze.channel_mode('pose.bones["x"].scale')


def test_rewriting_a_range_keeps_the_other_layer_keys(empty_scene):
    armature = small_rig(empty_scene)
    base_keys = channel_key_state(armature)
    paths = SMALL_PATHS[:1]
    gaze.write_layer_keys(armature, paths, np.arange(1.0, 31.0), np.full((30, 3), 0.1))
    layer = gaze.gaze_layer(armature, create=False)
    state = gaze.layer_key_state(armature)
    assert (layer.strip.frame_start, layer.strip.frame_end) == (1.0, 30.0)
    gaze.write_layer_keys(armature, paths, np.arange(40.0, 51.0), np.full((11, 3), 0.2))
    assert (layer.strip.frame_start, layer.strip.frame_end) == (1.0, 50.0)
    gaze.write_layer_keys(armature, paths, np.arange(10.0, 16.0), np.full((6, 3), -0.3))
    after = gaze.layer_key_state(armature)
    for channel, keys in state.items():
        frames = after[channel][:, 0]
        kept = after[channel][(frames < 10) | ((frames > 15) & (frames <= 30))]
        old = keys[(keys[:, 0] < 10) | (keys[:, 0] > 15)]
        assert np.array_equal(kept[:, 1], old[:, 1])
    # only the layer's keys go; when none is left, the whole layer goes and Replace is back
    assert gaze.remove_layer_keys(armature, paths, 1, 35) == 3 * 30
    assert layer.strip.frame_start == 40.0
    assert gaze.remove_layer_keys(armature, paths, 0, 100) == 3 * 11
    assert gaze.gaze_layer(armature, create=False) is None
    assert armature.animation_data.action_blend_type == "REPLACE"
    assert not any(a.name.endswith(" Gaze") for a in bpy.data.actions)
    after = channel_key_state(armature)
    assert after.keys() == base_keys.keys()
    assert all(np.array_equal(after[c], base_keys[c]) for c in base_keys)


def test_a_track_that_would_change_is_refused(empty_scene):
    armature = small_rig(empty_scene)
    anim = armature.animation_data
    other = bpy.data.actions.new("Other")
    track = anim.nla_tracks.new()
    strip = track.strips.new("Other", 1, other)
    # the track's action animates a channel the active action also animates
    bones = armature.pose.bones
    saved, anim.action = anim.action, other
    bones["q"].keyframe_insert("rotation_quaternion", frame=1)
    slot = anim.action_slot if SLOTTED else None        # made by the keying
    anim.action = saved
    if SLOTTED:
        strip.action_slot = slot
    quaternion = ['pose.bones["q"].rotation_quaternion']
    with pytest.raises(RigError, match="both animate"):
        gaze.gaze_layer(armature, data_paths=quaternion)
    with pytest.raises(RigError, match="both animate"):
        gaze.write_layer_keys(armature, quaternion, [1.0], [[0.0, 0.0, 0.0, 0.0]])
    assert anim.action_blend_type == "REPLACE" and len(anim.nla_tracks) == 1
    # a layer on channels the action does not animate leaves the action in Replace
    layer = gaze.gaze_layer(armature, data_paths=['pose.bones["q"].location'])
    assert anim.action_blend_type == "REPLACE" and anim.nla_tracks[1] == layer.track
    assert gaze.remove_gaze_layer(armature) and len(anim.nla_tracks) == 1
    track.mute = True                   # muted: it plays no part, the layer may go on
    layer = gaze.gaze_layer(armature, data_paths=quaternion)
    assert anim.nla_tracks[1] == layer.track and anim.action_blend_type == "COMBINE"
    track.mute = False
    track.is_solo = True
    with pytest.raises(RigError, match="solo"):
        gaze.gaze_layer(armature)
    track.is_solo = False
    # a track added above the layer: the layer is put back on top, its keys kept
    gaze.write_layer_keys(armature, SMALL_PATHS[:1], [5.0], [[0.1, 0.2, 0.3]])
    anim.nla_tracks.new()
    layer = gaze.gaze_layer(armature)
    assert anim.nla_tracks[len(anim.nla_tracks) - 1] == layer.track
    assert gaze.read_layer_keys(armature, SMALL_PATHS[0], 2)[1].tolist() == [np.float32(0.3)]


def test_pushing_the_base_down_keeps_its_motion(empty_scene):
    armature = small_rig(empty_scene)
    empty_scene.frame_start, empty_scene.frame_end = 1, 60
    anim = armature.animation_data
    fcurves = fcurves_of(armature)
    fcurves.find(SMALL_PATHS[0], index=0).modifiers.new("CYCLES")       # a cycle past the keys
    fcurves.find(SMALL_PATHS[1], index=1).extrapolation = "LINEAR"
    frames = np.arange(1.0, 61.0)
    before = evaluated_rows(armature, frames)
    action, keys = anim.action, channel_key_state(armature)
    track = gaze.push_down_base(armature)
    assert anim.action is None and track.strips[0].action == action and track.name == action.name
    assert (track.strips[0].frame_start, track.strips[0].frame_end) == (1.0, 60.0)
    np.testing.assert_array_equal(evaluated_rows(armature, frames), before)
    np.testing.assert_array_equal(gaze.base_channels(armature, SMALL_PATHS, frames).astype(np.float32),
                                  before.astype(np.float32))
    totals = random_totals(before)
    gaze.key_totals(armature, SMALL_PATHS, frames, totals)
    assert_rows_close(evaluated_rows(armature, frames), totals)
    assert gaze.combine_below(armature, SMALL_PATHS) == [False] * 4
    with gaze.gaze_muted(armature):
        np.testing.assert_array_equal(evaluated_rows(armature, frames), before)
    after = channel_key_state(gaze._ActionTarget(action, track.strips[0].action_slot if SLOTTED else None))
    assert after.keys() == keys.keys() and all(np.array_equal(after[c], keys[c]) for c in keys)
    with pytest.raises(RigError, match="no action to push down"):
        gaze.push_down_base(armature)
