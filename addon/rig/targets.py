"""Reads the rig's targets from the scene into the core's visual tasks (section 4.1).

Each enabled target follows a scene object: its origin (point), its bounding sphere
(sphere; or a given radius around its origin), its mesh corners (polygon), a line (a mesh's first
edge, a curve's first two points), a circle or a cylinder fitted to its mesh (``servo/fit.py``; a
cylinder may also be the object's Z axis with a radius). Desired positions are camera-view
fractions (as ``world_to_camera_view``) converted to normalized coordinates with the eye camera's
intrinsics; desired lines and ellipses become (rho, theta) and moments (``servo/image_shapes.py``).
A point, or a sphere's centre, may be seen anywhere on a desired line (point-to-line, section 4.1).
"""

import math
from typing import List, NamedTuple

import numpy as np

from ..servo import Intrinsics, ServoError, circle_to_ellipse, cylinder_to_lines, line_to_line, point_to_line, project
from ..servo.features.cylinder import cylinder_limbs
from ..servo.fit import fit_circle, fit_cylinder
from ..servo.image_shapes import ellipse_moments, ellipse_points, foot_of_centre, line_through
from ..servo.features.equidistant import (conditioned, equidistant_feature, equidistant_of_image_point,
                                          equidistant_value)
from ..servo.tasks import (Task, point_to_point_rows, polygon_to_polygon_rows, rows_of, sphere_to_circle_rows,
                           sphere_to_point_rows)
from .errors import RigError
from .numbers import check_position


def intrinsics_of(camera, scene):
    """The core's Intrinsics of a Blender camera object rendered with ``scene``'s settings."""
    data = camera.data
    render = scene.render
    scale = render.resolution_percentage / 100.0
    return Intrinsics(
        focal_length=data.lens, sensor_width=data.sensor_width, sensor_height=data.sensor_height,
        sensor_fit=data.sensor_fit, resolution_x=max(1.0, render.resolution_x * scale),
        resolution_y=max(1.0, render.resolution_y * scale), pixel_aspect_x=render.pixel_aspect_x,
        pixel_aspect_y=render.pixel_aspect_y, shift_x=data.shift_x, shift_y=data.shift_y)


class TargetReading(NamedTuple):
    """What one target looks like now: its task rows and, for drawing, its current image points."""

    index: int
    name: str
    rows: slice
    current: np.ndarray        # (k, 2) current feature points, camera-view fractions
    desired: np.ndarray        # (k, 2) desired points, camera-view fractions
    desired_radius: float      # sphere: fraction of the image width (0 for others)
    shape: str = "POINTS"      # how to draw them: POINTS; LINES (pairs of points); POINT_ON_LINE (desired: a
                               # line's two points); LOOP (closed outlines: current, then desired)


class TaskReading(NamedTuple):
    task: object               # the stacked core Task
    targets: List[TargetReading]
    rows: List[slice]          # each primitive's rows in the stacked task (always filled)


class SphereCache:
    """Local bounding-sphere centre and radius of mesh objects, computed once per mesh."""

    def __init__(self):
        self._spheres = {}

    def local_sphere(self, obj):
        """(centre, radius) of the object's bounding sphere in its own coordinates."""
        key = (obj.name, obj.data.name if obj.data is not None else "")
        found = self._spheres.get(key)
        if found is None:
            corners = np.array([tuple(c) for c in obj.bound_box])
            centre = 0.5 * (corners.min(axis=0) + corners.max(axis=0))
            radius = 0.0
            if obj.type == "MESH" and len(obj.data.vertices):
                co = np.empty(len(obj.data.vertices) * 3)
                obj.data.vertices.foreach_get("co", co)
                radius = float(np.max(np.linalg.norm(co.reshape(-1, 3) - centre, axis=1)))
            else:
                radius = 0.5 * float(np.linalg.norm(corners.max(axis=0) - corners.min(axis=0)))
            found = self._spheres[key] = (centre, radius)
        return found


class TargetPrimitive(NamedTuple):
    """One enabled target as read from the scene (world space), before any camera is applied."""

    index: int
    name: str
    label: str
    kind: str
    points: np.ndarray         # (k, 3) world: the point, the sphere's centre, or the corners
    radius: float              # sphere radius in metres (0 for others)
    desired: np.ndarray        # (k, 2) normalized coordinates
    desired_size: float        # sphere: apparent radius, normalized units
    desired_radius: float      # sphere: fraction of the image width (for drawing)
    weight: float
    relation: str = "AT"       # AT, or ON_LINE (a point or a sphere centre on ``feature``'s line)
    feature: np.ndarray = None  # the desired line (rho, theta), two lines (4,) or ellipse moments (5,)
    draw: np.ndarray = None    # (k, 2) view fractions of the desired line's points or the ellipse's outline
    desired_values: list = None  # ``desired`` flattened, as floats (what the task rows take every frame)


class TargetReader:
    """The rig's enabled targets, read once from its settings; ``at`` places them at a frame.

    Everything but the objects' world matrices (kinds, desired positions, weights, the
    meshes' local spheres and corners) is read when the reader is made, so a bake reads
    only the matrices per frame. ``world_of(obj)`` gives an object's 4x4 world matrix
    (default: the depsgraph's evaluated ``matrix_world``).
    """

    def __init__(self, settings, intrinsics, spheres):
        self.entries = []                   # (target's object, local points or None, primitive without points)
        self.seconds = {}                   # entry index -> the second object of a line between two objects
        for index, target in enumerate(settings.targets):
            if not math.isfinite(target.weight):
                raise RigError(f"target {index + 1}'s weight is not a finite number: give it a weight of 0 or more")
            if not target.enabled or target.weight <= 0.0:
                continue
            obj = target.object
            if obj is None:
                raise RigError(f"target {index + 1} has no object (it was deleted or never set)")
            label = f"target {index + 1} ('{obj.name}')"
            radius, size, fraction, local = 0.0, 0.0, 0.0, None
            relation, feature, draw = getattr(target, "relation", "AT"), None, None
            if relation == "ON_LINE" and target.kind not in ("POINT", "SPHERE_CENTRE"):
                relation = "AT"                  # a line, circle or cylinder has a relation of its own
            if relation == "ON_LINE" or target.kind == "LINE":
                feature, draw = _desired_line(intrinsics, target.desired_line, label)
            if target.kind == "POINT":
                desired = intrinsics.normalized_from_view_fraction(np.array(target.desired))[None, :]
            elif target.kind in ("SPHERE", "SPHERE_CENTRE"):
                if target.radius > 0.0:
                    radius = target.radius
                else:
                    local, radius = spheres.local_sphere(obj)
                    local = local[None, :]
                if radius <= 0.0:
                    raise RigError(f"{label} has no size to see: give it a radius")
                desired = intrinsics.normalized_from_view_fraction(np.array(target.desired))[None, :]
                if target.kind == "SPHERE":
                    fraction = target.desired_radius
                    size = intrinsics.normalized_length_from_width_fraction(fraction)
            elif target.kind == "POLYGON":
                local = _mesh_corners(obj, label)
                desired = intrinsics.normalized_from_view_fraction(np.array(target.desired_corners).reshape(4, 2))
            elif target.kind == "LINE":
                second = getattr(target, "second_object", None)
                if second is not None:
                    if second == obj:
                        raise RigError(f"{label}: a line between two objects needs two different objects")
                    self.seconds[len(self.entries)] = second
                else:
                    local = _line_points(obj, label)
                desired = np.array([foot_of_centre(feature)])
            elif target.kind == "CIRCLE":
                local = _circle_points(obj, label)
                desired = intrinsics.normalized_from_view_fraction(np.array(target.desired))[None, :]
                semi_major, semi_minor, angle = target.desired_ellipse
                if not (semi_major > 0.0 and semi_minor > 0.0):
                    raise RigError(f"{label}: the desired ellipse needs two positive semi-axes (fractions of the image width)")
                feature = ellipse_moments(desired[0], intrinsics.normalized_length_from_width_fraction(max(semi_major, semi_minor)),
                                          intrinsics.normalized_length_from_width_fraction(min(semi_major, semi_minor)),
                                          angle if semi_major >= semi_minor else angle + math.pi / 2)
                draw = intrinsics.view_fraction_from_normalized(ellipse_points(feature))
            elif target.kind == "CYLINDER":
                local, radius = _cylinder_points(obj, target.radius, label)
                pairs = np.array(target.desired_lines).reshape(2, 4)
                lines = [_desired_line(intrinsics, pair, label) for pair in pairs]
                feature = np.concatenate([line for line, _ in lines])
                draw = np.vstack([points for _, points in lines])
                desired = np.array([foot_of_centre(line) for line, _ in lines])
            else:
                raise RigError(f"{label} has an unknown kind '{target.kind}'")
            if relation == "ON_LINE":
                desired = np.array([foot_of_centre(feature)])      # (out of view: turned toward the line's middle)
            desired = np.asarray(desired, dtype=float)
            if not np.isfinite(desired).all():
                raise RigError(f"{label}: its desired position is not a finite number")
            template = TargetPrimitive(index, obj.name, label, target.kind, None, radius, desired, size,
                                       fraction, target.weight, relation, feature, draw, tuple(desired.ravel().tolist()))
            self.entries.append((obj, local, template))
        if not self.entries:
            raise RigError("no enabled target: add one (select an object, then Add Target)")

    @property
    def objects(self):
        return [obj for obj, _, _ in self.entries] + list(self.seconds.values())

    def at(self, world_of):
        """The targets as world-space primitives, each object's world matrix given by ``world_of``
        (``along`` for one frame: a live rig or a bake that changes frame reads its targets every frame)."""
        def world(obj):
            try:
                return np.asarray(world_of(obj), dtype=float)
            except ReferenceError:
                raise RigError(f"target {self._index_of(obj) + 1}'s object was deleted") from None
        placed = []
        for entry, (obj, local, template) in enumerate(self.entries):
            second = self.seconds.get(entry)
            points, radius = _placed(template, local, world(obj), None if second is None else world(second))
            placed.append(template._replace(points=points, radius=float(radius)))
        return placed

    def _index_of(self, obj):
        for entry, (o, _, template) in enumerate(self.entries):
            if o == obj or self.seconds.get(entry) == obj:
                return template.index
        return -1

    def along(self, worlds_of):
        """``at`` for every frame of a range at once: ``worlds_of(obj)`` gives an object's world matrices
        over the range (frames, 4, 4; ``Trajectory.worlds``); a list of the frames' primitives, the same
        as ``at`` gives frame by frame (a bake whose targets move by their own F-Curves reads them once)."""
        columns = []
        for entry, (obj, local, template) in enumerate(self.entries):
            second = self.seconds.get(entry)
            points, radii = _placed(template, local, np.asarray(worlds_of(obj), dtype=float),
                                    None if second is None else np.asarray(worlds_of(second), dtype=float))
            fields = list(template)              # (a frame's primitive made as a tuple: _replace costs more, every frame)
            made = []
            for p, r in zip(points, radii.tolist()):
                fields[4], fields[5] = p, r
                made.append(tuple.__new__(TargetPrimitive, fields))
            columns.append(made)
        return [list(frame) for frame in zip(*columns)]


def _placed(template, local, world, second=None):
    """(points (..., k, 3), radii (...)) in the world of one target whose object has the world matrices
    ``world`` (..., 4, 4): one frame (4, 4) or a range (frames, 4, 4); ``second``: the other object's, for
    a line between two objects. ``local``: the target's points in its object's coordinates (None: its origin)."""
    rotation, origin = world[..., :3, :3], world[..., :3, 3]
    if second is not None:                     # a line from this object's origin to the other's
        points = np.stack((origin, second[..., :3, 3]), axis=-2)
        if float(np.linalg.norm(points[..., 1, :] - points[..., 0, :], axis=-1).min()) < 1e-9:
            raise RigError(f"{template.label}: the line's two objects are at the same place")
    elif local is None:
        points = origin[..., None, :]
    else:
        points = local @ np.swapaxes(rotation, -1, -2) + origin[..., None, :]
    check_position(points, template.label)
    if template.kind in ("CIRCLE", "CYLINDER") and template.radius == 0.0:     # from the third point
        radii = np.linalg.norm(points[..., 2, :] - points[..., 0, :], axis=-1)
    elif local is not None and template.kind in ("SPHERE", "SPHERE_CENTRE"):   # the sphere scaled with its object
        radii = template.radius * np.linalg.norm(rotation, axis=-2).max(axis=-1)
    else:                                      # (one frame: the number itself, no array)
        radii = template.radius if world.ndim == 2 else np.full(len(world), template.radius)
    return points, radii


def evaluated_world(depsgraph):
    """``world_of`` for ``TargetReader.at``: the objects' evaluated world matrices."""
    return lambda obj: np.array(obj.evaluated_get(depsgraph).matrix_world, dtype=float)


def read_targets(settings, intrinsics, depsgraph, spheres):
    """The rig's enabled targets as world-space primitives (the only scene reads of a task)."""
    return TargetReader(settings, intrinsics, spheres).at(evaluated_world(depsgraph))


#: a point, sphere or sphere centre target this far off the line of sight (degrees; behind the eye:
#: up to 180) is servoed by its equidistant feature, until it comes back within BACK_IN_SIGHT: the
#: perspective features serve up to the image plane (89 degrees), so a shift to the side keeps them;
#: the gap between the two angles keeps it from flipping from frame to frame
OUT_OF_SIGHT, BACK_IN_SIGHT = 80.0, 60.0
WIDE_KINDS = ("POINT", "SPHERE_CENTRE", "SPHERE")
#: the kinds whose image behind the eye is a mirror of one in front (a line's, a circle's, a
#: cylinder's): refused when the circle's centre is behind it, or both of the line's or the axis's ends
BEHIND_REFUSED = ("LINE", "CIRCLE", "CYLINDER")
#: the kinds whose task rows take the camera-frame points as plain floats (the others, numpy arrays)
PLAIN_KINDS = ("POINT", "SPHERE", "SPHERE_CENTRE", "POLYGON")


def off_sight(seen):
    """The angle (degrees) between the camera-frame point ``seen`` and the line of sight (+z)."""
    X, Y, Z = seen
    return math.degrees(math.atan2(math.hypot(X, Y), Z))


def _out_of_view(p, seen, with_interaction):
    """The task of a target out of view: its centre's equidistant coordinates (``features/equidistant.py``),
    a sphere's size row waiting at 0 (its labels and rows as in view)."""
    desired = equidistant_of_image_point(p.desired[0])
    if with_interaction:
        value, interaction = equidistant_feature(seen[0])
        error, interaction = conditioned(value - desired, interaction)
    else:
        error, interaction = equidistant_value(seen[0]) - desired, None
    labels = ("x", "y")
    if p.relation == "ON_LINE":            # one row, as in view: how far round to the line's middle
        size = float(np.sqrt(error @ error))
        if interaction is not None:
            interaction = (error / size if size > 0.0 else np.zeros(2)) @ interaction
            interaction = interaction[None, :]
        return Task(np.array([size]), interaction, ("distance",))
    if p.kind == "SPHERE":
        error = np.append(error, 0.0)
        labels = ("x", "y", "radius")
        if interaction is not None:
            interaction = np.vstack((interaction, np.zeros(6)))
    return Task(error, interaction, labels)


def tasks_for_camera(primitives, camera_rotation, camera_origin, intrinsics, with_readings=True,
                     with_interaction=True, wide=None, update_wide=True):
    """The stacked task of ``primitives`` seen by a camera at (R_wc, origin) (numpy only).

    ``with_readings`` False skips the per-target view fractions (only drawing needs them);
    ``with_interaction`` False gives the error only (``task.interaction`` None: a measure).
    ``wide``: the set of target indices out of sight (more than OUT_OF_SIGHT degrees off the line of
    sight, until back within BACK_IN_SIGHT: their equidistant features, so a target behind the eye
    turns it round instead of being refused), kept up to date here unless ``update_wide`` is False
    (a measure); None: every target by its perspective features.
    """
    errors, interactions, labels, readings, rows = [], [], (), [], []
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = camera_rotation.tolist()
    ox, oy, oz = camera_origin.tolist()
    for p in primitives:
        # (X - o) R_wc in plain floats: a target's few points cost a third of numpy's two calls
        values = [[(x - ox) * r00 + (y - oy) * r10 + (z - oz) * r20, (x - ox) * r01 + (y - oy) * r11 + (z - oz) * r21,
                   (x - ox) * r02 + (y - oy) * r12 + (z - oz) * r22] for x, y, z in p.points.tolist()]
        seen = values if p.kind in PLAIN_KINDS and not with_readings else np.array(values)
        if wide is not None and p.kind in WIDE_KINDS and update_wide:
            angle = off_sight(values[0])
            if p.index in wide:
                if angle < BACK_IN_SIGHT:
                    wide.discard(p.index)
            elif angle > OUT_OF_SIGHT:
                wide.add(p.index)
        if p.kind in BEHIND_REFUSED and not (values[0][2] > 0.0 if p.kind == "CIRCLE" else
                                             values[0][2] > 0.0 or values[1][2] > 0.0):
            raise RigError(f"{p.label} is behind the eye: turn the character toward it first (only points and "
                           "spheres are turned round to from behind)")
        try:
            if wide is not None and p.index in wide:
                task = rows_of(_out_of_view(p, np.asarray(seen), with_interaction))
            elif p.relation == "ON_LINE":
                task = rows_of(point_to_line(np.asarray(seen[0]), p.feature))
            elif p.kind == "LINE":
                task = rows_of(line_to_line(seen[0], seen[1] - seen[0], p.feature))
            elif p.kind == "CIRCLE":
                task = rows_of(circle_to_ellipse(seen[0], seen[1] - seen[0], p.radius, p.feature))
            elif p.kind == "CYLINDER":
                task = rows_of(cylinder_to_lines(seen[0], seen[1] - seen[0], p.radius, p.feature))
            elif p.kind == "POINT":
                task = point_to_point_rows(values[0], p.desired_values, with_interaction)
            elif p.kind == "SPHERE":
                task = sphere_to_circle_rows(values[0], p.radius, p.desired_values, p.desired_size, "RADIUS",
                                             with_interaction)
            elif p.kind == "SPHERE_CENTRE":
                task = sphere_to_point_rows(values[0], p.radius, p.desired_values, with_interaction)
            else:
                task = polygon_to_polygon_rows(values, p.desired_values, with_interaction)
        except ServoError as exc:
            raise RigError(f"{p.label}: {exc}") from None
        error, interaction = task.error, task.interaction
        start = len(errors)
        rows.append(slice(start, start + len(error)))
        if with_readings:                          # (what the eye sees: the error before its weight)
            readings.append(_reading(p, seen, Task(np.array(error), None, task.labels), rows[-1], intrinsics,
                                     wide is not None and p.index in wide))
        if p.weight != 1.0:                        # each target's rows scaled by its weight (eq. 13)
            error = [p.weight * v for v in error]
            if interaction is not None:
                interaction = [p.weight * v for v in interaction]
        errors += error
        if interaction is not None:
            interactions += interaction
        labels += task.labels
    interaction = np.array(interactions).reshape(-1, 6) if with_interaction else None
    return TaskReading(Task(np.array(errors), interaction, labels), readings, rows)


def _reading(p, seen, task, rows, intrinsics, out_of_view):
    """The ``TargetReading`` of primitive ``p`` seen at ``seen`` (camera frame), for drawing."""
    view = intrinsics.view_fraction_from_normalized
    if p.relation == "ON_LINE":                    # (out of view: its one row is a distance, not a point)
        current = project(seen[:1]) if seen[0, 2] > MIN_DRAWN_DEPTH else p.desired[:1]
        return TargetReading(p.index, p.name, rows, view(current), p.draw, 0.0, "POINT_ON_LINE")
    if p.kind in ("LINE", "CYLINDER") and not out_of_view:
        if p.kind == "LINE":
            ends = seen[:2]
        else:                                     # each outline between the axis ends' heights
            axis = seen[1] - seen[0]
            unit = axis / np.linalg.norm(axis)
            ends = np.array([q + ((end - q) @ unit) * unit for q, _ in cylinder_limbs(seen[0], axis, p.radius)
                             for end in seen[:2]])
        return TargetReading(p.index, p.name, rows, view(project(_segments_in_front(ends))), p.draw, 0.0, "LINES")
    if p.kind == "CIRCLE" and not out_of_view:
        angles = np.linspace(0.0, 2.0 * np.pi, 32, endpoint=False)
        normal = (seen[1] - seen[0]) / np.linalg.norm(seen[1] - seen[0])
        u = (seen[2] - seen[0]) / np.linalg.norm(seen[2] - seen[0])
        v = np.cross(normal, u)
        rim = seen[0] + p.radius * (np.outer(np.cos(angles), u) + np.outer(np.sin(angles), v))
        return TargetReading(p.index, p.name, rows, view(project(rim)), p.draw, 0.0, "LOOP")
    count = len(p.desired) if p.kind in ("POINT", "SPHERE", "SPHERE_CENTRE", "POLYGON") else 1
    current = task.error[:2 * count].reshape(-1, 2) + p.desired[:count]
    return TargetReading(p.index, p.name, rows, view(current), view(p.desired[:count]), p.desired_radius)


#: the depth (metres) a drawn segment is cut at when it reaches behind the eye
NEAR = 1e-2
#: a point kept on a line nearer the eye's plane than this (or behind it) is drawn at the line's middle
MIN_DRAWN_DEPTH = 1e-6


def _segments_in_front(ends):
    """Pairs of camera-frame points (2k, 3), each segment cut where it passes behind NEAR (a pole the
    eye looks up along reaches behind it: its image is the part in front)."""
    ends = np.array(ends, dtype=float)
    for a in range(0, len(ends), 2):
        p, q = ends[a], ends[a + 1]
        if p[2] < NEAR and q[2] < NEAR:
            ends[a] = ends[a + 1] = (0.0, 0.0, NEAR)         # nothing of it in front: a point at the centre
        elif p[2] < NEAR or q[2] < NEAR:
            front, back = (p, q) if p[2] >= NEAR else (q, p)
            cut = front + (back - front) * (front[2] - NEAR) / (front[2] - back[2])
            ends[a], ends[a + 1] = front, cut
    return ends


def read_tasks(settings, camera_rotation, camera_origin, intrinsics, depsgraph, spheres):
    """The stacked task of the rig's enabled targets, for a camera at (R_wc, origin)."""
    return tasks_for_camera(read_targets(settings, intrinsics, depsgraph, spheres), camera_rotation, camera_origin, intrinsics)


def _desired_line(intrinsics, points, label):
    """((rho, theta), its two points as view fractions) of a desired line given by two view-fraction points."""
    ends = np.array(points, dtype=float).reshape(2, 2)
    try:
        return line_through(*intrinsics.normalized_from_view_fraction(ends)), ends
    except ServoError as exc:
        raise RigError(f"{label}: {exc}") from None


def _vertices(obj):
    co = np.empty(len(obj.data.vertices) * 3)
    obj.data.vertices.foreach_get("co", co)
    return co.reshape(-1, 3)


def _line_points(obj, label):
    """Two points (object coordinates) of a line target: a mesh's selected edge when some but not all of
    its edges are selected (the first of them), else its first edge; or a curve's first two points."""
    if obj.type == "MESH" and len(obj.data.edges):
        edges = obj.data.edges
        selected = np.zeros(len(edges), dtype=bool)
        edges.foreach_get("select", selected)
        chosen = int(np.argmax(selected)) if 0 < selected.sum() < len(edges) else 0
        a, b = edges[chosen].vertices
        co = _vertices(obj)
        points = np.array([co[a], co[b]])
    elif obj.type == "CURVE" and len(obj.data.splines):
        spline = obj.data.splines[0]
        if spline.type == "BEZIER" and len(spline.bezier_points) >= 2:
            points = np.array([tuple(spline.bezier_points[i].co) for i in (0, 1)])
        elif len(spline.points) >= 2:
            points = np.array([tuple(spline.points[i].co)[:3] for i in (0, 1)])
        else:
            points = None
    else:
        points = None
    if points is None:
        raise RigError(f"{label} must be a mesh with an edge or a curve with two points to be a line target")
    if np.linalg.norm(points[1] - points[0]) < 1e-9:
        raise RigError(f"{label}: the line's two points are the same point")
    return points


def _circle_points(obj, label):
    """(centre, centre + normal, a point on the circle) in object coordinates, fitted to the mesh."""
    if obj.type != "MESH" or len(obj.data.vertices) < 3:
        raise RigError(f"{label} must be a mesh (a circle or a disc) to be a circle target")
    try:
        centre, normal, radius = fit_circle(_vertices(obj))
    except ServoError as exc:
        raise RigError(f"{label}: {exc}") from None
    side = np.cross(normal, (1.0, 0.0, 0.0) if abs(normal[0]) < 0.9 else (0.0, 1.0, 0.0))
    return np.array([centre, centre + normal, centre + radius * side / np.linalg.norm(side)])


def _cylinder_points(obj, radius, label):
    """((two axis points, a point on the surface), object coordinates; the radius in metres when
    given, else 0: from the surface point). A mesh is fitted (``servo/fit.py``); an object with a
    Radius is its own Z axis."""
    if radius > 0.0:
        return np.array([(0.0, 0.0, 0.0), (0.0, 0.0, 1.0), (0.0, 0.0, 0.0)]), radius
    if obj.type != "MESH" or len(obj.data.vertices) < 3:
        raise RigError(f"{label} must be a mesh (a pole), or have a Radius (its Z axis is the cylinder's), to be a cylinder target")
    try:
        centre, axis, fitted, half = fit_cylinder(_vertices(obj))
    except ServoError as exc:
        raise RigError(f"{label}: {exc}") from None
    side = np.cross(axis, (1.0, 0.0, 0.0) if abs(axis[0]) < 0.9 else (0.0, 1.0, 0.0))
    return np.array([centre - half * axis, centre + half * axis, centre - half * axis + fitted * side / np.linalg.norm(side)]), 0.0


def _mesh_corners(obj, label):
    """The first four vertices of a mesh (its corners), in its own coordinates."""
    if obj.type != "MESH" or len(obj.data.vertices) < 4:
        raise RigError(f"{label} must be a mesh with at least 4 vertices (its corners) to be a polygon target")
    co = np.empty(len(obj.data.vertices) * 3)
    obj.data.vertices.foreach_get("co", co)
    return co.reshape(-1, 3)[:4].copy()
