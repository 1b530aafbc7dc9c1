"""Headless renders through a given camera, and image strips.

``render_camera_png`` renders one frame with Workbench (``bpy.ops.render.render`` with
``write_still``) and restores the scene's camera and render settings afterwards.
``read_png`` reads a PNG (Pillow, a development dependency); ``strip_png`` joins equally sized
PNGs side by side.
"""

import os

import numpy as np

from .plot import write_png


def render_camera_png(scene, camera, path, resolution=(320, 240), engine="BLENDER_WORKBENCH"):
    """Render the scene's current frame through ``camera`` to the PNG ``path``; returns path."""
    import bpy

    path = os.path.abspath(path)
    os.makedirs(os.path.dirname(path), exist_ok=True)
    r, img = scene.render, scene.render.image_settings
    saved = dict(camera=scene.camera, engine=r.engine, filepath=r.filepath,
                 resolution_x=r.resolution_x, resolution_y=r.resolution_y,
                 resolution_percentage=r.resolution_percentage,
                 use_file_extension=r.use_file_extension)
    saved_img = dict(file_format=img.file_format, color_mode=img.color_mode,
                     color_depth=img.color_depth)
    try:
        scene.camera = camera
        r.engine = engine
        r.resolution_x, r.resolution_y = resolution
        r.resolution_percentage = 100
        r.filepath = path
        r.use_file_extension = False
        img.file_format = "PNG"
        img.color_mode = "RGB"
        img.color_depth = "8"
        bpy.ops.render.render(write_still=True, scene=scene.name)
    finally:
        scene.camera = saved.pop("camera")
        for key, value in saved.items():
            setattr(r, key, value)
        for key, value in saved_img.items():
            setattr(img, key, value)
    if not os.path.exists(path):
        raise RuntimeError(f"render did not write {path}")
    return path


def read_png(path):
    """An 8-bit PNG as an (h, w, c) uint8 array, row 0 = top (c = 1..4, as stored)."""
    from PIL import Image
    with Image.open(path) as image:
        if image.mode not in ("L", "LA", "RGB", "RGBA"):
            image = image.convert("RGBA" if "A" in image.getbands() else "RGB")
        pixels = np.asarray(image, dtype=np.uint8)
    return pixels[:, :, None] if pixels.ndim == 2 else pixels


def strip_png(paths, out_path):
    """Join equally sized PNGs left to right into one RGB PNG; returns out_path."""
    images = [read_png(p) for p in paths]
    if not images:
        raise ValueError("strip_png needs at least one image")
    rgb = [im[:, :, :1].repeat(3, axis=2) if im.shape[2] <= 2 else im[:, :, :3] for im in images]
    if len({im.shape[0] for im in rgb}) != 1 or len({im.shape[1] for im in rgb}) != 1:
        raise ValueError("strip_png: the images differ in size: "
                         + ", ".join(f"{im.shape[1]}x{im.shape[0]}" for im in rgb))
    return write_png(out_path, np.concatenate(rgb, axis=1))
