"""The human gaze (issue 13), baked as a user bakes it (``bench/motion.py``'s measure: a 40 degree
shift to a ball 2 m away, 90 frames at 24 fps): on the sample humanoid and on Rigify's metarig with
an ``eye`` bone, the default style lands the gaze within 0.3 s, the eye leads, then recentres while
the head takes over, the eye's torsion stays under 2 degrees; the paper's style keeps its plain
exponential (1.42 s to 1 %)."""

import pytest

from sample_scenes.gaze_shift import measure


@pytest.mark.parametrize("rig", ["humanoid", "rigify"])
def test_the_human_gaze_lands_first_then_the_head_takes_over(rig, rigify):
    figures = measure(rig, "HUMAN")
    assert figures["settle_s"] < 0.3, figures                 # within 1 % of the width, and held after
    assert figures["eye_leads"], figures
    assert figures["head_share_1s"] >= 0.6, figures
    assert figures["eye_in_head_1s_deg"] <= 15.0, figures
    assert figures["peak_eye_in_head_deg"] <= 55.0, figures
    assert 300.0 <= figures["peak_eye_speed_dps"] <= 600.0, figures
    assert figures["reversals"] == 0, figures
    assert figures["torsion_deg"] <= 2.0, figures


def test_the_paper_style_keeps_the_plain_law(rigify):
    figures = measure("humanoid", "PAPER")
    assert figures["settle_s"] > 1.0, figures                 # exp(-3 t): 1.42 s to 1 % of the width
    assert figures["head_share_1s"] < 0.5, figures            # the split of the weights, no recentring


def test_the_gaze_shift_scenario_writes_its_scene_and_its_eye_head_plot(tmp_path):
    from sample_scenes.gaze_shift import run_gaze_shift
    figures = run_gaze_shift(str(tmp_path))
    assert (tmp_path / "gaze_shift.blend").stat().st_size > 0
    assert (tmp_path / "gaze_shift.png").stat().st_size > 0
    assert figures["settle_s"] < 0.3 < 1.0 < figures["paper_settle_s"], figures
    # the two-eyed part: both eyes keep the approaching ball centred, converging as it comes near
    assert (tmp_path / "binocular_eyes.png").stat().st_size > 0 and (tmp_path / "binocular.blend").stat().st_size > 0
    assert figures["binocular_worst_miss"] < 0.01, figures
    assert figures["binocular_vergence_end_deg"] > 8.0, figures
    assert abs(figures["binocular_vergence_end_deg"] - figures["binocular_geometric_end_deg"]) < 0.3, figures
