"""Bake: step the servo over a frame range and key every chain channel each frame.

With ``layer`` the chain moves over the motion it already has (a walk, a BVH clip): the
servo integrates offsets on top of the base pose of every frame, and the keys go to the gaze
layer (``layer.py``: an NLA track above the base action), never into the base action.

The chain's state stays in arrays during the bake; where the servo may use its own
forward kinematics (``RigSession.model_blocker``), only the scene's other animation is
evaluated per frame (the armature is not re-evaluated), otherwise the pose is written
and the depsgraph updated each frame. Keys are written once at the end, in bulk, and
only replace the chain's keys inside the range (``keys.replace_keys``); they are marked
as generated keys. The image error is keyed as custom properties (``live.py``).
"""

import numpy as np

from .chain import build_chain
from .errors import RigError
from .keys import remove_keys, replace_keys
from .live import ERROR_PROPERTY, write_error_properties
from .pose import rotation_data_path
from .session import RigSession, frame_time_step


class Bake:
    """A bake in progress: ``advance`` until ``done``, then ``finish`` (or ``cancel``).

    ``exact`` takes the depsgraph path even where the chain's own kinematics would do.
    """

    def __init__(self, scene, armature, frame_start, frame_end, depsgraph_of, exact=False, layer=False):
        if frame_end < frame_start:
            raise RigError(f"the bake range is empty (start {frame_start} is after end {frame_end})")
        self.scene = scene
        self.armature = armature
        self.depsgraph_of = depsgraph_of          # () -> the evaluated depsgraph
        self.session = RigSession(armature, scene)
        self.frames = list(range(frame_start, frame_end + 1))
        self.original_frame = scene.frame_current
        self.blocker = "asked for the exact path" if exact else self.session.model_blocker()
        self.dt = frame_time_step(scene) / max(1, scene.frame_step)
        self.position = 0
        self.channel_rows = []
        self.errors = []
        self.labels = None
        self.state = None
        self.previous = None
        self.layer = layer
        self.offsets = None            # layer mode: q minus the base q
        self._unmute = None
        if layer:
            from .layer import gaze_muted
            self._unmute = gaze_muted(armature)      # the bake reads the base motion alone
            self._unmute.__enter__()

    @property
    def use_model(self):
        return self.blocker is None

    @property
    def done(self):
        return self.position >= len(self.frames)

    @property
    def progress(self):
        return self.position / len(self.frames)

    def _measure_after(self, state, primitives):
        """The error seen at this frame with ``state`` (what the frame will show)."""
        if self.use_model:
            return self.session.measure_with_model(state, primitives)
        state.write()
        self.depsgraph_of().update()
        return self.session.step(state, self.depsgraph_of(), 0.0).error

    def advance(self):
        """Servo one frame of the range."""
        frame = self.frames[self.position]
        self.scene.frame_set(frame)
        depsgraph = self.depsgraph_of()
        if self.layer:
            return self._advance_layered(frame, depsgraph)
        if self.state is None:
            self.state = self.session.read_state()
            outcome = self.session.step(self.state, depsgraph, 0.0)
            error = outcome.error
        else:
            if not self.use_model:
                self.state.write()
                depsgraph.update()
            outcome = self.session.step(self.state, depsgraph, self.dt, use_model=self.use_model)
            self.state = outcome.state
            error = self._measure_after(self.state, outcome.primitives)
        if self.labels is None:
            self.labels = outcome.labels
        elif outcome.labels != self.labels:
            raise RigError(f"the targets changed during the bake at frame {frame}")
        self.previous = self.state.channels(self.previous)
        self.channel_rows.append([v for _, values in self.previous for v in values])
        self.errors.append(error)
        self.position += 1

    def _advance_layered(self, frame, depsgraph):
        base = self.session.read_state()               # the base motion's pose at this frame
        state = base.copy()
        if self.offsets is None:
            self.offsets = np.zeros(base.q.size)
            outcome = self.session.step(state, depsgraph, 0.0)
            error = outcome.error
        else:
            state.q = base.q + self.offsets
            if not self.use_model:
                state.write()
                depsgraph.update()
            outcome = self.session.step(state, depsgraph, self.dt, use_model=self.use_model, motion_q=self.offsets)
            state = outcome.state
            self.offsets = state.q - base.q
            error = self._measure_after(state, outcome.primitives)
        if self.labels is None:
            self.labels = outcome.labels
        elif outcome.labels != self.labels:
            raise RigError(f"the targets changed during the bake at frame {frame}")
        self.state = state
        self.previous = state.channels(self.previous)
        self.channel_rows.append([v for _, values in self.previous for v in values])
        self.errors.append(error)
        self.position += 1

    def _finish_layered(self, frames, values):
        from .layer import key_totals, layer_keys_target
        self._release()
        paths = [path for path, _ in self.previous]
        names = (self.session.chain.bones + [self.session.chain.bones[0]])[:len(paths)]
        layer, _ = key_totals(self.armature, paths, frames, values, group_names=names)
        write_error_properties(layer_keys_target(layer), frames, np.array(self.errors), self.labels, owner=self.armature)

    def _release(self):
        if self._unmute is not None:
            self._unmute.__exit__(None, None, None)
            self._unmute = None

    def finish(self):
        """Write the keys of the whole range and go back to the frame the bake started from."""
        frames = np.array(self.frames[:self.position], dtype=float)
        if self.layer:
            self._finish_layered(frames, np.array(self.channel_rows))
            self.scene.frame_set(self.original_frame)
            return
        values = np.array(self.channel_rows)
        column = 0
        names = self.session.chain.bones + [self.session.chain.bones[0]]
        for (path, channel), name in zip(self.previous, names):
            for index in range(len(channel)):
                replace_keys(self.armature, path, index, frames, values[:, column], group_name=name)
                column += 1
        write_error_properties(self.armature, frames, np.array(self.errors), self.labels)
        self.state.write()
        self.scene.frame_set(self.original_frame)

    def cancel(self):
        self._release()
        self.scene.frame_set(self.original_frame)


def clear_baked_keys(armature, frame_start, frame_end):
    """Remove the generated keys of the chain's channels and of the error properties in the range,
    in the armature's action and in its gaze layer (which goes when it is left empty)."""
    from .layer import remove_layer_keys
    chain = build_chain(armature, armature.eye_servo)
    removed = 0
    paths = []
    for name, mode in zip(chain.bones, chain.rotation_modes):
        path = f'pose.bones["{name}"].{rotation_data_path(mode)}'
        paths.append(path)
        for index in range(4 if mode in ("QUATERNION", "AXIS_ANGLE") else 3):
            removed += remove_keys(armature, path, index, frame_start, frame_end)
        paths.append(f'pose.bones["{name}"].location')
        for index in range(3):
            removed += remove_keys(armature, f'pose.bones["{name}"].location', index, frame_start, frame_end)
    properties = [f'["{k}"]' for k in armature.keys() if k.startswith(ERROR_PROPERTY)]
    for prop in properties:
        removed += remove_keys(armature, prop, 0, frame_start, frame_end)
    removed += remove_layer_keys(armature, paths + properties, frame_start, frame_end)
    return removed
