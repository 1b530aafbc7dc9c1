"""The chain Jacobian J(q) from pose matrices (eq. 5), and the chain's own forward kinematics.

A pose bone's armature-space matrix is M = P B, with B = T(location) R(q) S(scale) its
basis and P the frame the basis acts in (parent pose, rest offset). For Euler angles in
order "ABC" (A applied first, R = R_C R_B R_A) the angular velocity in P is

    w = c' u_C + b' R_C u_B + a' R_C R_B u_A,

so each rotation DoF is a revolute joint about a world axis through the bone's head, and
each root translation DoF a prismatic joint along P's axis. ``addon.servo.camera_jacobian``
turns those into the camera twist (camera frame).

``ChainModel`` recomputes the chain's matrices from q alone (rest offsets, the root's
parent pose and the camera offset read once), so a bake need not write the pose and
re-evaluate the armature every frame. It is exact for the usual bone settings; ``exact``
says when it is not (inherit options, a scene that depends on the chain's pose).
"""

import math

import numpy as np
from mathutils import Euler, Matrix, Vector

from ..servo import BLENDER_TO_CAMERA, camera_jacobian
from ..servo.chain_stack import ChainStack, ChainStructure

UNIT = np.eye(3)
AXIS_INDEX = {"X": 0, "Y": 1, "Z": 2}


def _axis_rotation(axis, angle):
    c, s = np.cos(angle), np.sin(angle)
    i, j = (axis + 1) % 3, (axis + 2) % 3
    R = np.eye(3)
    R[i, i], R[i, j], R[j, i], R[j, j] = c, -s, s, c
    return R


def euler_axes(angles, order):
    """3x3 matrix whose column i is the rotation axis of Euler angle i (x, y, z) in the frame P."""
    first, second, third = (AXIS_INDEX[c] for c in order)
    R_third = _axis_rotation(third, angles[third])
    R_second = _axis_rotation(second, angles[second])
    axes = np.empty((3, 3))
    axes[:, third] = UNIT[third]
    axes[:, second] = R_third @ UNIT[second]
    axes[:, first] = R_third @ R_second @ UNIT[first]
    return axes


def camera_frame(camera_world):
    """(R_wc, origin) of a camera's world matrix in the core's convention (x right, y down, z forward)."""
    matrix = np.asarray(camera_world, dtype=float)
    rotation = matrix[:3, :3] / np.linalg.norm(matrix[:3, :3], axis=0)
    return rotation @ BLENDER_TO_CAMERA, matrix[:3, 3].copy()


def basis_inverse(rotation, location, scale):
    """(T R S)^-1 = S^-1 R^T T^-1, written out (np.linalg.inv is slow on 4x4 here)."""
    inverse = np.eye(4)
    linear = rotation.T / np.asarray(scale, dtype=float)[:, None]
    inverse[:3, :3] = linear
    inverse[:3, 3] = -linear @ np.asarray(location, dtype=float)
    return inverse


def chain_jacobian(chain, state, armature_world, pose_matrices, camera_world, locations, scales, eye=0):
    """J (6 x n) of eye camera ``eye`` (at ``camera_world``), from the pose matrices of the chain
    bones (armature space); with two eyes, the columns of the other eye's joints are zero.

    ``locations``/``scales`` are the bones' basis location and scale (the basis rotation
    comes from ``state``).
    """
    axes, pivots = joint_axes(chain, state, armature_world, pose_matrices, locations, scales)
    R_wc, origin = camera_frame(camera_world)
    prismatic = np.array([d.kind == "LOCATION" for d in chain.dofs])
    J = camera_jacobian(axes, pivots, prismatic, R_wc, origin)
    if chain.binocular:
        J = J * chain.moves_eye(eye)
    return J, R_wc, origin


def joint_axes(chain, state, armature_world, pose_matrices, locations, scales):
    """World axes (n, 3) and pivots (n, 3) of the chain's DoF, from evaluated pose matrices."""
    armature_world = np.asarray(armature_world, dtype=float)
    frames, heads = [], []
    for b in range(len(chain.bones)):
        world = armature_world @ np.asarray(pose_matrices[b], dtype=float)
        frames.append(world @ basis_inverse(state.bone_rotation(b), locations[b], scales[b]))
        heads.append(world[:3, 3])
    return axes_from_frames(chain, state, frames, heads)


def axes_from_frames(chain, state, frames, heads):
    """World axes and pivots of the DoF, given each bone's world frame P (before its basis) and head."""
    n = chain.size
    axes = np.empty((n, 3))
    pivots = np.empty((n, 3))
    local = {}
    for i, dof in enumerate(chain.dofs):
        b = dof.bone
        P = frames[b]
        pivots[i] = heads[b]
        if dof.kind == "ROTATION":
            if b not in local:
                # in a mirrored frame (det < 0) a positive angle turns the other way in the world
                local[b] = P[:3, :3] @ euler_axes(state.euler[b], chain.orders[b]) * (1.0 if _determinant3(P) >= 0.0 else -1.0)
            axis = local[b][:, dof.axis]
            axes[i] = axis / np.linalg.norm(axis)
        else:   # a unit of location moves the head along P's (scaled) axis
            axes[i] = P[:3, dof.axis]
    return axes, pivots


def _determinant3(matrix):
    """The determinant of a matrix's upper-left 3 x 3, in plain arithmetic (no LAPACK call)."""
    (a, b, c), (d, e, f), (g, h, i) = (row[:3] for row in np.asarray(matrix)[:3].tolist())
    return a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)


def affine_inverse(matrix):
    """The inverse of a 4 x 4 affine matrix (last row 0 0 0 1), in closed form and double precision.

    numpy's LAPACK inverse may wait milliseconds for its threads on a busy machine (measured: 4 ms a
    call for a 4 x 4 with the other core loaded); a chain model inverts a dozen when a bake starts.
    """
    (a, b, c, x), (d, e, f, y), (g, h, i, z) = np.asarray(matrix, dtype=float)[:3].tolist()
    # the cofactors: the rows' cross products (row 1 x row 2, row 2 x row 0, row 0 x row 1), in plain floats
    # (``np.cross`` costs 15 us a call on vectors this small)
    c00, c01, c02 = e * i - f * h, f * g - d * i, d * h - e * g
    c10, c11, c12 = h * c - i * b, i * a - g * c, g * b - h * a
    c20, c21, c22 = b * f - c * e, c * d - a * f, a * e - b * d
    determinant = a * c00 + b * c01 + c * c02
    if determinant == 0.0:
        raise ZeroDivisionError("the matrix has a zero scale")
    rows = [[c00 / determinant, c10 / determinant, c20 / determinant],
            [c01 / determinant, c11 / determinant, c21 / determinant],
            [c02 / determinant, c12 / determinant, c22 / determinant]]
    return np.array([[*row, -(row[0] * x + row[1] * y + row[2] * z)] for row in rows] + [[0.0, 0.0, 0.0, 1.0]])


class ChainModel:
    """Forward kinematics of the chain from q: armature-space pose matrices and the camera's world matrix.

    Built from the evaluated scene once (rest offsets, the root's parent pose, each camera's
    offset from its eye bone, the bones' location and scale channels; the pose of any bone
    between a bone and its chain parent, which the chain does not drive); ``update_root`` takes
    the root's parent pose and the armature's world matrix of a new frame. The bake's hot
    path runs on mathutils matrices (single precision, as Blender's own evaluation): on
    4x4 matrices its products cost a tenth of numpy's call overhead.
    """

    def __init__(self, chain, armature_world, parent_matrix, pose_matrices, camera_world, locations, scales):
        from .chain import carriers
        armature = chain.armature.data.bones
        pose = chain.armature.pose.bones
        self.chain = chain
        self.locations = np.array(locations, dtype=float).reshape(-1, 3)
        self.scales = np.array(scales, dtype=float).reshape(-1, 3)
        rest_offsets = []
        for index, (name, between) in enumerate(zip(chain.bones, carriers(chain.armature, chain))):
            bone = armature[name]
            rest = np.array(bone.matrix_local)
            parent = chain.parents[index]
            if parent < 0:
                parent_rest = np.array(bone.parent.matrix_local) if bone.parent else np.eye(4)
            else:
                parent_rest = np.array(armature[chain.bones[parent]].matrix_local)
            offset = np.eye(4)
            for carrier in between:          # a bone the chain does not drive: its pose now, kept
                carrier_rest = np.array(armature[carrier].matrix_local)
                offset = offset @ affine_inverse(parent_rest) @ carrier_rest @ np.array(pose[carrier].matrix_basis)
                parent_rest = carrier_rest
            rest_offsets.append(offset @ affine_inverse(parent_rest) @ rest)
        self.rest_offsets = np.array(rest_offsets)
        cameras = np.asarray(camera_world, dtype=float).reshape(-1, 4, 4)
        armature_world = np.asarray(armature_world, dtype=float)
        self.camera_offsets = [affine_inverse(armature_world @ np.asarray(pose_matrices[eye], dtype=float)) @ world
                               for eye, world in zip(chain.eyes, cameras)]
        self.camera_offset = self.camera_offsets[0]
        self._moves = [chain.moves_eye(k) for k in range(len(chain.eyes))] if chain.binocular else None
        self.moves_root = any(d.kind == "LOCATION" for d in chain.dofs)
        self.armature_world = self.parent_matrix = None
        self._structure = False
        self._prepare()
        self.update_root(armature_world, parent_matrix)

    @staticmethod
    def exact(chain):
        """None when the model reproduces Blender's evaluation, else the reason it may not."""
        from .chain import carriers
        armature = chain.armature.data.bones
        for name in chain.bones + [b for between in carriers(chain.armature, chain) for b in between]:
            bone = armature[name]
            if not bone.use_inherit_rotation or bone.inherit_scale != "FULL" or not bone.use_local_location \
                    or bone.use_relative_parent:
                return f"bone '{name}' does not use the default parent inheritance"
        return None

    def update_root(self, armature_world, parent_matrix):
        armature_world = np.asarray(armature_world, dtype=float)
        parent_matrix = np.asarray(parent_matrix, dtype=float)
        if self.armature_world is not None and np.array_equal(armature_world, self.armature_world) \
                and np.array_equal(parent_matrix, self.parent_matrix):
            return                       # the same root: the last pose computed stays valid
        self.armature_world, self.parent_matrix = armature_world, parent_matrix
        self._world = Matrix(self.armature_world.tolist())
        self._world_linear = self._world.to_3x3()
        self._parent = Matrix(self.parent_matrix.tolist())
        self._last = None
        self._views_at = None            # (a state's key, its stacked views): ``stacked_jacobians``'

    def _prepare(self):
        """The mathutils constants of the hot path (3x3 and 4x4 products cost ~0.05 us there,
        against ~0.7 us for a numpy call on arrays this small)."""
        self._rest = [Matrix(r.tolist()) for r in self.rest_offsets]
        self._offsets = [Matrix(offset.tolist()) for offset in self.camera_offsets]
        self._locations = [Vector(v) for v in self.locations]
        self._scale_vectors = [Vector(v) for v in self.scales]
        # per bone with DoFs, in the order they first appear: its DoFs' (stage of the Euler angle or -1,
        # location axis or -1); and the permutation that puts the columns made bone by bone in DoF order
        plan, made = {}, []
        for index, dof in enumerate(self.chain.dofs):
            order = self.chain.orders[dof.bone]
            entry = (order.index("XYZ"[dof.axis]), -1) if dof.kind == "ROTATION" else (-1, dof.axis)
            plan.setdefault(dof.bone, []).append(entry)
            made.append((dof.bone, index))
        self._bone_plan = [(bone, entries, any(stage >= 0 for stage, _ in entries)) for bone, entries in plan.items()]
        made_order = [index for _, index in sorted(made, key=lambda pair: list(plan).index(pair[0]))]
        self._columns_order = None if made_order == list(range(len(made))) else np.argsort(made_order)
        # each bone's order letters with the indices of its angles
        # each bone's axes first, second, third (indices) and +1 when the order is a cyclic one of XYZ, -1 otherwise
        self._orders = [(*(_LETTER[letter] for letter in order), 1.0 if order in ("XYZ", "YZX", "ZXY") else -1.0)
                        for order in self.chain.orders]

    def _forward(self, state):
        """``_forward_values`` for ``state`` (its root location only when the root translates)."""
        return self._forward_values(state.euler.tolist(), state.location.tolist() if self.moves_root else None)

    def _forward_values(self, eulers, location):
        """(pose matrices, frames P before each basis, Euler objects, ``_camera``) of the bones,
        armature space, as mathutils matrices, for the Euler angles ``eulers`` (bones lists of 3, q order) and the
        root's ``location`` (used when the root translates). The last result is kept (the bake
        measures a pose, then servoes from it next frame): the lists must not change afterwards."""
        last = self._last
        if last is not None:
            last_eulers, last_location = last[0]
            if (last_eulers is eulers and last_location is location) or last[0] == (eulers, location):
                return last[1]
        key = (eulers, location)
        matrix = self._parent
        matrices, frames, angles = [], [], []
        locations = self._locations if location is None else [Vector(location), *self._locations[1:]]
        for values, rest, order, location_now, scale, parent in zip(eulers, self._rest, self.chain.orders, locations,
                                                                    self._scale_vectors, self.chain.parents):
            frame = (matrix if parent == len(matrices) - 1 else (matrices[parent] if parent >= 0 else self._parent)) @ rest
            euler = Euler(values, order)
            matrix = frame @ Matrix.LocRotScale(location_now, euler, scale)
            matrices.append(matrix)
            frames.append(frame)
            angles.append(euler)
        result = (matrices, frames, angles, [self._camera(matrices, eye) for eye in range(len(self._offsets))])
        self._last = (key, result)
        return result

    def pose_matrices(self, state):
        """Armature-space matrices of the chain bones for ``state`` (bones, 4, 4)."""
        return np.array([np.array(m) for m in self._forward(state)[0]])

    def camera_world(self, pose_matrices, eye=0):
        return self.armature_world @ pose_matrices[self.chain.eyes[eye]] @ self.camera_offsets[eye]

    def _camera(self, matrices, eye=0):
        """(x, y, z, origin, world -> camera rotation, [its numpy (R_wc, origin) or None], world matrix) of
        eye camera ``eye`` in the core's convention (x right, y down, z forward), world; the rotation's rows
        are x, y, z; the last, the camera object's world matrix (as Blender's ``matrix_world``)."""
        camera = self._world @ matrices[self.chain.eyes[eye]] @ self._offsets[eye]
        columns = camera.to_3x3().col
        x, y, z = columns[0].normalized(), -columns[1].normalized(), -columns[2].normalized()
        return x, y, z, camera.translation, Matrix((x, y, z)), [None], camera

    def camera_pose(self, state, eye=0):
        """(R_wc, origin) of eye camera ``eye`` for ``state``."""
        return _camera_arrays(self._forward(state)[3][eye])

    def camera_matrix(self, state, eye=0):
        """The world matrix (mathutils) of eye camera ``eye``'s object for ``state`` (the one the model
        keeps for that pose: not to be modified)."""
        return self._forward(state)[3][eye][6]

    def structure(self):
        """The ``ChainStructure`` the model shares with the rigs it can be stacked with
        (``stacked_jacobians``); None for two eyes (each eye's J moves only its joints)."""
        if self._structure is False:
            chain = self.chain
            if len(chain.eyes) != 1 or self._moves is not None:
                self._structure = None
            else:
                dofs = tuple((dof.bone, chain.orders[dof.bone].index("XYZ"[dof.axis]), -1) if dof.kind == "ROTATION"
                             else (dof.bone, -1, dof.axis) for dof in chain.dofs)
                self._structure = ChainStructure(tuple(chain.parents), tuple(chain.orders), dofs, chain.eyes[0])
        return self._structure

    def views_at(self, state):
        """The views [(J, R_wc, origin)] ``stacked_jacobians`` last computed, when it was for ``state``'s pose
        (and this root), else None: a crowd's rig checked after the evaluation (``Prediction.holds``) and
        stepped before the next from the same pose computes them once."""
        found = self._views_at
        if found is not None and found[0] == _state_key(state):
            return found[1]
        return None

    def camera_at(self, state):
        """(origin, axes) of the eye camera in ``views_at(state)`` as plain floats, the axes (rows of 3) its
        world matrix's columns with their scale taken out (the core's y and z turned back), or None."""
        views = self.views_at(state)
        if views is None:
            return None
        found = self._views_at
        if found[2] is None:
            _, R_wc, origin = views[0]
            self._views_at = found = (found[0], views, (origin.tolist(), (R_wc @ BLENDER_TO_CAMERA).tolist()))
        return found[2]

    def jacobian(self, state, eye=0):
        """(J, R_wc, origin, None) for ``state``: eye camera ``eye``'s twist's columns (camera frame)
        of every DoF, a revolute joint about its Euler axis or the root's translation (with two
        eyes, zero for the other eye's joints).

        A bone's Euler axes (R = R3 R2 R1; stages first, second, third) in the camera frame F, from its
        P's columns: the third's is its own axis, the second's turned by R3, the first's by R3 R2. In
        closed form, for a cyclic order (a, b, c): R3 e_b = cos t3 e_b - sin t3 e_a and R3 R2 e_a =
        cos t2 (cos t3 e_a + sin t3 e_b) - sin t2 e_c (the other orders: the signs of the sines flipped).
        (Inline, the Vectors extended as tuples: the bake's and a crowd's most called kinematics.)"""
        matrices, frames, eulers, cameras = self._forward(state)
        _, _, _, origin, to_camera, _, _ = cameras[eye]
        world = self._world
        handedness = 1.0 if to_camera.determinant() >= 0.0 else -1.0     # w is an axial vector
        to_camera_world = to_camera @ self._world_linear
        orders = self._orders
        cos, sin = math.cos, math.sin
        # bone by bone, in the camera frame: R (a x l) = det(R) (R a x R l) for the rotation R to the camera
        values = []
        extend = values.extend
        for bone, entries, rotates in self._bone_plan:
            frame = to_camera_world @ frames[bone].to_3x3()
            if rotates:
                a, b, c, sign = orders[bone]
                columns = frame.col
                along_a, along_b, along_c = columns[a], columns[b], columns[c]
                euler = eulers[bone]
                t2, t3 = euler[b], euler[c]
                c2, s2, c3, s3 = cos(t2), sin(t2), cos(t3), sin(t3)
                axes = ((along_a * (c2 * c3) + along_b * (sign * c2 * s3) - along_c * (sign * s2)).normalized(),
                        (along_b * c3 - along_a * (sign * s3)).normalized(), along_c.normalized())
                # w's handedness, and a mirrored frame (a positive angle turns the other way)
                turn = handedness if frame.determinant() * handedness >= 0.0 else -handedness
                if turn != 1.0:
                    axes = tuple(axis * turn for axis in axes)
                lever = to_camera @ (origin - world @ matrices[bone].translation)
            for stage, location_axis in entries:
                if stage >= 0:
                    axis = axes[stage]
                    extend(axis.cross(lever)[:])
                    extend(axis[:])
                else:   # a unit of location moves the root's head along P's (scaled) axis
                    extend((to_camera_world @ frames[0].to_3x3()).col[location_axis][:])
                    extend(_NO_TURN)
        J = np.array(values).reshape(-1, 6).T
        if self._columns_order is not None:
            J = J[:, self._columns_order]
        if self._moves is not None:
            J = J * self._moves[eye]
        return (J, *_camera_arrays(cameras[eye]), None)


class JacobianRequest:
    """What ``RigSession.stepping`` asks its driver for when it runs on its own kinematics: the views of
    ``state``, per eye camera (J, R_wc, origin), as ``model.jacobian`` gives them (``alone``), which
    ``stacked_jacobians`` computes for many rigs at once."""

    __slots__ = ("model", "state")

    def __init__(self, model, state):
        self.model, self.state = model, state

    def alone(self):
        return [self.model.jacobian(self.state, eye)[:3] for eye in range(len(self.model.camera_offsets))]


#: below this many rigs of one structure each is computed alone (the stacked arrays would cost more)
SMALLEST_STACK = 4
_stacks = {}          # the models of a group (ids) -> (the models, their ChainStack, the roots stacked, their arrays)


def stacked_jacobians(requests):
    """``request.alone()`` for each ``JacobianRequest``: the requests whose models share a structure (at least
    ``SMALLEST_STACK`` of them) in stacked calls (``servo.chain_stack``: double precision, where a model alone
    is single, as Blender's own evaluation), those of a pose already computed so (``ChainModel.views_at``)
    as they were. A list, in order, of each request's views or the exception it raised alone. Never raises."""
    results = [None] * len(requests)
    for group in _stackable(requests, results).values():
        done = _stacked_or_none([requests[i] for i in group]) if len(group) >= SMALLEST_STACK else [None] * len(group)
        for index, views in zip(group, done):
            results[index] = views
    for index, views in enumerate(results):
        if views is None:
            try:
                results[index] = requests[index].alone()
            except Exception as exc:
                results[index] = exc
    return results


def keep_stacked_views(requests):
    """The views of each group of at least ``SMALLEST_STACK`` requests of one structure computed in stacked calls
    and kept on their models (``ChainModel.views_at``); nothing computed for the others (their checks and
    steps use their own ``ChainModel``). Never raises."""
    for group in _stackable(requests, [None] * len(requests)).values():
        if len(group) >= SMALLEST_STACK:
            _stacked_or_none([requests[i] for i in group])


def _stackable(requests, results):
    """The indices of the requests that need computing, by their model's structure (None-structured ones
    left out); ``results`` is given the views already kept for a request's pose."""
    groups = {}
    for index, request in enumerate(requests):
        try:
            known = request.model.views_at(request.state)
            if known is not None:                    # (computed for this pose right after its step)
                results[index] = known
                continue
            structure = request.model.structure()
        except Exception:
            structure = None
        if structure is not None:
            groups.setdefault(structure, []).append(index)
    return groups


def _stacked_or_none(requests):
    try:
        return _stacked(requests)
    except Exception:                                # (inputs no check foresaw): each alone
        return [None] * len(requests)


def forget_stacks():
    """Drop the stacks kept for crowds (file load, unregister: their models go with their sessions)."""
    _stacks.clear()


def _stacked(requests):
    models = tuple(request.model for request in requests)
    key = tuple(map(id, models))
    found = _stacks.get(key)
    if found is None:
        if len(_stacks) >= 64:                        # (crowds of that many structures: made again)
            _stacks.clear()
        stack = ChainStack(models[0].structure(), [m.rest_offsets for m in models], [m.camera_offsets[0] for m in models],
                           [m.locations for m in models], [m.scales for m in models])
        found = _stacks[key] = [models, stack, None, None]
    _, stack, roots, _ = found
    now = [(m.armature_world, m.parent_matrix) for m in models]
    if roots is None or any(a is not b or c is not d for (a, c), (b, d) in zip(now, roots)):
        found[2], found[3] = now, (np.array([w for w, _ in now]), np.array([p for _, p in now]))
    worlds, parents = found[3]
    states = [request.state for request in requests]
    eulers = np.array([state.euler for state in states])
    finite = np.isfinite(eulers.sum())
    root = np.array([state.location for state in states]) if models[0].moves_root else None
    J, R_wc, origin = stack.views(eulers, root, worlds, parents)
    if not (finite and np.isfinite(J.sum())):           # (a rig's angles not finite: each alone, as the model says)
        return [None] * len(requests)
    J.flags.writeable = R_wc.flags.writeable = origin.flags.writeable = False     # (kept: ``views_at``)
    views = [[one] for one in zip(J, R_wc, origin)]
    for model, state, seen in zip(models, states, views):
        model._views_at = (_state_key(state), seen, None)
    return views


def _state_key(state):
    return state.euler.tobytes() + state.location.tobytes()


def _camera_arrays(camera):
    """(R_wc, origin) as read-only numpy arrays of one ``ChainModel._camera`` entry, made once for it (a
    bake's step and its measure after it see the same pose)."""
    arrays = camera[5]
    if arrays[0] is None:        # (double precision, as the targets: mixed with single, numpy converts at every product)
        rotation, origin = np.array(camera[4], dtype=float).T, np.array(camera[3], dtype=float)
        rotation.flags.writeable = origin.flags.writeable = False
        arrays[0] = (rotation, origin)
    return arrays[0]


_LETTER = {"X": 0, "Y": 1, "Z": 2}
_NO_TURN = (0.0, 0.0, 0.0)
