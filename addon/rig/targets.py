"""Reads the rig's targets from the scene into the core's visual tasks (section 4.1).

Each enabled target follows a scene object: its origin (point), its bounding sphere
(sphere; or a given radius around its origin) or its mesh corners (polygon). Desired
positions are camera-view fractions (as ``world_to_camera_view``) converted to
normalized coordinates with the eye camera's intrinsics.
"""

import math
from typing import List, NamedTuple

import numpy as np

from ..servo import Intrinsics, ServoError, point_to_point, polygon_to_polygon, sphere_to_circle, sphere_to_point, stack_tasks
from ..servo.features.equidistant import (conditioned, equidistant_feature, equidistant_of_image_point,
                                          equidistant_value)
from ..servo.tasks import Task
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


class TargetReader:
    """The rig's enabled targets, read once from its settings; ``at`` places them at a frame.

    Everything but the objects' world matrices (kinds, desired positions, weights, the
    meshes' local spheres and corners) is read when the reader is made, so a bake reads
    only the matrices per frame. ``world_of(obj)`` gives an object's 4x4 world matrix
    (default: the depsgraph's evaluated ``matrix_world``).
    """

    def __init__(self, settings, intrinsics, spheres):
        self.entries = []                   # (target's object, local points or None, primitive without points)
        for index, target in enumerate(settings.targets):
            if not target.enabled or target.weight <= 0.0:
                continue
            obj = target.object
            if obj is None:
                raise RigError(f"target {index + 1} has no object (it was deleted or never set)")
            label = f"target {index + 1} ('{obj.name}')"
            radius, size, fraction, local = 0.0, 0.0, 0.0, None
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
            else:
                raise RigError(f"{label} has an unknown kind '{target.kind}'")
            template = TargetPrimitive(index, obj.name, label, target.kind, None, radius, desired, size,
                                       fraction, target.weight)
            self.entries.append((obj, local, template))
        if not self.entries:
            raise RigError("no enabled target: add one (select an object, then Add Target)")

    @property
    def objects(self):
        return [obj for obj, _, _ in self.entries]

    def at(self, world_of):
        """The targets as world-space primitives, each object's world matrix given by ``world_of``."""
        def one_frame(obj):
            try:
                return np.asarray(world_of(obj), dtype=float)[None]
            except ReferenceError:
                raise RigError(f"target {self._index_of(obj) + 1}'s object was deleted") from None
        return self.along(one_frame)[0]

    def _index_of(self, obj):
        return next(template.index for o, _, template in self.entries if o == obj)

    def along(self, worlds_of):
        """``at`` for every frame of a range at once: ``worlds_of(obj)`` gives an object's world matrices
        over the range (frames, 4, 4; ``Trajectory.worlds``); a list of the frames' primitives, the same
        as ``at`` gives frame by frame (a bake whose targets move by their own F-Curves reads them once)."""
        columns = []
        for obj, local, template in self.entries:
            worlds = np.asarray(worlds_of(obj), dtype=float)
            rotation, origin = worlds[:, :3, :3], worlds[:, :3, 3]
            points = origin[:, None, :] if local is None else local @ rotation.transpose(0, 2, 1) + origin[:, None, :]
            check_position(points, template.label)
            radii = np.full(len(worlds), template.radius)
            if local is not None and template.kind in ("SPHERE", "SPHERE_CENTRE"):
                radii = template.radius * np.linalg.norm(rotation, axis=1).max(axis=1)
            columns.append([template._replace(points=p, radius=float(r)) for p, r in zip(points, radii)])
        return [list(frame) for frame in zip(*columns)]


def evaluated_world(depsgraph):
    """``world_of`` for ``TargetReader.at``: the objects' evaluated world matrices."""
    return lambda obj: np.array(obj.evaluated_get(depsgraph).matrix_world)


def read_targets(settings, intrinsics, depsgraph, spheres):
    """The rig's enabled targets as world-space primitives (the only scene reads of a task)."""
    return TargetReader(settings, intrinsics, spheres).at(evaluated_world(depsgraph))


#: a point, sphere or sphere centre target this far off the line of sight (degrees; behind the eye:
#: up to 180) is servoed by its equidistant feature, until it comes back within BACK_IN_SIGHT: the
#: perspective features serve up to the image plane (89 degrees), so a shift to the side keeps them;
#: the gap between the two angles keeps it from flipping from frame to frame
OUT_OF_SIGHT, BACK_IN_SIGHT = 80.0, 60.0
WIDE_KINDS = ("POINT", "SPHERE_CENTRE", "SPHERE")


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
    tasks, readings, rows = [], [], []
    row = 0
    for p in primitives:
        seen = (p.points - camera_origin) @ camera_rotation
        if wide is not None and p.kind in WIDE_KINDS and update_wide:
            angle = off_sight(seen[0])
            if p.index in wide:
                if angle < BACK_IN_SIGHT:
                    wide.discard(p.index)
            elif angle > OUT_OF_SIGHT:
                wide.add(p.index)
        try:
            if wide is not None and p.index in wide:
                task = _out_of_view(p, seen, with_interaction)
            elif p.kind == "POINT":
                task = point_to_point(seen[0], p.desired[0], with_interaction)
            elif p.kind == "SPHERE":
                task = sphere_to_circle(seen[0], p.radius, p.desired[0], p.desired_size, "RADIUS", with_interaction)
            elif p.kind == "SPHERE_CENTRE":
                task = sphere_to_point(seen[0], p.radius, p.desired[0], with_interaction)
            else:
                task = polygon_to_polygon(seen, p.desired, with_interaction)
        except ServoError as exc:
            raise RigError(f"{p.label}: {exc}") from None
        size = task.error.size
        if with_readings:
            current = task.error[:2 * len(p.desired)].reshape(-1, 2) + p.desired
            readings.append(TargetReading(p.index, p.name, slice(row, row + size),
                                          intrinsics.view_fraction_from_normalized(current),
                                          intrinsics.view_fraction_from_normalized(p.desired), p.desired_radius))
        tasks.append(task)
        rows.append(slice(row, row + size))
        row += size
    if len(tasks) == 1 and primitives[0].weight == 1.0:
        return TaskReading(tasks[0], readings, rows)
    return TaskReading(stack_tasks(tasks, [p.weight for p in primitives]), readings, rows)


def read_tasks(settings, camera_rotation, camera_origin, intrinsics, depsgraph, spheres):
    """The stacked task of the rig's enabled targets, for a camera at (R_wc, origin)."""
    return tasks_for_camera(read_targets(settings, intrinsics, depsgraph, spheres), camera_rotation, camera_origin, intrinsics)


def _mesh_corners(obj, label):
    """The first four vertices of a mesh (its corners), in its own coordinates."""
    if obj.type != "MESH" or len(obj.data.vertices) < 4:
        raise RigError(f"{label} must be a mesh with at least 4 vertices (its corners) to be a polygon target")
    co = np.empty(len(obj.data.vertices) * 3)
    obj.data.vertices.foreach_get("co", co)
    return co.reshape(-1, 3)[:4].copy()
