"""The flapping map's classification of unstable modes and its summary, on synthetic eigenvalues."""

import math

import pytest

from verification.flapping_map import (F_TOL, S_FLUTTER, S_WAKE, StudyError, classify, grid_slope, markdown,
                                       members, nearest_unstable, tail_sets, tail_width_d)

HEAD = [{"frequency": 166.6, "growth_rate": 235.0}, {"frequency": 177.3, "growth_rate": 42.4}]
RIGID = [{"frequency": 223.4, "growth_rate": -231.3}]


def mode(f, g):
    return {"frequency": f, "growth_rate": g}


def test_a_growing_mode_that_does_not_oscillate_is_a_static_divergence():
    assert classify(mode(0.0, 101.3), HEAD, 61.7) == "divergence"
    assert classify(mode(0.0, -5.0), HEAD, None) == "stable"
    assert classify(mode(2.0, 10.0), HEAD, None) == "flutter"


def test_a_decaying_mode_is_stable_whatever_its_neighbours():
    assert classify(mode(166.6, -1.0), HEAD, 0.0) == "stable"
    assert classify(mode(166.6, 0.0), HEAD, 0.0) == "stable"


def test_a_growing_mode_whose_frequency_follows_the_stiffness_is_flutter():
    # the shipped tail: 193.5 Hz with s = 0.19, the head's 177 Hz mode within 10 %
    assert classify(mode(193.5, 25.0), RIGID + HEAD, 0.19) == "flutter"
    assert classify(mode(170.0, 25.0), HEAD, S_FLUTTER) == "flutter"
    assert classify(mode(170.0, 25.0), HEAD, 0.5) == "flutter"


def test_a_growing_mode_with_no_unstable_reference_near_it_is_flutter_unless_its_frequency_is_flow_set():
    # a reference mode at the same frequency that decays does not make it a wake mode
    assert classify(mode(223.4, 5.0), RIGID, 0.12) == "flutter"
    assert classify(mode(223.4, 5.0), RIGID, None) == "flutter"
    assert classify(mode(223.4, 5.0), RIGID, 0.0) == "mixed"


def test_a_growing_mode_near_an_unstable_reference_whose_frequency_ignores_e_is_wake():
    assert classify(mode(170.0, 100.0), HEAD, 0.02) == "wake"
    assert classify(mode(170.0, 100.0), HEAD, -0.05) == "wake"


def test_near_an_unstable_reference_but_following_the_stiffness_is_mixed():
    assert classify(mode(170.0, 100.0), HEAD, 0.12) == "mixed"
    assert classify(mode(170.0, 100.0), HEAD, -0.3) == "mixed"
    assert classify(mode(170.0, 100.0), HEAD, None) == "mixed"
    assert classify(mode(170.0, 100.0), HEAD, S_WAKE) == "mixed"  # the bound itself is not below it


def test_the_slope_across_the_map_takes_the_place_of_the_local_one():
    # a mode that keeps ~202 Hz over a factor 16 in E is set by the flow, with no reference near it
    assert classify(mode(202.3, 160.0), HEAD, 0.134, s_grid=0.004) == "wake"
    assert classify(mode(202.3, 160.0), HEAD, 0.134) == "flutter"  # the local slope alone
    # where the local slope is decisive, it decides: the shipped tail's mode keeps ~195-200 Hz at
    # E = 250 and 1000 Pa, but followed in small steps its frequency follows the stiffness
    assert classify(mode(193.5, 25.0), HEAD, 0.189, s_grid=-0.004) == "flutter"
    assert classify(mode(170.0, 160.0), HEAD, 0.02, s_grid=0.3) == "wake"
    assert classify(mode(170.0, 160.0), HEAD, -1.4, s_grid=0.3) == "flutter"
    assert classify(mode(170.0, 160.0), HEAD, None, s_grid=0.01) == "wake"
    # flow-set locally with no reference near: wake only if it keeps its frequency across E too
    assert classify(mode(202.3, 160.0), HEAD, 0.05, s_grid=0.004) == "wake"
    assert classify(mode(202.3, 160.0), HEAD, 0.05) == "mixed"
    assert classify(mode(202.3, 160.0), HEAD, 0.05, s_grid=0.12) == "mixed"


def test_grid_slope_uses_the_widest_step_to_the_same_mode():
    others = [(4000.0, [mode(202.3, 160.0)]), (1000.0, [mode(201.2, 162.0), mode(41.0, 24.0)]),
              (250.0, [mode(31.3, 280.0), mode(200.5, 182.0)])]
    assert math.isclose(grid_slope(202.3, 4000.0, others), math.log(200.5 / 202.3) / math.log(250 / 4000))
    # a tail mode: half the frequency at a quarter of E is not "the same mode"
    assert grid_slope(100.0, 4000.0, [(1000.0, [mode(50.0, 10.0)])]) is None
    assert grid_slope(100.0, 4000.0, [(4000.0, [mode(100.0, 10.0)])]) is None
    # a decaying mode elsewhere is not followed
    assert grid_slope(100.0, 4000.0, [(1000.0, [mode(100.0, -10.0)])]) is None


def test_the_frequency_tolerance_is_relative_and_picks_the_nearest():
    f = 166.6 * (1 + 0.99 * F_TOL)
    assert nearest_unstable(f, HEAD)["frequency"] == 177.3
    assert nearest_unstable(166.6 * (1 + 1.5 * F_TOL) + 20, HEAD) is None
    assert nearest_unstable(160.0, HEAD)["frequency"] == 166.6


def test_tail_sets_and_widths():
    assert tail_sets("shipped", 4.5) == ["geometry.tail.length=0.0014985"]
    s = tail_sets("root-0.1d", 4.0)
    assert "geometry.tail.root_width=3.33e-05" in s and "geometry.tail.attachment=rear" in s
    assert "geometry.tail.tip_radius=1.4985e-05" in s  # 0.45 w: a neck narrower than 2 r = 40 µm
    assert "geometry.tail.tip_radius=2e-05" in tail_sets("root-0.5d", 4.5)
    assert "geometry.tail.thickness=2e-05" in tail_sets("flag-20um", 4.5)
    assert tail_width_d("root-0.25d") == 0.25 and tail_width_d("shipped") == 0.75
    assert math.isclose(tail_width_d("flag-60um"), 60e-6 / 3.33e-4)
    for bad in ("root-xd", "flag-20", "wedge", "shipped-1"):
        with pytest.raises(StudyError):
            tail_sets(bad, 4.5)


def _group(tail, rigid_g, elastic):
    return {"tail": tail, "length_d": 4.5, "u0": 0.4, "rigid": [{"f": 28.0, "g": rigid_g, "solid": 0.0}],
            "elastic": elastic}


def test_members_and_summary_pick_the_largest_growth_and_the_wake_modes_near_225_hz():
    res = {"h": 4e-5, "head_alone": [{"u0": 0.4, "modes": [{"f": 215.0, "g": 200.0, "solid": 0.0}]}], "groups": [
        _group("root-0.1d", -50.0, [
            {"E": 250.0, "modes": [], "unstable": [{"f": 220.0, "g": 150.0, "solid": 1e-3, "dlnf_dlnE": 0.01, "class": "stored"},
                                                  {"f": 60.0, "g": 10.0, "solid": 0.1, "dlnf_dlnE": 0.5, "class": "flutter"}]},
            {"E": 4000.0, "error": "residual diverged"}]),
        _group("root-0.75d", -231.0, [
            {"E": 4000.0, "modes": [], "unstable": [{"f": 193.5, "g": 25.0, "solid": 2e-5, "dlnf_dlnE": 0.19, "class": "flutter"}]},
            {"E": 250.0, "modes": [{"f": 40.0, "g": -5.0, "solid": 0.2}], "unstable": []}])]}
    rows = members(res)
    # the classes are derived again from the stored numbers, not read
    assert [r["class"] for r in rows] == ["wake", "failed", "flutter", "stable"]
    assert rows[0]["n_unstable"] == 2 and rows[0]["others"][0]["f"] == 60.0
    text = markdown(res, "python -m verification.flapping_map --quick")
    assert "γ = 150.0 1/s at 220.0 Hz (wake), root-0.1d" in text
    assert "root-0.1d L 4.5 d u0 0.4 E 250 (220.0 Hz" in text
    assert "1 wake, 1 flutter, 0 mixed, 0 divergence, 1 stable, 1 failed" in text
    assert "0 of 2 geometries keep an unstable mode" in text
    assert "Largest growing wake mode:** γ = 150.0 1/s at 220.0 Hz, root-0.1d" in text
    assert "no static state" in text
