"""The sidebar panels draw whatever the data (no rig, a deleted target, a renamed bone), and
the eye-view overlay's geometry; drawn here with a recording layout (no window headless)."""

import types
from unittest.mock import MagicMock

import bpy
import numpy as np

from rigs import rig_with_ball

PANELS = ["EYE_SERVO_PT_rig", "EYE_SERVO_PT_chain", "EYE_SERVO_PT_status", "EYE_SERVO_PT_targets",
          "EYE_SERVO_PT_control", "EYE_SERVO_PT_walk", "EYE_SERVO_PT_behavior", "EYE_SERVO_PT_bake"]


def draw(panel_name, context):
    """Runs a panel's draw with a recording layout; returns every label text drawn."""
    cls = getattr(bpy.types, panel_name)
    layout = MagicMock()
    panel = types.SimpleNamespace(layout=layout, armature=cls.armature)
    panel.draw_rig = lambda c, a, s: cls.draw_rig(panel, c, a, s)
    cls.draw(panel, context)
    texts = []
    for call in layout.mock_calls:
        if call[0].endswith("label") and "text" in call[2]:
            texts.append(call[2]["text"])
    return texts


def context_for(obj, scene):
    return types.SimpleNamespace(active_object=obj, scene=scene)


def all_labels(obj, scene):
    texts = []
    for name in PANELS:
        texts += draw(name, context_for(obj, scene))
    assert not any(t.startswith("Cannot show this") for t in texts), texts
    return texts


def test_panels_draw_for_no_rig_a_rig_and_broken_data(empty_scene):
    scene = empty_scene
    assert "Select an armature" in all_labels(None, scene)
    armature, camera, ball = rig_with_ball(scene)
    texts = all_labels(armature, scene)
    assert any(t.startswith("Image error") for t in texts) and "spine.rot_x" in texts
    bpy.data.objects.remove(ball)                                      # a deleted target
    all_labels(armature, scene)
    armature.data.bones["neck"].name = "neck2"                         # a renamed bone in the chain
    assert "neck2.rot_x" in all_labels(armature, scene)
    armature.eye_servo.eye_bone = "gone"                               # a bone that is not there
    assert any("'gone'" in t for t in all_labels(armature, scene))
    armature.eye_servo.camera = None
    assert any("No eye camera" in t for t in all_labels(armature, scene))


def test_behaviour_panel_shows_the_state_whatever_it_holds(empty_scene):
    scene = empty_scene
    armature, camera, ball = rig_with_ball(scene)
    behavior = armature.eye_servo.behavior
    texts = all_labels(armature, scene)
    assert "State: Idle" in texts and "Looking at: nothing (rest motion)" in texts and "Stack (top first): empty" in texts
    behavior.state = '{"mode": "ATTEND", "sub": "GAZE", "stack": [0], "timer": 0, "seen": [false], "away": [0], "was_visible": [true]}'
    behavior.mode, behavior.sub, behavior.active = "ATTEND", "GAZE", 0
    texts = all_labels(armature, scene)
    assert "State: Attend / Gaze" in texts and f"Looking at: {ball.name}" in texts and f"Stack (top first): {ball.name}" in texts
    behavior.state = '{"stack": 3}'                                      # malformed: shown as '?', not raised
    assert "Stack (top first): ?" in all_labels(armature, scene)
    behavior.state = "not json"                                          # broken data: shown, not raised
    behavior.active = 7                                                  # a target that is gone
    texts = all_labels(armature, scene)
    assert "Stack (top first): ?" in texts and "Looking at: nothing (rest motion)" in texts
    for prop in ("thigh_left", "shin_left", "thigh_right", "shin_right"):
        setattr(armature.eye_servo, prop, "")
    assert any(t.startswith("No legs") for t in all_labels(armature, scene))


def test_chain_panel_lists_every_dof_with_its_limit_bar(empty_scene):
    scene = empty_scene
    armature, camera, ball = rig_with_ball(scene)
    layout_texts = draw("EYE_SERVO_PT_chain", context_for(armature, scene))
    dof_rows = [t for t in layout_texts if ".rot_" in t]
    assert len(dof_rows) == 11          # spine 3, neck 3, head 3, eye 2


def test_overlay_geometry_puts_desired_and_current_in_the_frame(empty_scene):
    from eye_servo.panels.overlay import overlay_geometry
    scene = empty_scene
    armature, camera, ball = rig_with_ball(scene)
    target = armature.eye_servo.targets[0]
    target.desired = (0.25, 0.75)
    rectangle = (100.0, 50.0, 420.0, 230.0)         # the frame drawn 320 x 180 px at (100, 50)
    geometry = overlay_geometry(armature.eye_servo, camera, scene, rectangle, bpy.context.evaluated_depsgraph_get())
    desired, current, radius, shape = geometry[0]
    assert shape == "POINTS"
    np.testing.assert_allclose(desired[0], [100 + 0.25 * 320, 50 + 0.75 * 180])
    from bpy_extras.object_utils import world_to_camera_view
    v = world_to_camera_view(scene, camera, ball.matrix_world.translation)
    np.testing.assert_allclose(current[0], [100 + v.x * 320, 50 + v.y * 180], atol=1e-3)
    assert radius == 0.0


def test_add_armature_eye_servo_humanoid_adds_a_rig_ready_to_servo(empty_scene):
    """Add > Armature > Eye Servo Humanoid: a user without a character can try the add-on at once."""
    from rigs import add_ball
    scene = empty_scene
    scene.cursor.location = (1.0, 2.0, 0.0)
    draws = [d.__name__ for d in bpy.types.VIEW3D_MT_armature_add._dyn_ui_initialize()]
    assert "_draw_add" in draws                                  # the menu entry
    for chain, dof in (("5DOF", 5), ("9DOF", 9), ("12DOF", 11)):      # (12DOF: the root's height is pinned)
        assert bpy.ops.eye_servo.add_humanoid(chain=chain) == {"FINISHED"}
        armature = bpy.context.active_object
        assert armature.type == "ARMATURE" and tuple(armature.location) == (1.0, 2.0, 0.0)
        from addon.rig.chain import build_chain
        assert build_chain(armature, armature.eye_servo).size == dof
    ball = add_ball(scene, (1.3, 0.5, 1.7))
    ball.select_set(True)
    assert bpy.ops.eye_servo.target_add(kind="POINT") == {"FINISHED"}
    assert bpy.ops.eye_servo.bake(frame_start=1, frame_end=60) == {"FINISHED"}
    assert armature.eye_servo.error_norm < 1e-3


def test_every_operator_is_in_a_menu_so_menu_search_finds_it():
    import inspect
    import sys
    menus = sys.modules["eye_servo"].panels.menus
    source = inspect.getsource(menus)
    for name in ("setup", "target_add", "step", "bake", "clear", "legs_find", "behavior_reset", "add_humanoid"):
        assert f'"eye_servo.{name}"' in source, name
    assert "_draw_tools" in [d.__name__ for d in bpy.types.VIEW3D_MT_object._dyn_ui_initialize()]
    assert "_draw_tools" in [d.__name__ for d in bpy.types.VIEW3D_MT_pose._dyn_ui_initialize()]


def test_the_rig_panel_shows_what_set_up_eye_found_and_the_bones_stay_editable(empty_scene, rigify):
    scene = empty_scene
    bpy.ops.object.armature_human_metarig_add()
    metarig = bpy.context.active_object
    assert bpy.ops.eye_servo.setup() == {"FINISHED"}
    found = metarig.eye_servo.found
    assert found == ("head 'spine.006', chain from 'spine.001', eyes eye.L and eye.R (found by names); camera "
                     "between the eye bones, facing as told by the eye pair eye.L / eye.R"), found
    text = " ".join(all_labels(metarig, scene))
    assert "Found: head 'spine.006'" in text and "eye.L / eye.R" in text
    metarig.eye_servo.root_bone = "spine.003"                 # the user changes it: Update Chain keeps it
    assert bpy.ops.eye_servo.setup(eye_bone="spine.006", root_bone="spine.003") == {"FINISHED"}
    assert metarig.eye_servo.root_bone == "spine.003"
    assert metarig.eye_servo.found == ("eye bone 'spine.006', chain from 'spine.003' (as given); the eye camera kept")


def test_the_rig_panel_shows_both_eye_cameras_and_the_head_of_a_two_eyed_rig(empty_scene, rigify):
    scene = empty_scene
    bpy.ops.object.armature_human_metarig_add()
    metarig = bpy.context.active_object
    assert bpy.ops.eye_servo.setup(two_eyes=True) == {"FINISHED"}
    cls = bpy.types.EYE_SERVO_PT_rig
    layout = MagicMock()
    panel = types.SimpleNamespace(layout=layout, armature=cls.armature)
    cls.draw_rig(panel, context_for(metarig, scene), metarig, metarig.eye_servo)
    calls = [(name, args, kwargs) for name, args, kwargs in layout.mock_calls]
    texts = {kwargs.get("text") for name, args, kwargs in calls if name.endswith("prop") or name.endswith("prop_search")}
    assert {"Left Eye", "Right Eye", "Head"} <= texts, texts
    buttons = [kwargs for name, args, kwargs in calls if name.endswith("operator")]
    assert [b["text"] for b in buttons] == ["One Eye", "Two Eyes"]
    assert [b["depress"] for b in buttons] == [False, True]                 # the rig has two eyes
    chain_labels = " ".join(draw("EYE_SERVO_PT_chain", context_for(metarig, scene)))
    assert "eye.L.rot_x" in chain_labels and "eye.R.rot_z" in chain_labels and "face" not in chain_labels


def test_overlay_draws_lines_a_point_on_a_line_and_ellipses(empty_scene):
    """Issue 14's targets in the eye view: a line's desired and current segments, a point kept on a
    line (the line, the point), a circle's desired and current outlines, where Blender sees them."""
    from bpy_extras.object_utils import world_to_camera_view
    from eye_servo.panels.overlay import overlay_geometry
    from rigs import add_plate
    scene = empty_scene
    armature, camera, ball = rig_with_ball(scene)
    settings = armature.eye_servo
    settings.targets[0].relation = "ON_LINE"
    settings.targets[0].desired_line = (0.2, 0.3, 0.8, 0.4)
    mesh = bpy.data.meshes.new("Edge")
    mesh.from_pydata([(-0.3, -1.6, 1.7), (0.4, -1.7, 2.0)], [(0, 1)], [])
    edge = bpy.data.objects.new("Edge", mesh)
    scene.collection.objects.link(edge)
    plate = add_plate(scene)
    plate_mesh = plate.data
    plate.location = (-0.2, -2.0, 1.6)
    plate.rotation_euler = (1.4, 0.0, 0.0)
    for obj, kind in ((edge, "LINE"), (plate, "CIRCLE")):
        target = settings.targets.add()
        target.kind, target.object = kind, obj
    settings.targets[1].desired_line = (0.1, 0.1, 0.9, 0.2)
    bpy.context.view_layer.update()
    rectangle = (0.0, 0.0, 100.0, 100.0)                  # pixels = percent of the view
    geometry = overlay_geometry(settings, camera, scene, rectangle, bpy.context.evaluated_depsgraph_get())
    (on_desired, on_current, _, on_shape), (line_desired, line_current, _, line_shape), (loop_desired, loop_current, _, loop_shape) = geometry
    assert (on_shape, line_shape, loop_shape) == ("POINT_ON_LINE", "LINES", "LOOP")
    np.testing.assert_allclose(on_desired, [[20, 30], [80, 40]], atol=1e-9)
    v = world_to_camera_view(scene, camera, ball.matrix_world.translation)
    np.testing.assert_allclose(on_current[0], [100 * v.x, 100 * v.y], atol=1e-3)
    np.testing.assert_allclose(line_desired, [[10, 10], [90, 20]], atol=1e-9)
    ends = [world_to_camera_view(scene, camera, edge.matrix_world @ vertex.co) for vertex in mesh.vertices]
    np.testing.assert_allclose(line_current, [[100 * e.x, 100 * e.y] for e in ends], atol=1e-3)
    rim = [world_to_camera_view(scene, camera, plate.matrix_world @ vertex.co) for vertex in plate_mesh.vertices]
    rim = np.array([[100 * r.x, 100 * r.y] for r in rim])
    assert len(loop_current) == 32 and len(loop_desired) == 32
    # the drawn outline passes through the mesh's rim as Blender projects it
    distances = np.min(np.linalg.norm(rim[:, None, :] - loop_current[None, :, :], axis=2), axis=1)
    assert distances.max() < 1.0, distances
