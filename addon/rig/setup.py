"""Set Up Eye's decisions, made from the rig itself: which bones are the eyes, the head and the spine
(``find_chain``), where the face looks and where the eye camera goes (``eye_camera_world``).

Names first, as Find Legs does: the usual names of Rigify, Mixamo (``mixamorig:``), CMU/BVH,
VRM/glTF humanoids, MakeHuman, SOMA and Auto-Rig Pro, compared without prefix, case or punctuation.
Where the names say nothing, the hierarchy: from the bone with the most descendants, the chain that
keeps to the body's centre line (at every branching, the child that is not one of a mirrored pair)
up to the bone that reaches highest at the current frame (the head: past it lie a face or a jaw).

Where the face looks is decided in the world, at the current frame (not from the armature's local
axes or the rest pose): from the left/right pairs the rig has (eyes, shoulders, upper arms, thighs,
feet; named sides) and the world's up, forward = (left - right) x up, turned around for a mirrored
rig; with no pair, the feet's direction; with no foot either, the armature's -Y.
"""

import re

import numpy as np
from mathutils import Matrix, Vector

from .errors import RigError

_LEFT = re.compile(r"(^|[^a-z])(l|left)([^a-z]|$)|^left|left$")
_RIGHT = re.compile(r"(^|[^a-z])(r|right)([^a-z]|$)|^right|right$")

#: normalized names (no prefix, lower case, letters and digits) of a head bone, best first
HEAD_NAMES = ("head", "spine006", "jbipchead", "cheadx", "headx", "headm", "headjnt", "jhead")
#: of the hips (the chain starts at the bone above them)
HIPS_NAMES = ("hips", "hip", "pelvis", "jbipchips", "crootx", "rootx", "hipsm", "spine")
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
    hips = next((b for b in path[:-1] if _compact(b.name) in HIPS_NAMES), path[0])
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


def face_frame(armature):
    """(forward, up) unit vectors in the world at the current frame: where the face looks (see the
    module docstring) and the world's up made square to it."""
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
            break
    if lateral is not None:
        forward = np.cross(lateral, world_up)
    else:
        feet = [b for b in bones if "foot" in _compact(b.name) or "toe" in _compact(b.name)]
        forward = np.zeros(3)
        for bone in feet:
            pb = pose[bone.name]
            forward += np.array(armature.matrix_world @ pb.tail) - np.array(armature.matrix_world @ pb.head)
        forward -= (forward @ world_up) * world_up
        if np.linalg.norm(forward) < 1e-6:
            forward = np.array(armature.matrix_world.to_3x3() @ Vector((0.0, -1.0, 0.0)))
            forward -= (forward @ world_up) * world_up
    if np.linalg.norm(forward) < 1e-9:
        raise RigError(f"cannot tell where '{armature.name}' faces (it lies flat): stand it up at this frame")
    forward /= np.linalg.norm(forward)
    return forward, world_up


def eye_camera_world(armature, eye, eyes=None):
    """The eye camera's world matrix at the current frame: between the eyes' centres (the heads of the
    eye bones) when there are eye bones, else at the middle of the ``eye`` bone; looking where the
    face looks (``face_frame``), the image's up the world's up."""
    pose = armature.pose.bones
    forward, up = face_frame(armature)
    if eyes:
        position = 0.5 * (_world_head(armature, pose[eyes[0]]) + _world_head(armature, pose[eyes[1]]))
    else:
        bone = pose[eye]
        position = np.array(armature.matrix_world @ ((bone.head + bone.tail) / 2.0))
    z = -forward                                                  # a camera looks down its -Z
    x = np.cross(up, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    world = np.eye(4)
    world[:3, 0], world[:3, 1], world[:3, 2], world[:3, 3] = x, y, z, position
    return Matrix(world.tolist())


def camera_basis(armature, bone_name, camera_world):
    """The ``matrix_basis`` that puts a camera parented to ``bone_name`` (parent type Bone, identity
    parent inverse: it sits in the bone's tail frame) at ``camera_world`` at the current frame."""
    pose_bone = armature.pose.bones[bone_name]
    tail_frame = armature.matrix_world @ pose_bone.matrix @ Matrix.Translation((0.0, pose_bone.bone.length, 0.0))
    return tail_frame.inverted() @ camera_world
