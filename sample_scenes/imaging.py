"""Headless renders through a given camera, a minimal PNG reader, and image strips.

``render_camera_png`` renders one frame with Workbench (``bpy.ops.render.render`` with
``write_still``) and restores the scene's camera and render settings afterwards.
``read_png`` decodes the 8-bit grey/RGB/RGBA non-interlaced PNGs Blender (and ``plot``)
write, with zlib and numpy (filters 0-4); ``strip_png`` joins equally sized PNGs side by side.
"""

import os
import struct
import zlib

import numpy as np

from .plot import write_png

_SIGNATURE = b"\x89PNG\r\n\x1a\n"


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


def _unfilter(data, height, stride, bpp):
    out = np.zeros((height, stride), dtype=np.uint8)
    prev = np.zeros(stride, dtype=np.int32)
    pos = 0
    for y in range(height):
        kind = data[pos]
        row = np.frombuffer(data, np.uint8, stride, pos + 1).astype(np.int32)
        pos += stride + 1
        if kind == 0:
            cur = row
        elif kind == 1:                                    # Sub: running sum per channel
            cur = np.cumsum(row.reshape(-1, bpp), axis=0).ravel() & 0xFF
        elif kind == 2:                                    # Up
            cur = (row + prev) & 0xFF
        elif kind in (3, 4):                               # Average, Paeth: left to right
            cur = row.tolist()
            up = prev.tolist()
            for i in range(stride):
                a = cur[i - bpp] if i >= bpp else 0
                b = up[i]
                if kind == 3:
                    cur[i] = (cur[i] + ((a + b) >> 1)) & 0xFF
                else:
                    c = up[i - bpp] if i >= bpp else 0
                    p = a + b - c
                    pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                    pred = a if pa <= pb and pa <= pc else (b if pb <= pc else c)
                    cur[i] = (cur[i] + pred) & 0xFF
            cur = np.array(cur, dtype=np.int32)
        else:
            raise ValueError(f"bad PNG filter type {kind}")
        out[y] = cur
        prev = cur
    return out


def read_png(path):
    """Decode an 8-bit, non-interlaced grey/RGB/RGBA PNG into an (h, w, c) uint8 array (row 0 = top)."""
    with open(path, "rb") as f:
        blob = f.read()
    if blob[:8] != _SIGNATURE:
        raise ValueError(f"{path} is not a PNG file")
    pos, idat, header = 8, [], None
    while pos < len(blob):
        length, kind = struct.unpack(">I4s", blob[pos:pos + 8])
        body = blob[pos + 8:pos + 8 + length]
        pos += 12 + length
        if kind == b"IHDR":
            header = struct.unpack(">IIBBBBB", body)
        elif kind == b"IDAT":
            idat.append(body)
        elif kind == b"IEND":
            break
    width, height, depth, colour, _, _, interlace = header
    channels = {0: 1, 2: 3, 4: 2, 6: 4}.get(colour)
    if depth != 8 or channels is None or interlace:
        raise ValueError(f"{path}: only 8-bit non-interlaced grey/RGB/RGBA PNGs are supported")
    raw = zlib.decompress(b"".join(idat))
    rows = _unfilter(raw, height, width * channels, channels)
    return rows.reshape(height, width, channels)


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
