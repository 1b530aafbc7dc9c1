"""Set Up Eye's decisions, made from the rig itself: which bones are the eyes, the head and the spine
(``find_chain``), where the face looks and where the eye camera goes (``eye_camera_world``).

Names first, as Find Legs does: the usual names of Rigify, Mixamo (``mixamorig:``), CMU/BVH,
VRM/glTF humanoids, MakeHuman, SOMA and Auto-Rig Pro, compared without prefix, case or punctuation;
with no head bone, a neck that carries the face bones (BCN_Epileptic's ``B_Neck``). Where the names
say nothing, the hierarchy: from the bone with the most descendants, the chain that keeps to the
body's centre line (at every branching, the child that is not one of a mirrored pair) up to the
bone that reaches highest at the current frame (the head: past it lie a face or a jaw).

Where the face looks is decided in the world, at the current frame (not from the armature's local
axes or the rest pose): from the left/right pairs the rig has (eyes, shoulders, upper arms, thighs,
feet; named sides) and the world's up, forward = (left - right) x up, turned around for a mirrored
rig; with no pair, the head's mesh (the face lies forward of the neck); then the feet's direction;
with no foot either, the armature's -Y.

The camera goes between the eye bones; without them, at the eyes estimated in the mesh skinned to
the head and its face bones (``EYE_HEIGHT_IN_HEAD``, ``EYE_DEPTH_IN_HEAD``), or from the stature when
no mesh is (``EYES_BELOW_CROWN``, ``EYES_IN_FRONT``): within 2.4 cm of the true eyes on SOMA,
BCN_Epileptic and Rigify (tests/blender/test_third_party_rigs.py, test_setup.py).
"""

import re

import numpy as np
from mathutils import Matrix, Vector

from .chain import is_eye_bone
from .errors import RigError

_LEFT = re.compile(r"(^|[^a-z])(l|left)([^a-z]|$)|^left|left$")
_RIGHT = re.compile(r"(^|[^a-z])(r|right)([^a-z]|$)|^right|right$")

#: normalized names (no prefix, lower case, letters and digits) of a head bone, best first
HEAD_NAMES = ("head", "spine006", "jbipchead", "cheadx", "headx", "headm", "headjnt", "jhead")
#: of the hips (the chain starts at the bone above them)
HIPS_NAMES = ("hips", "hip", "pelvis", "jbipchips", "crootx", "rootx", "hipsm", "spine")
#: words that make a centre-line bone the hips wherever they stand in its name (B_Root_Pelvis_T)
HIPS_WORDS = ("hips", "pelvis")
#: words of paired bones that show the body's sides, most telling first
SIDE_WORDS = ("eye", "shoulder", "clavicle", "upperarm", "arm", "thigh", "upleg", "foot")
_NOT_AN_EYE = ("lid", "brow", "lash", "target", "socket", "ctrl", "track", "mch", "org", "def")


def _plain(name):
    """A bone name without prefix (``mixamorig:``), case or punctuation kept apart: 'left_eye' -> 'left eye'."""
    name = name.rsplit(":", 1)[-1]
    name = re.sub(r"([a-z])([A-Z])", r"\1 \2", name)           # LeftEye -> Left Eye
    return re.sub(r"[^a-z0-9]+", " ", name.lower()).strip()


def _compact(name):
    return _plain(name).replace(" ", "")


def _side(name):
    """'L', 'R' or None, from a bone name's side marker (eye.L, LeftEye, J_Adj_L_FaceEye, c_eye.l)."""
    plain = _plain(name)
    left, right = bool(_LEFT.search(plain)), bool(_RIGHT.search(plain))
    if left == right:
        return None
    return "L" if left else "R"


def _pair(bones, word, exclude=()):
    """(left, right) bones whose names hold ``word`` and a side marker, the shortest names first, or None."""
    found = {"L": [], "R": []}
    for bone in bones:
        compact = _compact(bone.name)
        if word not in compact or any(bad in compact for bad in exclude):
            continue
        side = _side(bone.name)
        if side:
            found[side].append(bone)
    if not found["L"] or not found["R"]:
        return None
    def key(bone):
        return (len(_compact(bone.name)), bone.name)
    return min(found["L"], key=key), min(found["R"], key=key)


def _ancestors(bone):
    chain = []
    while bone is not None:
        chain.append(bone)
        bone = bone.parent
    return chain[::-1]                                           # root first


def _descendants(bone):
    return sum(1 + _descendants(child) for child in bone.children)


def _centre_line(bones, root):
    """From ``root``, the chain that keeps to the centre line: at each branching, the children that are
    not one of a mirrored pair (two children at the same height and distance from their parent, on
    opposite sides); among those, the one with the most descendants."""
    chain = [root]
    bone = root
    while bone.children:
        offsets = {child.name: np.array(child.head_local - bone.head_local) for child in bone.children}
        paired = set()
        for a in bone.children:                                  # same distance, apart: a left/right pair
            for b in bone.children:
                oa, ob = offsets[a.name], offsets[b.name]
                size = max(np.linalg.norm(oa), np.linalg.norm(ob), 1e-9)
                if a != b and abs(np.linalg.norm(oa) - np.linalg.norm(ob)) < 0.05 * size \
                        and np.linalg.norm(oa - ob) > 0.2 * size:
                    paired.update((a.name, b.name))
        centre = [child for child in bone.children if child.name not in paired] or list(bone.children)
        bone = max(centre, key=_descendants)
        chain.append(bone)
    while len(chain) > 2 and not chain[-1].children and ("end" in _compact(chain[-1].name) or "top" in _compact(chain[-1].name)):
        chain.pop()                                              # HeadTop_End, Head_end: not the head
    return chain


class FoundChain:
    """What ``find_chain`` found: ``eye`` (the bone that carries the camera), ``root`` (the chain's first
    bone), ``eyes`` (the left and right eye bones, or None) and ``how`` (names or hierarchy)."""

    def __init__(self, eye, root, eyes, how):
        self.eye, self.root, self.eyes, self.how = eye, root, eyes, how

    def describe(self):
        eyes = f", eyes {self.eyes[0]} and {self.eyes[1]}" if self.eyes else ""
        return f"head '{self.eye}', chain from '{self.root}'{eyes} (found by {self.how})"


def find_chain(armature):
    """``FoundChain`` of ``armature``: the eye bone is the head (the eyes' centre-line ancestor when there
    are eye bones), the root the bone above the hips. RigError when the rig has no such chain."""
    bones = list(armature.data.bones)
    if not bones:
        raise RigError(f"'{armature.name}' has no bones")
    by_compact = {}
    for bone in bones:
        by_compact.setdefault(_compact(bone.name), bone)
    eyes = _pair(bones, "eye", _NOT_AN_EYE)
    head = None
    how = "names"
    if eyes is not None:
        common = [a for a, b in zip(_ancestors(eyes[0]), _ancestors(eyes[1])) if a == b]
        named = [a for a in common if _compact(a.name) in HEAD_NAMES]
        head = named[-1] if named else (common[-1] if common else None)
    if head is None:
        head = next((by_compact[n] for n in HEAD_NAMES if n in by_compact), None)
    if head is None:            # no head bone: a neck that carries the face bones (BCN_Epileptic's B_Neck)
        necks = [b for b in bones if "neck" in _compact(b.name) and len(b.children) >= 2]
        head = max(necks, key=lambda b: len(_ancestors(b))) if necks else None
    path = _ancestors(head) if head is not None else None
    if path is None or len(path) < 2:
        how = "hierarchy"
        top = max((b for b in bones if b.parent is None), key=_descendants)
        path = _centre_line(bones, top)
        # the head: the centre-line bone that reaches highest at this frame (past it: a face, a jaw)
        pose = armature.pose.bones
        height = [float((armature.matrix_world @ pose[b.name].tail).z) for b in path]
        path = path[:height.index(max(height)) + 1]
        head = path[-1]
        if len(path) < 2:
            raise RigError(f"'{armature.name}' has no chain of bones from the hips to a head: give the eye and root bones")
    hips = next((b for b in path[:-1] if _compact(b.name) in HIPS_NAMES), None)
    if hips is None:
        hips = next((b for b in reversed(path[:-1]) if any(w in _compact(b.name) for w in HIPS_WORDS)), path[0])
    index = path.index(hips)
    root = path[index + 1] if index + 1 < len(path) - 1 else hips
    return FoundChain(head.name, root.name, (eyes[0].name, eyes[1].name) if eyes else None, how)


def eye_pair_below(armature, bone_name):
    """The (left, right) eye bones that descend from ``bone_name`` (or are it), or None."""
    pair = _pair(armature.data.bones, "eye", _NOT_AN_EYE)
    if pair is None:
        return None
    for eye in pair:
        if not any(b.name == bone_name for b in _ancestors(eye)):
            return None
    return pair[0].name, pair[1].name


def _world_head(armature, pose_bone):
    return np.array(armature.matrix_world @ pose_bone.head)


def _face_of_mesh(armature, head, up):
    """The horizontal direction from the neck (the head bone's head) to the middle of the mesh skinned
    to the head and its face bones: a face, a nose and a chin lie forward of the neck (13-26 % of the
    head's size on BCN_Epileptic and SOMA). None without such a mesh, or when the mesh is centred on
    the neck within FACE_OFFSET of its size (a cube head: nothing tells)."""
    if head is None or head not in armature.pose.bones:
        return None
    bone = armature.pose.bones[head]
    vertices = _head_vertices(armature, [head] + [b.name for b in bone.children_recursive])
    if vertices is None:
        return None
    offset = vertices.mean(axis=0) - np.array(armature.matrix_world @ bone.head)
    offset -= (offset @ up) * up
    size = float(np.max(np.ptp(vertices, axis=0)))
    if size <= 0.0 or np.linalg.norm(offset) < FACE_OFFSET * size:
        return None
    return offset / np.linalg.norm(offset)


#: a head mesh whose middle is less than this share of its size from the neck tells no direction
FACE_OFFSET = 0.05


def face_frame(armature, head=None):
    """(forward, up, cue) at the current frame: unit vectors in the world, where the face looks (see
    the module docstring) and the world's up made square to it; ``cue`` says what told it. ``head``:
    the head bone, whose mesh tells where the face is when no left/right pair does."""
    pose = armature.pose.bones
    bones = list(armature.data.bones)
    world_up = np.array([0.0, 0.0, 1.0])
    mirrored = armature.matrix_world.to_3x3().determinant() < 0.0
    lateral = None
    for word in SIDE_WORDS:
        pair = _pair(bones, word, _NOT_AN_EYE if word == "eye" else ())
        if pair is None:
            continue
        left, right = (_world_head(armature, pose[b.name]) for b in pair)
        across = left - right
        across -= (across @ world_up) * world_up
        if np.linalg.norm(across) > 1e-6:
            lateral = across / np.linalg.norm(across) * (-1.0 if mirrored else 1.0)
            cue = f"the {word} pair {pair[0].name} / {pair[1].name}" + (" (mirrored rig)" if mirrored else "")
            break
    face = _face_of_mesh(armature, head, world_up) if lateral is None else None
    if lateral is not None:
        forward = np.cross(lateral, world_up)
    elif face is not None:
        forward, cue = face, "the head's mesh (its face forward of the neck)"
    else:
        feet = [b for b in bones if "foot" in _compact(b.name) or "toe" in _compact(b.name)]
        forward = np.zeros(3)
        for bone in feet:
            pb = pose[bone.name]
            forward += np.array(armature.matrix_world @ pb.tail) - np.array(armature.matrix_world @ pb.head)
        forward -= (forward @ world_up) * world_up
        cue = "the feet"
        if np.linalg.norm(forward) < 1e-6:
            forward = np.array(armature.matrix_world.to_3x3() @ Vector((0.0, -1.0, 0.0)))
            forward -= (forward @ world_up) * world_up
            cue = "the armature's -Y (no left/right pair, no feet)"
    if np.linalg.norm(forward) < 1e-9:
        raise RigError(f"cannot tell where '{armature.name}' faces (it lies flat): stand it up at this frame")
    forward /= np.linalg.norm(forward)
    return forward, world_up, cue


#: where the eyes sit in the mesh of a head and its face bones: this share of the way up from its
#: lowest to its highest vertex and from its back to its front (SOMA's 0.52, 0.77; BCN_Epileptic's 0.62, 0.85)
EYE_HEIGHT_IN_HEAD, EYE_DEPTH_IN_HEAD = 0.57, 0.8
#: without a mesh: the eyes this share of the stature below the crown (the highest tail of the head and
#: the bones below it) and in front of the head bone's middle (SOMA's 0.061, 0.031; Rigify's 0.042, 0.049)
EYES_BELOW_CROWN, EYES_IN_FRONT = 0.052, 0.04


def _head_vertices(armature, bone_names):
    """World positions (k, 3) at the current frame of the vertices of meshes deformed by ``armature``
    that follow ``bone_names`` (weight above one half), or None when no mesh is skinned to them."""
    import bpy
    depsgraph = bpy.context.evaluated_depsgraph_get()
    found = []
    for mesh in bpy.context.scene.objects:
        if mesh.type != "MESH" or not any(m.type == "ARMATURE" and m.object == armature for m in mesh.modifiers):
            continue
        groups = {mesh.vertex_groups[n].index for n in bone_names if n in mesh.vertex_groups}
        if not groups:
            continue
        evaluated = mesh.evaluated_get(depsgraph)
        vertices = evaluated.data.vertices
        if len(vertices) != len(mesh.data.vertices):     # a modifier changed the topology: no match
            continue
        world = evaluated.matrix_world
        for vertex in mesh.data.vertices:
            if any(g.group in groups and g.weight > 0.5 for g in vertex.groups):
                found.append(tuple(world @ vertices[vertex.index].co))
    return np.array(found) if len(found) >= 8 else None


def eye_position(armature, head, forward, up):
    """(position, how): where the eyes of a rig with no eye bones are, at the current frame: in the head's mesh
    (``EYE_HEIGHT_IN_HEAD``, ``EYE_DEPTH_IN_HEAD``, centred across) when a mesh is skinned to the
    head bone or the bones below it; else from the stature (``EYES_BELOW_CROWN``, ``EYES_IN_FRONT``)."""
    pose = armature.pose.bones
    world = armature.matrix_world
    head_bone = pose[head]
    names = [head] + [b.name for b in head_bone.children_recursive]
    vertices = _head_vertices(armature, names)
    if vertices is not None:
        centre = vertices.mean(axis=0)
        height, depth = vertices @ up, vertices @ forward
        return (centre - (centre @ up) * up - (centre @ forward) * forward
                + (height.min() + EYE_HEIGHT_IN_HEAD * np.ptp(height)) * up
                + (depth.min() + EYE_DEPTH_IN_HEAD * np.ptp(depth)) * forward), "in the head's mesh"
    points = np.array([tuple(world @ b.head) for b in pose] + [tuple(world @ b.tail) for b in pose])
    heights = points @ up
    crown = max(float(np.array(world @ b.tail) @ up) for b in [head_bone] + list(head_bone.children_recursive))
    stature = crown - heights.min()
    middle = np.array(world @ ((head_bone.head + head_bone.tail) / 2.0))
    middle = middle - (middle @ up) * up
    return middle + (crown - EYES_BELOW_CROWN * stature) * up + EYES_IN_FRONT * stature * forward, "from the stature"


def eye_camera_world(armature, eye, eyes=None):
    """(world matrix, how) of the eye camera at the current frame: between the eyes' centres (the heads
    of the eye bones) when there are eye bones, else where ``eye_position`` puts the eyes of the head
    ``eye``; looking where the face looks (``face_frame``), the image's up the world's up. ``how``
    says, in words, what decided the place and the direction."""
    pose = armature.pose.bones
    forward, up, cue = face_frame(armature, eye)
    if eyes:
        position = 0.5 * (_world_head(armature, pose[eyes[0]]) + _world_head(armature, pose[eyes[1]]))
        place = "between the eye bones"
    elif is_eye_bone([None, eye]):                 # an eye of its own: the camera turns about its centre
        position = _world_head(armature, pose[eye])
        place = "at the eye bone's head"
    else:
        position, place = eye_position(armature, eye, forward, up)
        place = "at the eyes estimated " + place
    z = -forward                                                  # a camera looks down its -Z
    x = np.cross(up, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    world = np.eye(4)
    world[:3, 0], world[:3, 1], world[:3, 2], world[:3, 3] = x, y, z, position
    return Matrix(world.tolist()), f"camera {place}, facing as told by {cue}"


def eye_cameras_world(armature, head, eyes):
    """[(world matrix, how)] of the two eyes' cameras at the current frame: each at its eye bone's head
    (the eye's centre, which it turns about), looking where the face looks (``face_frame``), the
    image's up the world's up: parallel, as eyes on a far target."""
    pose = armature.pose.bones
    forward, up, cue = face_frame(armature, head)
    z = -forward
    x = np.cross(up, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    out = []
    for eye in eyes:
        world = np.eye(4)
        world[:3, 0], world[:3, 1], world[:3, 2], world[:3, 3] = x, y, z, _world_head(armature, pose[eye])
        out.append((Matrix(world.tolist()), f"camera at the head of '{eye}', facing as told by {cue}"))
    return out


def camera_basis(armature, bone_name, camera_world):
    """The ``matrix_basis`` that puts a camera parented to ``bone_name`` (parent type Bone, identity
    parent inverse: it sits in the bone's tail frame) at ``camera_world`` at the current frame."""
    pose_bone = armature.pose.bones[bone_name]
    tail_frame = armature.matrix_world @ pose_bone.matrix @ Matrix.Translation((0.0, pose_bone.bone.length, 0.0))
    return tail_frame.inverted() @ camera_world
