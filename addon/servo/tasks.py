"""X-to-Y visual tasks (section 4.1), their stacking (eq. 13) and the combination matrix (eq. 6).

A task says what the eye must see: its ``error`` e = s - s* (one row per constraint)
and the interaction matrix ``interaction`` L of those rows (k x 6, eq. 3). X-to-Y means
"see primitive X on image primitive Y": a 3D point on a 2D point or a 2D line, a 3D
line on a 2D line, a sphere on a circle (centre and apparent size), a 3D circle on an
ellipse, a polygon on a polygon, a cylinder on two lines. Primitives are given in the
camera frame (``camera.py``); image primitives in normalized coordinates.

Every task also has a row form (``TaskRows``, plain floats: ``point_to_point_rows`` ...; ``rows_of`` for
the others) that ``rig.targets`` stacks for all of a frame's targets into one error and one interaction
array (a numpy call costs more than a point's arithmetic); the ``Task`` forms are built on the same rows.
"""

import math
from typing import NamedTuple

import numpy as np

from .errors import ServoError, finite_array
from .features import circle_feature, cylinder_feature, line_feature, point_feature, wrap_angle
from .features.point import point_rows, points_rows, points_values
from .features.sphere import checked_sphere, sphere_rows


class Task(NamedTuple):
    """Error e (k,), interaction matrix L (k, 6) and one label per row."""

    error: np.ndarray
    interaction: np.ndarray
    labels: tuple


class TaskRows(NamedTuple):
    """A task in plain floats, the form ``rig.targets`` stacks for every target of every frame (one
    array made for all of them): the error (k floats), the interaction matrix's rows flattened (6 k
    floats; None for a measure) and one label per row. ``as_task`` makes it a ``Task``."""

    error: list
    interaction: list
    labels: tuple


def as_task(rows):
    """The ``Task`` of ``TaskRows``."""
    interaction = None if rows.interaction is None else np.array(rows.interaction).reshape(-1, 6)
    return Task(np.array(rows.error), interaction, rows.labels)


def rows_of(task):
    """The ``TaskRows`` of a ``Task``."""
    return TaskRows(task.error.tolist(), None if task.interaction is None else task.interaction.ravel().tolist(),
                    task.labels)


_XY = ("x", "y")


def point_to_point(point, desired, with_interaction=True):
    """See the 3D ``point`` at the image point ``desired`` (x*, y*).

    ``with_interaction`` False (here and in the other tasks a bake measures with): the error only,
    ``interaction`` None (what a bake keys after each step).
    """
    desired = finite_array(desired, "desired image point", (2,))
    return as_task(point_to_point_rows(finite_array(point, "point", (3,)).tolist(), desired.tolist(), with_interaction))


def point_to_point_rows(point, desired, with_interaction=True):
    """``point_to_point`` in plain floats: ``point`` (X, Y, Z) and ``desired`` (x*, y*) checked finite."""
    X, Y, Z = point
    if not with_interaction:
        x, y = points_values((point,))
        return TaskRows([x - desired[0], y - desired[1]], None, _XY)
    x, y, rows = point_rows(X, Y, Z)
    return TaskRows([x - desired[0], y - desired[1]], rows, _XY)


def point_to_line(point, desired_line):
    """See the 3D ``point`` on the image line ``desired_line`` (rho*, theta*).

    The error is the signed distance x cos(theta*) + y sin(theta*) - rho*.
    """
    rho, theta = finite_array(desired_line, "desired image line", (2,))
    f = point_feature(point)
    c, s = np.cos(theta), np.sin(theta)
    distance = c * f.value[0] + s * f.value[1] - rho
    return Task(np.array([distance]), (c * f.interaction[0] + s * f.interaction[1])[None, :], ("distance",))


def line_to_line(point, direction, desired_line):
    """See the 3D line (``point``, ``direction``) on the image line (rho*, theta*)."""
    rho_d, theta_d = finite_array(desired_line, "desired image line", (2,))
    f = line_feature(point, direction, reference_theta=theta_d)
    error = np.array([f.value[0] - rho_d, wrap_angle(f.value[1] - theta_d)])
    return Task(error, f.interaction, ("rho", "theta"))


SPHERE_SIZES = ("AREA", "RADIUS")


def sphere_to_circle(centre, radius, desired_centre, desired_radius, size="AREA", with_interaction=True):
    """See a sphere centred on ``desired_centre`` with apparent radius ``desired_radius``.

    ``size`` ``AREA`` regulates the outline's area (pi r*^2, as eq. 15); ``RADIUS`` its
    apparent radius sqrt(a / pi), which varies more evenly with distance.
    """
    desired_x, desired_y = finite_array(desired_centre, "desired centre", (2,)).tolist()
    try:
        desired_radius = float(desired_radius)
    except (TypeError, ValueError):
        raise ServoError(f"the desired apparent radius must be a number, got {desired_radius!r}") from None
    if not (desired_radius > 0.0 and math.isfinite(desired_radius)):
        raise ServoError(f"the desired apparent radius must be a positive number, got {desired_radius}")
    X, Y, Z, radius = checked_sphere(centre, radius)
    return as_task(sphere_to_circle_rows((X, Y, Z), radius, (desired_x, desired_y), desired_radius, size,
                                         with_interaction))


def sphere_to_circle_rows(centre, radius, desired_centre, desired_radius, size="AREA", with_interaction=True):
    """``sphere_to_circle`` in plain floats: ``centre`` (X, Y, Z) and ``desired_centre`` (x*, y*) checked
    finite; ``desired_radius`` is checked here."""
    if not (desired_radius > 0.0 and math.isfinite(desired_radius)):
        raise ServoError(f"the desired apparent radius must be a positive number, got {desired_radius}")
    if size == "AREA":
        form, desired_size, label = "CENTROID_AREA", math.pi * desired_radius ** 2, "area"
    elif size == "RADIUS":
        form, desired_size, label = "CENTROID_RADIUS", desired_radius, "radius"
    else:
        raise ServoError(f"sphere size must be one of {SPHERE_SIZES}, got {size!r}")
    X, Y, Z = centre
    values, rows = sphere_rows(X, Y, Z, radius, form, with_interaction)
    return TaskRows([values[0] - desired_centre[0], values[1] - desired_centre[1], values[2] - desired_size], rows,
                    ("x", "y", label))


def sphere_to_point(centre, radius, desired_centre, with_interaction=True):
    """See a sphere's outline centred on ``desired_centre`` (the size left free)."""
    desired_centre = finite_array(desired_centre, "desired centre", (2,))
    X, Y, Z, radius = checked_sphere(centre, radius)
    return as_task(sphere_to_point_rows((X, Y, Z), radius, desired_centre.tolist(), with_interaction))


def sphere_to_point_rows(centre, radius, desired_centre, with_interaction=True):
    """``sphere_to_point`` in plain floats (as ``sphere_to_circle_rows``)."""
    X, Y, Z = centre
    values, rows = sphere_rows(X, Y, Z, radius, "CENTROID_AREA", with_interaction)
    return TaskRows([values[0] - desired_centre[0], values[1] - desired_centre[1]],
                    None if rows is None else rows[:12], _XY)


def circle_to_ellipse(centre, normal, radius, desired_moments):
    """See a 3D circle as the ellipse (xc*, yc*, n20*, n11*, n02*)."""
    desired_moments = finite_array(desired_moments, "desired ellipse", (5,))
    f = circle_feature(centre, normal, radius, "MOMENTS")
    return Task(f.value - desired_moments, f.interaction, ("x", "y", "n20", "n11", "n02"))


def polygon_to_polygon(corners, desired_corners, with_interaction=True):
    """See the polygon ``corners`` (N, 3) with its corners at ``desired_corners`` (N, 2).

    Stacked point features (eq. 13): for a painting's four corners, 8 rows of rank 6.
    """
    corners = finite_array(corners, "polygon corners", (None, 3))
    desired_corners = finite_array(desired_corners, "desired corners", (len(corners), 2))
    return as_task(polygon_to_polygon_rows(corners.tolist(), desired_corners.ravel().tolist(), with_interaction))


def polygon_to_polygon_rows(corners, desired, with_interaction=True):
    """``polygon_to_polygon`` in plain floats: ``corners`` N lists (X, Y, Z) and ``desired`` the 2 N
    desired coordinates (x1*, y1*, x2*, ...), checked finite."""
    count = len(corners)
    if not math.isfinite(sum(sum(row) for row in corners)):
        raise ServoError("polygon corners contains NaN or infinite values")
    if count < 3:
        raise ServoError(f"a polygon needs at least 3 corners, got {count}")
    labels = _CORNER_LABELS.get(count) or _corner_labels(count)
    if not with_interaction:                # (a measure: collinear corners still have an error)
        return TaskRows([v - d for v, d in zip(points_values(corners), desired)], None, labels)
    if _collinear(corners) or _desired_collinear(desired):
        raise ServoError("the polygon's corners are collinear, so they do not fix the eye's pose")
    values, rows = points_rows(corners)
    return TaskRows([v - d for v, d in zip(values, desired)], rows, labels)


_CORNER_LABELS = {}


def _corner_labels(count):
    labels = _CORNER_LABELS[count] = tuple(f"{axis}{i}" for i in range(count) for axis in ("x", "y"))
    return labels


def cylinder_to_lines(point, direction, radius, desired_lines):
    """See a cylinder's two limbs on the image lines (rho1*, theta1*, rho2*, theta2*)."""
    desired_lines = finite_array(desired_lines, "desired limb lines", (4,))
    f = cylinder_feature(point, direction, radius, (desired_lines[1], desired_lines[3]))
    error = f.value - desired_lines
    error[1] = wrap_angle(error[1])
    error[3] = wrap_angle(error[3])
    return Task(error, f.interaction, ("rho1", "theta1", "rho2", "theta2"))


_checked_desired = {}       # desired corners (a tuple) -> collinear: a bake asks for the same ones every frame


def _desired_collinear(desired):
    """Whether the desired image points (x1, y1, x2, y2, ...) lie on one line (cached)."""
    key = tuple(desired)
    found = _checked_desired.get(key)
    if found is None:
        if len(_checked_desired) > 64:
            _checked_desired.clear()
        found = _checked_desired[key] = _collinear([key[i:i + 2] for i in range(0, len(key), 2)])
    return found


def _collinear(rows):
    """True when the points (N lists of 2 or 3 floats) lie on one line: every one's distance from the line
    through the first and the farthest from it is below 1e-9 of that length (or the points coincide).

    Plain Python on the few corners of a polygon (twice a frame in a bake; an SVD cost ten times more).
    """
    if len(rows[0]) == 2:
        rows = [(x, y, 0.0) for x, y in rows]
    ox, oy, oz = rows[0]
    offsets = [(x - ox, y - oy, z - oz) for x, y, z in rows[1:]]
    lengths = [dx * dx + dy * dy + dz * dz for dx, dy, dz in offsets]
    longest = max(lengths)
    if longest < 1e-24:
        return True
    ax, ay, az = offsets[lengths.index(longest)]
    limit = 1e-18 * longest * longest
    for (dx, dy, dz), length in zip(offsets, lengths):
        along = dx * ax + dy * ay + dz * az
        if length * longest - along * along > limit:       # |d|^2 |axis|^2 sin^2, >= 0 up to rounding
            return False
    return True


def stack_tasks(tasks, weights=None):
    """One task from several (eq. 13): rows stacked, each task's rows scaled by its weight."""
    tasks = list(tasks)
    if not tasks:
        raise ServoError("no task to stack")
    labels = tuple(label for t in tasks for label in t.labels)
    if weights is not None:
        try:
            weights = [float(w) for w in weights]
        except (TypeError, ValueError):
            raise ServoError("task weights must be numbers") from None
        if len(weights) != len(tasks) or not math.isfinite(sum(weights)):
            raise ServoError(f"task weights must be {len(tasks)} finite numbers")
        if min(weights) < 0.0:
            raise ServoError("task weights must not be negative")
        if max(weights) == min(weights) == 1.0:
            weights = None
    measured = any(t.interaction is None for t in tasks)      # errors only (``with_interaction`` False)
    if weights is None:
        return Task(np.concatenate([t.error for t in tasks]),
                    None if measured else np.concatenate([t.interaction for t in tasks]), labels)
    return Task(
        np.concatenate([w * t.error for t, w in zip(tasks, weights)]),
        None if measured else np.concatenate([w * t.interaction for t, w in zip(tasks, weights)]),
        labels,
    )


def combination_matrix(H, tolerance=1e-6):
    """C of eq. 6 and the rank m of H, so that J1 = C H is an m x n full-rank matrix.

    With W = C H = Sigma_m V_m^T (Ker W = Ker H), C = W H^+ = U_m^T: the left singular
    vectors of H's m non-zero singular values. When H is full rank, C spans the same
    rows as the identity (J1^+ e1 = H^+ e).
    """
    H = finite_array(H, "task Jacobian H", (None, None))
    U, singular, _ = np.linalg.svd(H, full_matrices=False)
    if singular.size == 0 or singular[0] < 1e-12:
        raise ServoError("the task does not depend on the chain's joints (H is zero)")
    rank = int(np.count_nonzero(singular > tolerance * singular[0]))
    return U[:, :rank].T, rank
