"""Line charts as PNG with numpy and zlib only (no matplotlib, no PIL), and a tiny PNG writer.

``line_plot_png(path, [(label, x, y, (r, g, b)), ...], title=..., ylabel=...)`` draws 2 px
aliased lines on a white background, axes with "nice" ticks, numeric tick labels, a light
grid and a legend, all text in a built-in 5x7 bitmap font (upper case; lower case is drawn
upper case).
"""

import math
import struct
import zlib

import numpy as np

# 5x7 glyphs: character, then 7 rows of 5 bits (bit 4 = leftmost column) as 14 hex digits.
_TABLE = """0 0E11131519110E 1 040C040404040E 2 0E11010204081F 3 1F02040201110E 4 02060A121F0202
5 1F101E0101110E 6 0608101E11110E 7 1F010204080808 8 0E11110E11110E 9 0E11110F01020C
A 0E1111111F1111 B 1E11111E11111E C 0E11101010110E D 1C12111111121C E 1F10101E10101F
F 1F10101E101010 G 0E11101711110F H 1111111F111111 I 0E04040404040E J 0702020202120C
K 11121418141211 L 1010101010101F M 111B1515111111 N 11111915131111 O 0E11111111110E
P 1E11111E101010 Q 0E11111115120D R 1E11111E141211 S 0F10100E01011E T 1F040404040404
U 1111111111110E V 11111111110A04 W 1111111515150A X 11110A040A1111 Y 1111110A040404
Z 1F01020408101F - 0000001F000000 . 00000000000C0C + 0004041F040400 : 000C0C000C0C00
( 02040808080402 ) 08040202020408 / 00010204081000 , 00000000000C04 _ 0000000000001F
= 00001F001F0000"""
_GLYPHS = dict(zip(_TABLE.split()[0::2], _TABLE.split()[1::2]))
_GLYPHS[" "] = "0" * 14


def _glyph(ch):
    code = _GLYPHS.get(ch.upper(), _GLYPHS[" "])          # unknown characters: blank
    rows = [int(code[2 * i:2 * i + 2], 16) for i in range(7)]
    return np.array([[(r >> (4 - c)) & 1 for c in range(5)] for r in rows], dtype=bool)


def text_mask(text, scale=1):
    """Boolean mask (7*scale rows, 6*len*scale columns) of a line of text."""
    if not text:
        return np.zeros((7 * scale, 0), dtype=bool)
    cells = [np.pad(_glyph(ch), ((0, 0), (0, 1))) for ch in text]
    mask = np.concatenate(cells, axis=1)[:, :-1]
    return np.kron(mask, np.ones((scale, scale), dtype=bool))


def draw_text(img, text, x, y, color=(0, 0, 0), scale=1, anchor="lt", rotate=False):
    """Draw text at pixel (x, y); anchor: (l|c|r)(t|m|b), e.g. 'rm' = right, middle."""
    mask = text_mask(text, scale)
    if rotate:
        mask = np.rot90(mask)
    h, w = mask.shape
    x0 = int(x - {"l": 0, "c": w // 2, "r": w}[anchor[0]])
    y0 = int(y - {"t": 0, "m": h // 2, "b": h}[anchor[1]])
    ys, xs = np.nonzero(mask)
    ys, xs = ys + y0, xs + x0
    ok = (ys >= 0) & (ys < img.shape[0]) & (xs >= 0) & (xs < img.shape[1])
    img[ys[ok], xs[ok]] = color


def nice_ticks(lo, hi, count=6):
    """Round tick values covering [lo, hi] with steps 1, 2 or 5 times a power of ten."""
    if not (math.isfinite(lo) and math.isfinite(hi)):
        lo, hi = 0.0, 1.0
    if hi - lo <= 1e-12 * max(1.0, abs(lo), abs(hi)):
        pad = abs(lo) * 0.1 or 1.0
        lo, hi = lo - pad, hi + pad
    raw = (hi - lo) / count
    mag = 10.0 ** math.floor(math.log10(raw))
    step = next(m for m in (1, 2, 2.5, 5, 10) if m * mag >= raw * (1 - 1e-9)) * mag
    first, last = math.floor(lo / step + 1e-9), math.ceil(hi / step - 1e-9)
    return [k * step for k in range(first, last + 1)]


def _fmt(v, step):
    if abs(v) < abs(step) * 1e-6:
        v = 0.0
    return "%g" % float("%.6g" % v)


def _line(img, x, y, color, clip):
    """2 px wide aliased polyline through pixel coordinates (NaN breaks the line)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    good = np.isfinite(x) & np.isfinite(y)
    seg = good[:-1] & good[1:]
    if len(x) == 1 or not seg.any():
        px, py = x[good], y[good]
    else:
        x0, y0, dx, dy = x[:-1][seg], y[:-1][seg], np.diff(x)[seg], np.diff(y)[seg]
        n = np.ceil(np.maximum(np.abs(dx), np.abs(dy))).astype(int) + 1
        idx = np.repeat(np.arange(len(n)), n)
        t = (np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n)) / np.repeat(np.maximum(n - 1, 1), n)
        px, py = x0[idx] + t * dx[idx], y0[idx] + t * dy[idx]
    px, py = np.round(px).astype(int), np.round(py).astype(int)
    x_lo, y_lo, x_hi, y_hi = clip
    for ox in (0, 1):
        for oy in (0, 1):
            qx, qy = px + ox, py + oy
            ok = (qx >= x_lo) & (qx <= x_hi) & (qy >= y_lo) & (qy <= y_hi)
            img[qy[ok], qx[ok]] = color


def line_plot_png(path, series, title="", xlabel="frame", ylabel="", size=(640, 360), ylim=None):
    """Write a line chart; series = [(label, x_array, y_array, (r, g, b)), ...], rgb 0-255; ``ylim``
    (low, high): the y range to show at least (room for the legend above the data)."""
    width, height = size
    img = np.full((height, width, 3), 255, dtype=np.uint8)
    data = [(str(lab), np.asarray(x, float).ravel(), np.asarray(y, float).ravel(),
             tuple(int(c) for c in rgb)) for lab, x, y, rgb in series]
    xs = np.concatenate([d[1][np.isfinite(d[1])] for d in data] or [np.zeros(0)])
    ys = np.concatenate([d[2][np.isfinite(d[2])] for d in data] + ([np.asarray(ylim, float)] if ylim else [])
                        or [np.zeros(0)])
    xt = nice_ticks(xs.min(), xs.max()) if xs.size else nice_ticks(0.0, 1.0)
    yt = nice_ticks(ys.min(), ys.max()) if ys.size else nice_ticks(0.0, 1.0)
    ylabels = [_fmt(v, yt[1] - yt[0]) for v in yt]
    left = 14 + 6 * max(len(s) for s in ylabels) + (12 if ylabel else 0)
    top, right, bottom = (30 if title else 12), width - 14, height - (34 if xlabel else 22)
    sx = (right - left) / (xt[-1] - xt[0])
    sy = (bottom - top) / (yt[-1] - yt[0])
    to_px = lambda v: left + (v - xt[0]) * sx          # noqa: E731
    to_py = lambda v: bottom - (v - yt[0]) * sy        # noqa: E731
    grid, axis = (228, 228, 228), (0, 0, 0)
    for v in xt:
        px = int(round(to_px(v)))
        img[top:bottom, px] = grid
        img[bottom:bottom + 5, px] = axis
        draw_text(img, _fmt(v, xt[1] - xt[0]), px, bottom + 8, anchor="ct")
    for v, s in zip(yt, ylabels):
        py = int(round(to_py(v)))
        img[py, left:right + 1] = grid
        img[py, left - 5:left] = axis
        draw_text(img, s, left - 8, py, anchor="rm")
    img[top:bottom + 1, left] = axis
    img[bottom, left:right + 1] = axis
    if title:
        draw_text(img, title, (left + right) // 2, 8, scale=2, anchor="ct")
    if xlabel:
        draw_text(img, xlabel, (left + right) // 2, height - 6, anchor="cb")
    if ylabel:
        draw_text(img, ylabel, 3, (top + bottom) // 2, anchor="lm", rotate=True)
    clip = (left + 1, top, right, bottom - 1)
    for _, x, y, rgb in data:
        n = min(len(x), len(y))
        if n:
            _line(img, to_px(x[:n]), to_py(y[:n]), rgb, clip)
    labelled = [d for d in data if d[0]]
    if labelled:
        lw = 30 + 6 * max(len(d[0]) for d in labelled)
        lx, ly = right - lw - 6, top + 6
        box = (slice(ly, ly + 12 * len(labelled) + 6), slice(lx, lx + lw))
        img[box] = 255
        img[box[0], [lx, lx + lw - 1]] = (150, 150, 150)
        img[[ly, ly + 12 * len(labelled) + 5], box[1]] = (150, 150, 150)
        for i, (lab, _, _, rgb) in enumerate(labelled):
            cy = ly + 9 + 12 * i
            img[cy - 1:cy + 1, lx + 5:lx + 21] = rgb
            draw_text(img, lab, lx + 26, cy, anchor="lm")
    write_png(path, img)
    return path


def write_png(path, pixels):
    """Write an (h, w, 3|4) uint8 array (row 0 = top) as an 8-bit RGB/RGBA PNG."""
    pixels = np.ascontiguousarray(pixels, dtype=np.uint8)
    h, w, c = pixels.shape
    raw = np.concatenate([np.zeros((h, 1), np.uint8), pixels.reshape(h, w * c)], axis=1)

    def chunk(kind, body):
        return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))

    ihdr = struct.pack(">IIBBBBB", w, h, 8, {3: 2, 4: 6}[c], 0, 0, 0)
    with open(path, "wb") as f:
        f.write(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr)
                + chunk(b"IDAT", zlib.compress(raw.tobytes(), 6)) + chunk(b"IEND", b""))
    return path


def read_png_size(path):
    """(width, height) from a PNG's IHDR; ValueError if the file is not a PNG."""
    with open(path, "rb") as f:
        head = f.read(24)
    if head[:8] != b"\x89PNG\r\n\x1a\n" or head[12:16] != b"IHDR":
        raise ValueError(f"{path} is not a PNG file")
    return struct.unpack(">II", head[16:24])
