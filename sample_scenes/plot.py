"""Line charts as PNG with matplotlib (a development dependency: requirements-dev.txt), and PNG
files read and written with Pillow.

``line_plot_png(path, [(label, x, y, (r, g, b)), ...], title=..., ylabel=...)``: lines on a white
background, a light grid and a legend, at ``size`` pixels.
"""

import os

import numpy as np


def _pyplot():
    import matplotlib
    matplotlib.use("Agg")                 # files only, no window
    import matplotlib.pyplot as plt
    return plt


def line_plot_png(path, series, title="", xlabel="frame", ylabel="", size=(640, 360), ylim=None):
    """Write a line chart; series = [(label, x_array, y_array, (r, g, b)), ...], rgb 0-255; ``ylim``
    (low, high): the y range to show at least. NaNs leave gaps."""
    plt = _pyplot()
    dpi = 100
    figure, axes = plt.subplots(figsize=(size[0] / dpi, size[1] / dpi), dpi=dpi)
    try:
        for label, x, y, rgb in series:
            x, y = np.asarray(x, dtype=float).ravel(), np.asarray(y, dtype=float).ravel()
            n = min(len(x), len(y))
            axes.plot(x[:n], y[:n], color=tuple(c / 255.0 for c in rgb), linewidth=1.6, label=label or None)
        if ylim is not None:
            low, high = axes.get_ylim()
            axes.set_ylim(min(low, ylim[0]), max(high, ylim[1]))
        axes.grid(True, color=(0.9, 0.9, 0.9))
        axes.set_title(title, fontsize=10)
        axes.set_xlabel(xlabel, fontsize=8)
        axes.set_ylabel(ylabel, fontsize=8)
        axes.tick_params(labelsize=7)
        if any(label for label, *_ in series):
            axes.legend(fontsize=7, loc="best")
        figure.tight_layout()
        os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
        figure.canvas.draw()
        write_png(path, np.asarray(figure.canvas.buffer_rgba())[:, :, :3])         # RGB, as the renders
    finally:
        plt.close(figure)
    return path


def write_png(path, pixels):
    """Write an (h, w, 3|4) uint8 array (row 0 = top) as an 8-bit RGB/RGBA PNG."""
    from PIL import Image
    pixels = np.ascontiguousarray(pixels, dtype=np.uint8)
    Image.fromarray(pixels, "RGBA" if pixels.shape[2] == 4 else "RGB").save(path, format="PNG")
    return path


def read_png_size(path):
    """(width, height) of a PNG; ValueError if the file is not a PNG."""
    from PIL import Image
    with Image.open(path) as image:
        if image.format != "PNG":
            raise ValueError(f"{path} is not a PNG file")
        return image.size
