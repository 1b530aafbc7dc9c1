"""RNA data paths of pose bones and custom properties, escaped as Blender escapes them.

A bone or property name may hold a double quote or a backslash (``spine "low"``); inside a data
path it is written escaped (``pose.bones["spine \\"low\\""]``), as ``bpy.utils.escape_identifier``
and Blender's own ``path_from_id`` do. Every path the add-on keys, reads or removes is built here.
"""

import bpy

_BONES = 'pose.bones["'


def bone_path(name, attribute=None):
    """``pose.bones["<name>"]`` (escaped), followed by ``.attribute`` when given."""
    path = f'{_BONES}{bpy.utils.escape_identifier(name)}"]'
    return path if attribute is None else f"{path}.{attribute}"


def property_path(key):
    """``["<key>"]`` (escaped): the data path of a custom property."""
    return f'["{bpy.utils.escape_identifier(key)}"]'


def bone_of(data_path):
    """The bone name a ``pose.bones["..."]`` data path refers to (unescaped), or None."""
    if not data_path.startswith(_BONES):
        return None
    escaped = False
    for end in range(len(_BONES), len(data_path)):
        character = data_path[end]
        if escaped:
            escaped = False
        elif character == "\\":
            escaped = True
        elif character == '"':
            return bpy.utils.unescape_identifier(data_path[len(_BONES):end])
    return None
