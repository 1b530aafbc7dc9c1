"""A circle or a cylinder fitted to a mesh's vertices (numpy only): what a CIRCLE or CYLINDER target
sees of a clock face, a plate, a pole or a trunk (features ``circle.py``, ``cylinder.py``).

The vertices' principal axes (an eigendecomposition of their covariance, once per mesh): a disc's
normal is its axis of least spread, a cylinder's axis its axis of most; the radius is the vertices'
largest distance from the centre in the disc's plane, or from the cylinder's axis (a disc's centre
vertex, a clock face's inner rings and a pole's cap centres lie inside; the rim is what is seen).
"""

import numpy as np

from .errors import ServoError


def _principal(points):
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    if len(points) < 3:
        raise ServoError("the mesh has fewer than 3 vertices")
    centre = points.mean(axis=0)                  # (a disc's centre vertex or a pole's caps: still the middle)
    offsets = points - centre
    spreads, axes = np.linalg.eigh(offsets.T @ offsets / len(points))     # ascending
    return centre, offsets, spreads, axes


def fit_circle(points):
    """(centre, unit normal, radius) of the circle through a disc's or a ring's vertices."""
    centre, offsets, spreads, axes = _principal(points)
    normal = axes[:, 0]
    if spreads[1] <= 1e-12 or spreads[0] > 0.25 * spreads[1]:
        raise ServoError("the mesh is not flat enough to be a circle or a disc")
    in_plane = offsets - np.outer(offsets @ normal, normal)
    return centre, normal, float(np.linalg.norm(in_plane, axis=1).max())


def fit_cylinder(points):
    """(a point on the axis, unit axis, radius, half-length) of the cylinder through a pole's vertices."""
    centre, offsets, spreads, axes = _principal(points)
    axis = axes[:, 2]
    along = offsets @ axis
    across = np.linalg.norm(offsets - np.outer(along, axis), axis=1)
    radius = float(across.max())
    half = 0.5 * float(along.max() - along.min())
    outer = across[across > 0.5 * radius]                   # the surface (not the caps' centres)
    if radius <= 1e-9 or half < LONGER * radius or len(outer) < 0.5 * len(across) or float(outer.std()) > ROUNDNESS * radius:
        raise ServoError("the mesh is not a cylinder (a pole: longer than it is wide, its vertices round its axis)")
    return centre, axis, radius, half


#: a cylinder's vertices lie this close to one distance from its axis (their spread over their mean)
ROUNDNESS = 0.25
#: a cylinder's half-length is at least this many radii (a pole, not a drum; a sphere's axis is any)
LONGER = 1.5
