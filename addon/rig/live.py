"""Live servo while the timeline plays: the body of the frame-change handler.

For every armature whose ``eye_servo.live`` is on: when the frame advances by one step
(playback), read the targets at this frame, run one servo step with dt = frame step /
fps, write the pose and, if ``record`` is on, key it. When the frame jumps (scrubbing,
jumping to the start), re-read the pose at that frame and start again from it without
integrating. With passive perception on, the behaviour picks the target each frame (its
state is saved on the rig every frame; jumping to the scene's start resets it). Errors go
to the rig's ``status`` (and the console once per message); the handler never raises.
Rigs a bake is stepping (``baking``) are left alone. Every rig, whatever its targets, is one
general step a frame (``RigSession.step``), as in a bake.

A rig whose inputs at the coming frame are known without evaluating it (its own kinematics, a fixed
root, targets moved by their own F-Curves: ``prediction.py``) takes that step in
``frame_change_pre`` (``on_frame_change_pre``), so that Blender evaluates the frame once, with the
new pose; ``frame_change_post`` then checks the prediction against Blender's evaluation and, if it
does not hold, puts the pose back and serves the rig after the evaluation from then on.
"""

import math

import numpy as np

from .errors import RigError
from . import kinematics
from .kinematics import JacobianRequest, forget_stacks, keep_stacked_views
from .keys import replace_channel_keys, replace_keys
from .paths import property_path
from .prediction import Prediction
from .session import RigSession, frame_time_step, gain_note, run_step, run_steps

ERROR_PROPERTY = "eye_servo_error"


class LiveRig:
    """What the handler remembers of one live rig between frames."""

    def __init__(self, session, state, frame, signature, scene):
        self.session = session
        self.use_model = session.model_blocker() is None
        self.state = state
        self.frame = frame
        self.signature = signature
        self.scene = scene.as_pointer()
        self.previous_channels = None
        self.perception = None         # passive perception (behavior.Perception) when it is on
        self.rest_q = state.q.copy()   # where passive perception rests: the pose it started from
        self.prediction = None         # its targets over the scene's range, when it is served before evaluation
        self.served = None             # (frame, state before the step) of the step taken in frame_change_pre
        self.tried = False             # whether the prediction was tried (on the first step that plays on)


_rigs = {}
_reported = {}
#: Rigs (``as_pointer``) whose prediction failed, with the settings' signature it failed with: they are
#: served after Blender's evaluation until their settings change.
_unpredictable = {}
#: Whether rigs may be served before Blender evaluates the frame (``prediction.py``); False: always after.
PREDICT = True
#: Armatures a bake is stepping now (``as_pointer``): the handler leaves them alone, or every
#: ``frame_set`` of the bake would also servo (and write) them live.
baking = set()


def reset():
    """Forget every live rig and every bake in progress (file load, unregister)."""
    _rigs.clear()
    _reported.clear()
    _unpredictable.clear()
    _scanned.clear()
    baking.clear()
    forget_stacks()
    global _counted_for
    _counted_for = None


def settings_signature(armature):
    """What, if changed, needs a new session (chain, limits, law or targets: a session reads the
    targets' settings once, ``RigSession.freeze_targets``). (Each pointer and the behaviour read once: every
    RNA read makes a new Python object, and a live crowd signs every rig every frame.)"""
    s = armature.eye_servo
    targets = []
    for t in s.targets:
        target, second = t.object, t.second_object
        targets.append((t.kind, target.name if target else "", t.enabled, t.weight, tuple(t.desired), t.radius,
                        t.desired_radius, tuple(t.desired_corners), t.relation, tuple(t.desired_line),
                        tuple(t.desired_lines), tuple(t.desired_ellipse), second.name if second else ""))
    camera, right, behavior = s.camera, s.right_camera, s.behavior
    return (camera.name if camera else "", s.root_bone, s.eye_bone, s.gain, s.limit_method, s.rho, s.rho1,
            s.feedforward, s.use_root_translation, s.body_weight, s.eye_weight, s.body_speed, s.eye_speed,
            s.walk_speed, tuple(targets), s.approach, behavior.enabled, behavior.threshold,
            behavior.dwell_time, behavior.release_time, behavior.rearm_time, s.gaze_style, s.recentre_rate,
            right.name if right else "")


def key_frame(armature, state, frame, error, labels, previous=None):
    """Key the chain's channels and the image error at ``frame`` (one key each, in bulk per curve)."""
    channels = state.channels(previous)
    frames = np.array([float(frame)])
    for (path, values), name in zip(channels, state.chain.bones + [state.chain.bones[0]]):
        for index, value in enumerate(values):
            replace_keys(armature, path, index, frames, np.array([value]), group_name=name)
    write_error_properties(armature, frames, np.array([error]), labels)
    return channels


def write_error_properties(target, frames, errors, labels, owner=None):
    """Key the image error (norm and components) as custom properties of the armature.

    ``errors`` is (frames, rows); the Graph Editor then shows the error against frame
    (the paper's Figure 4). ``target`` is where the keys go (the armature, or the gaze
    layer's stand-in), ``owner`` the armature holding the properties (default: ``target``).
    """
    owner = target if owner is None else owner
    errors = np.atleast_2d(errors)
    norms = np.linalg.norm(errors, axis=1)
    owner[ERROR_PROPERTY] = float(norms[-1])
    channels = [(property_path(ERROR_PROPERTY), 0, norms, "Eye Servo error")]
    for row, label in enumerate(labels):
        name = f"{ERROR_PROPERTY}_{row}_{label}"
        owner[name] = float(errors[-1, row])
        channels.append((property_path(name), 0, errors[:, row], "Eye Servo error"))
    replace_channel_keys(target, channels, frames)


def _report(armature, message):
    settings = armature.eye_servo
    if settings.status != message and getattr(armature, "is_editable", True):   # (linked: printed only)
        settings.status = message
    if message and _reported.get(armature.name) != message:
        print(f"Eye Servo: {armature.name}: {message}")
    _reported[armature.name] = message


def servo_live_rig(armature, scene, depsgraph, seen=None, dt=None):
    """One handler call for one live rig (raises RigError on bad input): what the Status should say.
    ``seen``: what the rigs served so far in this evaluation read of it (``Prediction.holds``, ``Prediction.build``);
    ``dt``: the scene's ``frame_time_step`` (None: read here)."""
    if dt is None:
        dt = frame_time_step(scene)
    key = armature.as_pointer()
    frame = scene.frame_current
    entry = _rigs.get(key)
    if entry is not None and entry.served is not None:
        served, before = entry.served
        entry.served = None
        if served == frame and entry.prediction.holds(depsgraph, frame, entry.session, entry.state, seen):
            return _notes(entry, dt)                           # stepped before the evaluation, as predicted
        before.write()                                         # not as predicted: the pose back, served after from now on
        depsgraph.update()                                     # (the restart below measures the pose put back)
        if seen is not None:
            seen.clear()                                       # (what the other rigs' checks read is of that evaluation)
        _unpredictable[key] = entry.signature
        del _rigs[key]
        entry = None
    settings = armature.eye_servo
    signature = settings_signature(armature)
    advancing = entry is not None and entry.signature == signature and frame == entry.frame + max(1, scene.frame_step)
    if not advancing:
        session = RigSession(armature, scene)
        session.freeze_targets()                          # (their settings are in the signature)
        state = session.read_state()
        outcome = session.step(state, depsgraph, 0.0)
        entry = _rigs[key] = LiveRig(session, state, frame, signature, scene)
        if settings.behavior.enabled:
            from .behavior import Perception, reset as reset_behavior
            if frame == scene.frame_start:
                reset_behavior(settings.behavior)      # back to the start: the behaviour starts afresh
            entry.perception = Perception(settings, session.intrinsics, dt)
            if entry.perception.warning:                  # damaged stored state: reset (the Status says so)
                reset_behavior(settings.behavior)
        settings.error_norm = float(np.linalg.norm(outcome.error))
        return _notes(entry, dt)
    notes = _advance(entry, settings, depsgraph, frame, dt)
    if seen is not None and not entry.use_model:
        seen.clear()                                          # (it had the depsgraph evaluated with its pose)
    if PREDICT and not entry.tried and _unpredictable.get(key) != signature:
        entry.tried = True                                  # (once a session, when it first plays on: not on scrubbing)
        try:
            entry.prediction = Prediction.build(entry.session, scene, depsgraph, seen)[0]
        except Exception:                                   # a target it cannot place over the whole range: served after
            entry.prediction = None
    return notes


def _advance(entry, settings, depsgraph, frame, dt):
    """One step of a live rig (``settings``: its ``eye_servo``) to ``frame``, its targets read from ``depsgraph``:
    the pose written, the error shown, the frame keyed when recording. What the Status says. ``dt``: the scene's
    ``frame_time_step`` (a handler reads it once for every rig)."""
    run_step(_advancing(entry, settings, depsgraph, frame, dt))
    return _notes(entry, dt)


def _advancing(entry, settings, depsgraph, frame, dt, primitives=None, before=False):
    """``_advance`` as a generator of its law's steps (``RigSession.stepping``): ``run_steps`` takes many
    rigs' together; it returns nothing (the Status notes are made where they are shown). ``settings``: the rig's
    ``eye_servo``; ``primitives``: its targets when predicted (else read from ``depsgraph``). ``before``: the rig
    is served before the evaluation (``on_frame_change_pre``): its root's frame taken as fixed while it steps
    (checked after the evaluation: ``Prediction.holds``), its pose left for the caller to write."""
    session = entry.session
    use_model = entry.use_model
    if not use_model:
        entry.state.write()
        depsgraph.update()
    session.static_root = before
    try:
        outcome = yield from session.stepping(entry.state, depsgraph, dt, use_model=use_model, select=entry.perception,
                                              rest_q=entry.rest_q, primitives=primitives)
    finally:
        session.static_root = False
    entry.state, error, labels = outcome.state, outcome.error, outcome.labels
    entry.frame = frame
    if not before:
        entry.state.write()
    if entry.perception is not None:
        entry.perception.save()
    settings.error_norm = math.sqrt(float(error @ error))
    if settings.record:
        entry.previous_channels = key_frame(session.armature, entry.state, frame, error, labels, entry.previous_channels)


def predicting():
    """Whether a live rig is served before the evaluation (the frame_change_pre handler is needed)."""
    return bool(_rigs) and any(entry.prediction is not None for entry in _rigs.values())


def on_frame_change_pre(scene):
    """Step the live rigs of ``scene`` whose targets at the coming frame are predicted (``prediction.py``)
    before Blender evaluates it; never raises (a rig that fails here is served after the evaluation).
    Nothing is read from the depsgraph here (it still shows the last frame): the targets come from the
    prediction, the chain from its own kinematics, its root as last seen (checked after the evaluation)."""
    frame = scene.frame_current
    if scene.frame_current_final != frame:                 # a sub-frame: the prediction is of whole frames
        return
    advance = max(1, scene.frame_step)
    dt = frame_time_step(scene)                 # (read once for every rig)
    here = scene.as_pointer()
    # the scene's armatures whose Live is on, just read (one unlinked from the scene, or whose Live is off: not served)
    present = {armature.as_pointer() for armature in live_armatures(scene)}
    global _counted_for
    _counted_for = (here, scene.frame_current_final)
    serving, steppings = [], []
    for key, entry in list(_rigs.items()):
        prediction = entry.prediction
        if prediction is None or entry.scene != here or entry.frame + advance != frame or key in baking \
                or key not in present:
            continue
        primitives = prediction.placed_at(frame)
        if primitives is None:
            continue
        try:
            armature = entry.session.armature
            settings = armature.eye_servo
            # (passive perception is in the signature, and a rig started with it is never predicted)
            if settings.record or settings_signature(armature) != entry.signature:
                continue                                  # (the post handler serves it, starts it again, or leaves it)
        except Exception:                                 # (a deleted rig): the post handler says why
            _forget_prediction(key, entry)
            continue
        serving.append((key, entry, entry.state))
        steppings.append(_advancing(entry, settings, None, frame, dt, primitives, before=True))
    # every rig's step at once, their law's steps in batched calls (``run_steps``); then the poses written one
    # after the other: a crowd's frame is faster so than with each pose written after its step (README, Benchmarks)
    stepped = []
    for (key, entry, before), outcome in zip(serving, run_steps(steppings)):
        if isinstance(outcome, Exception):                # (bad input): the post handler says why
            _forget_prediction(key, entry)
            continue
        entry.served = (frame, before)
        stepped.append((key, entry))
    written = []
    for key, entry in stepped:
        try:
            entry.state.write()
            written.append(entry)
        except Exception:
            _forget_prediction(key, entry)
            try:
                entry.served[1].write()                   # (a write cut short: the pose as it was, if it can)
            except Exception:
                pass
    _views_ahead(written)


def _views_ahead(entries):
    """The J of every rig just stepped before the evaluation (``entries``) that can be stacked with others, at its
    new pose, in stacked calls kept by each model (``kinematics.keep_stacked_views``): its check after the
    evaluation reads the eye camera from it (``Prediction.holds``), its next step before the next evaluation
    its J. The other rigs' checks use their own kinematics. Never raises. (Here, while they are at hand: a
    crowd's rigs looked up again after the evaluation cost 4 us each.)"""
    if len(entries) < kinematics.SMALLEST_STACK:        # (one rig, a few: nothing to stack)
        return
    keep_stacked_views([JacobianRequest(entry.session.model, entry.state) for entry in entries
                        if entry.session.model is not None])


def _forget_prediction(key, entry):
    """A rig whose step or pose write before the evaluation failed: it starts again (the step may have moved
    the session's estimates) and is served after the evaluation from then on."""
    _unpredictable[key] = entry.signature
    _rigs.pop(key, None)


def _notes(entry, dt):
    """What the Status says while a rig plays: a bounded gain, a passive state that had to be reset."""
    note = gain_note(entry.session.law.gain, dt)
    warning = entry.perception.warning if entry.perception is not None else ""
    return f"{warning}; {note}" if warning and note else warning or note


#: per scene (``as_pointer``): [``_scene_counts``, its armatures, frames since they were scanned]
_scanned = {}
#: a scene's objects are scanned for armatures again when its collections' numbers of objects or the file's
#: number of armatures change, and at least this often (frames): an armature put in the scene while another
#: object left it, between two frames, is served within it
RESCAN_EVERY = 24


def _scene_counts(scene):
    """(the objects in ``scene``'s collections, counted in each, the file's armatures): what changes when an
    object is linked into the scene or unlinked, added or removed (an object removed and another added
    between two frames: the removed one is caught when it is read, ``live_armatures``)."""
    import bpy
    collection = scene.collection
    return (len(collection.objects) + sum(len(child.objects) for child in collection.children_recursive),
            len(bpy.data.armatures))


def scene_armatures(scene, counted=False):
    """The armature objects of ``scene``, scanned again only when ``_scene_counts`` change (or every
    ``RESCAN_EVERY`` calls): reading the type of each of a crowd's 1,801 objects cost 0.37 ms a frame,
    counting them in the scene's collections 0.044 ms (``len(scene.objects)``, which Blender gathers
    from the collections, 0.15 ms), and 0.43 ms while it plays (its evaluation between two counts
    leaves them out of the cache). ``counted``: the counts were just taken in this frame change (the
    frame_change_pre handler's, ``live_armatures``): the last scan is used as it is."""
    key = scene.as_pointer()
    found = _scanned.get(key)
    if counted and found is not None:
        return found[1]
    count = _scene_counts(scene)
    if found is None or found[0] != count or found[2] >= RESCAN_EVERY:
        found = _scanned[key] = [count, [o for o in scene.objects if o.type == "ARMATURE"
                                         and getattr(o, "eye_servo", None) is not None], 0]
    found[2] += 1
    return found[1]


def live_armatures(scene, counted=False):
    """The armatures of ``scene`` whose Live is on (``counted``: as ``scene_armatures``)."""
    try:
        return [o for o in scene_armatures(scene, counted) if o.eye_servo.live]
    except ReferenceError:                    # an armature removed since the scan: scanned again
        _scanned.pop(scene.as_pointer(), None)
        return [o for o in scene_armatures(scene) if o.eye_servo.live]


#: (scene, frame) of the frame change whose frame_change_pre handler has just counted the scene's objects
#: (``live_armatures``): its frame_change_post handler uses that scan (Blender's evaluation between them
#: links and unlinks nothing), and forgets it
_counted_for = None


def on_frame_change(scene, depsgraph):
    """Servo every live rig of ``scene``; never raises. The rigs of ``scene`` no longer live (or no longer
    in it) are forgotten, so that nothing is stepped for them before the next evaluation."""
    global _counted_for
    counted, _counted_for = _counted_for == (scene.as_pointer(), scene.frame_current_final), None
    served = set()
    # the targets' evaluated matrices read once for every rig, and the trajectories the rigs that first play on
    # in this evaluation share, with their checks (``Prediction.holds``, ``Prediction.build``)
    seen = {}
    dt = None
    for armature in live_armatures(scene, counted):
        key = armature.as_pointer()
        served.add(key)
        if key in baking:
            continue
        try:
            if dt is None:
                dt = frame_time_step(scene)             # (read once, for every rig)
            _report(armature, servo_live_rig(armature, scene, depsgraph, seen, dt))
        except RigError as exc:
            _rigs.pop(key, None)
            _report(armature, str(exc))
        except Exception as exc:   # a handler must never raise: say it once, keep playing
            _rigs.pop(key, None)
            _report(armature, f"internal error: {type(exc).__name__}: {exc}")
    if _rigs and not served.issuperset(_rigs):
        here = scene.as_pointer()
        for key in [key for key, entry in _rigs.items() if entry.scene == here and key not in served]:
            del _rigs[key]
