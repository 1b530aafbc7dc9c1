"""Benchmark of how a gaze shift moves (issue 13; not a test): the figures of ``sample_scenes/gaze_shift.py``
(a 40 degree shift to a ball 2 m away, 90 frames at 24 fps; see its docstring for each figure), for
each rig and each gaze style (``Object.eye_servo.gaze_style``: HUMAN, the default, and PAPER, the
paper's plain law), one line:

    motion rig=humanoid style=HUMAN settle_s=... head_share_1s=... eye_in_head_1s_deg=...
        eye_leads=... peak_eye_in_head_deg=... peak_eye_speed_dps=... reversals=... torsion_deg=...

and, for a ball 180 degrees behind the eye (the issue's goal: no refusal, no bone turning more than
20 degrees between two frames):

    behind rig=humanoid style=HUMAN refused=False largest_bone_turn_deg=... final_off_ball_deg=...

and, for the rigs with two eyes, a ball straight ahead 0.3 m and 20 m away (the goals: each eye's
miss under 1 % of the width near; vergence within 1 degree of parallel far):

    vergence rig=rigify_eyes distance_m=0.3 miss_left=... miss_right=... vergence_deg=... geometric_vergence_deg=...

    .venv/bin/python bench/motion.py [--rigs=humanoid,rigify,humanoid_eyes,rigify_eyes] [--styles=HUMAN,PAPER]
"""

import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

import bpy  # noqa: E402

from sample_scenes.gaze_shift import (DISTANCE, FPS, FRAMES, RIGS, SHIFT_DEG, TWO_EYED, measure,  # noqa: E402
                                      measure_behind, measure_vergence)


def main(argv):
    rigs, styles = list(RIGS), ["HUMAN", "PAPER"]
    for arg in argv:
        if arg.startswith("--rigs="):
            rigs = arg.split("=", 1)[1].split(",")
        elif arg.startswith("--styles="):
            styles = arg.split("=", 1)[1].split(",")
    print(f"# Blender {bpy.app.version_string}; {SHIFT_DEG:g} deg shift, ball {DISTANCE:g} m, {FRAMES} frames at {FPS} fps")
    try:
        for rig in rigs:
            for style in styles:
                figures = measure(rig, style)
                text = " ".join(f"{k}={v:.3g}" if isinstance(v, float) else f"{k}={v}" for k, v in figures.items())
                print(f"motion rig={rig} style={style} {text}", flush=True)
                behind = measure_behind(rig, style)
                text = " ".join(f"{k}={v:.3g}" if isinstance(v, float) else f"{k}={v}" for k, v in behind.items())
                print(f"behind rig={rig} style={style} {text}", flush=True)
            if rig in TWO_EYED:
                for distance in (0.3, 20.0):
                    figures = measure_vergence(rig, distance)
                    text = " ".join(f"{k}={v:.3g}" for k, v in figures.items())
                    print(f"vergence rig={rig} distance_m={distance:g} {text}", flush=True)
    finally:
        import addon_utils
        addon_utils.disable("rigify", default_set=True)


if __name__ == "__main__":
    main(sys.argv[1:])
