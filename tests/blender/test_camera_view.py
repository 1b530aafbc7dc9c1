"""The core's projection against Blender's own ``world_to_camera_view`` (within 1e-6)."""

import bpy
import numpy as np
import pytest
from bpy_extras.object_utils import world_to_camera_view
from mathutils import Euler, Vector

from addon.servo import BLENDER_TO_CAMERA, Intrinsics, project

SETTINGS = [
    dict(lens=50, sensor_fit="AUTO", resolution=(1920, 1080)),
    dict(lens=24, sensor_fit="AUTO", resolution=(1080, 1920)),
    dict(lens=85, sensor_fit="VERTICAL", resolution=(640, 480), sensor_height=20),
    dict(lens=35, sensor_fit="HORIZONTAL", resolution=(800, 800), aspect=(2.0, 1.0)),
    dict(lens=40, sensor_fit="AUTO", resolution=(1000, 500), shift=(0.12, -0.2)),
    dict(lens=30, sensor_fit="VERTICAL", resolution=(500, 1000), aspect=(1.0, 1.5), shift=(-0.05, 0.1)),
]


@pytest.mark.parametrize("setting", SETTINGS)
def test_projection_matches_world_to_camera_view(empty_scene, setting):
    scene = empty_scene
    data = bpy.data.cameras.new("eye")
    data.lens = setting["lens"]
    data.sensor_fit = setting["sensor_fit"]
    data.sensor_width = 36.0
    data.sensor_height = setting.get("sensor_height", 24.0)
    data.shift_x, data.shift_y = setting.get("shift", (0.0, 0.0))
    camera = bpy.data.objects.new("eye", data)
    scene.collection.objects.link(camera)
    camera.location = (0.3, -4.0, 1.2)
    camera.rotation_euler = Euler((1.3, 0.1, 0.2))
    scene.render.resolution_x, scene.render.resolution_y = setting["resolution"]
    scene.render.resolution_percentage = 50
    scene.render.pixel_aspect_x, scene.render.pixel_aspect_y = setting.get("aspect", (1.0, 1.0))
    bpy.context.view_layer.update()

    intrinsics = Intrinsics(
        focal_length=data.lens, sensor_width=data.sensor_width, sensor_height=data.sensor_height,
        sensor_fit=data.sensor_fit, resolution_x=scene.render.resolution_x, resolution_y=scene.render.resolution_y,
        pixel_aspect_x=scene.render.pixel_aspect_x, pixel_aspect_y=scene.render.pixel_aspect_y,
        shift_x=data.shift_x, shift_y=data.shift_y)
    world_to_local = np.array(camera.matrix_world.inverted())
    rng = np.random.default_rng(0)
    for _ in range(100):
        depth = rng.uniform(0.5, 6)     # in and around the frame (Blender computes in float32)
        local = np.array([rng.uniform(-0.5, 0.5) * depth, rng.uniform(-0.5, 0.5) * depth, -depth])
        world = np.array(camera.matrix_world) @ np.append(local, 1.0)
        expected = world_to_camera_view(scene, camera, Vector(world[:3]))
        ours_local = (world_to_local @ world)[:3]
        fraction = intrinsics.view_fraction_from_normalized(project(BLENDER_TO_CAMERA @ ours_local))
        assert abs(fraction[0] - expected.x) < 1e-6 and abs(fraction[1] - expected.y) < 1e-6, (fraction, expected)
