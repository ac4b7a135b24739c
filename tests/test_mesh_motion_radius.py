"""verification.mesh_motion_radius: its scenes, its page from a study's JSON, and its refusals
(the runs themselves are the study, not tests; the solver's side is in test_fsi.py)."""

from __future__ import annotations

import json

import pytest

from streamer.scene import load_scene
from verification import mesh_motion_radius as mmr
from verification import tail_study as ts

D = 3.33e-4


def test_a_radius_is_metres_or_head_diameters():
    assert mmr.parse_radius("5e-4", D) == 5e-4
    assert mmr.parse_radius("1.5d", D) == pytest.approx(1.5 * D)
    assert mmr.parse_radius("0", D) == 0.0
    for bad in ("-1e-4", "x", "nan", "inf", "d", "-1d"):
        with pytest.raises(mmr.StudyError, match="not allowed"):
            mmr.parse_radius(bad, D)


def test_a_setting_may_name_a_newton_tolerance():
    assert mmr.parse_setting("5e-4", D) == (5e-4, None, None)
    assert mmr.parse_setting("5e-4@1e-5", D) == (5e-4, 1e-5, None)
    for bad in ("5e-4@", "5e-4@0", "5e-4@0.1", "5e-4@x", "-1@1e-5", "5e-4+quartic", "5e-4@1e-5+"):
        with pytest.raises(mmr.StudyError, match="not allowed"):
            mmr.parse_setting(bad, D)
    sets = mmr.radius_sets(5e-4, D, 2e-4, 0.25, None, 1e-5)
    assert load_scene("standard", sets).numerics.newton_tol == 1e-5
    assert mmr._folder(mmr.Path("r"), 5e-4, None, 1e-5).name == "q-R0.5mm-tol1e-05"


def test_a_setting_may_ask_for_the_cycle_guess():
    """``+cycle``: Newton's initial guess from the previous period (its own folder and key)."""
    assert mmr.parse_setting("5e-4@1e-5+cycle", D) == (5e-4, 1e-5, "cycle")
    assert mmr.parse_setting("0+cycle", D) == (0.0, None, "cycle")
    sets = mmr.radius_sets(5e-4, D, 2e-4, 0.25, None, 1e-5, "cycle")
    sc = load_scene("standard", sets)
    assert sc.numerics.predictor == "cycle" and sc.numerics.newton_tol == 1e-5
    assert mmr._folder(mmr.Path("r"), 5e-4, 0, 1e-5, "cycle").name == "h20-R0.5mm-tol1e-05-cycle"
    rows = [{"radius": 5e-4, "newton_tol": 1e-5, "tol_set": True, "predictor": p} for p in ("cycle", None)]
    assert [r["predictor"] for r in mmr._order(rows)] == [None, "cycle"]
    assert mmr._reference(rows)["predictor"] is None  # no whole-mesh row: the polynomial guess
    loose = {"radius": 5e-4, "newton_tol": 1e-4, "tol_set": True, "predictor": "cycle"}
    assert mmr._reference(rows + [loose])["newton_tol"] == 1e-5 and mmr._order(rows + [loose])[0] is loose


def test_the_whole_mesh_run_is_the_tail_study_s_shipped_run_and_a_radius_adds_one_key():
    assert mmr.radius_sets(0.0, D, 2e-4, 0.25, None) == ts.fsi_sets("shipped", D, 2e-4, 0.25, None)
    sets = mmr.radius_sets(5e-4, D, 2e-4, 0.25, 0)
    assert sets[:-1] == ts.fsi_sets("shipped", D, 2e-4, 0.25, 0)
    sc = load_scene("standard", sets)
    assert sc.numerics.mesh_motion_radius == 5e-4 and sc.numerics.time_scheme == "generalized-alpha"
    assert mmr._folder(mmr.Path("r"), 5e-4, 0).name == "h20-R0.5mm"
    assert mmr._folder(mmr.Path("r"), 0.0, None).name == "q-R0mm"


@pytest.mark.parametrize("args, message", [
    (["--radii", ""], "at least one radius"),
    (["--radii", "0,5e-4,5e-4"], "given twice"),
    (["--radii", "0,-1"], "--radii item"),
    (["--radii", "0,5e-4@1"], "Newton tolerance"),
    (["--dt", "0"], "--dt"),
    (["--end", "0.04"], "--end"),
    (["--jobs", "0"], "--jobs"),
    (["--replay-end", "0"], "--replay-end"),
    (["--bench-steps", "-1"], "--bench-steps"),
    (["--fsi-h", "-1"], "--fsi-h"),
    (["--fsi-h", "3e-5", "--bench-steps", "5"], "the benchmark knows"),
])
def test_bad_input_is_refused_before_anything_runs(tmp_path, capsys, args, message):
    runs = tmp_path / "runs"
    assert mmr.main(args + ["--runs", str(runs), "--out", str(tmp_path / "out")]) == 2
    assert message in capsys.readouterr().err
    assert not runs.exists() and not (tmp_path / "out").exists()


def _row(radius, f, amp, unknowns, bench=None):
    row = {"radius": radius, "radius_d": radius / D, "how": "run", "folder": f"runs/q-R{radius}",
           "newton_tol": 1e-6, "tol_set": False, "newton_per_step": 6.0,
           "unknowns": unknowns, "frequency": f, "amplitude": amp, "min_det_fluid": 0.8, "s_per_step": 0.4,
           "tip_window": {"t": [0.24, 0.25], "tip_uy": [1e-5, -1e-5]}}
    if bench:
        row["bench"] = bench
    return row


def _bench(unknowns, per_step):
    return {"steps": 10, "unknowns": unknowns, "command": "python -m verification.bench_fsi ...",
            "counts": {"newton_iterations": 60, "factorizations": 7},
            "wall_s": {"per_step": per_step, "factorization": 4.0, "back_solve": 3.0, "residual_assembly": 2.0,
                       "jacobian_assembly": 1.0, "diagnostics": 0.5, "other": 0.1},
            "minutes_per_simulated_second": per_step / 2e-4 / 60}


def test_the_page_gives_each_radius_against_the_whole_mesh(tmp_path):
    res = {"scene": "standard", "head_diameter": D, "dt": 2e-4, "end": 0.25, "fsi_h": 0,
           "scheme": "generalized-alpha", "rho_inf": 0.5, "bench_steps": 10,
           "rows": [_row(0.0, 200.0, 70e-6, 100881, _bench(100881, 1.5)),
                    _row(5e-4, 201.0, 69.3e-6, 72299, _bench(72299, 1.0))],
           "command": "python -m verification.mesh_motion_radius --fsi-h 0"}
    (tmp_path / "mesh_motion_radius.json").write_text(json.dumps(res))
    assert mmr.main(["--render", str(tmp_path)]) == 0
    text = (tmp_path / "mesh_motion_radius.md").read_text()
    assert "generated by python -m verification.mesh_motion_radius --fsi-h 0" in text
    assert "| 0.5 | 1.50 | 1e-06 | 72299 | 201.000 | 69.300 | +0.5000 % | -1.000 % |" in text
    assert "| whole mesh | — | 1e-06 | 100881 |" in text
    # the benchmark table: per step, 10 steps; 1.5 s per step at 0.2 ms is 125 minutes per second
    assert "| whole mesh | 1e-06 | 100881 | 6.00 | 0.70 | 1.500 | 0.400 | 0.300 | 0.300 | 125.0 |" in text
    assert (tmp_path / "mesh_motion_radius.png").stat().st_size > 0


def test_a_replay_uses_its_recording_s_motion_keys_and_the_page_gives_its_enhancement(tmp_path):
    from pathlib import Path

    sets = ts.replay_sets("shipped", D, 2e-4, Path("runs/q"), 1.0, None) + mmr.setting_keys(5e-4, 1e-5)
    sc = load_scene("standard", sets)
    assert sc.physics.transport == "replay" and sc.numerics.mesh_motion_radius == 5e-4
    assert sc.numerics.newton_tol == 1e-5 and mmr.setting_keys(0.0, None) == []
    row = _row(5e-4, 201.0, 69.3e-6, 72299)
    row["replay"] = {"Sh_mean_0": 33.1234, "enh_mean": 0.75, "Sh_tail_0": 20.5, "enh_tail": 2.625, "near_tip": 21.0}
    res = {"scene": "standard", "head_diameter": D, "dt": 2e-4, "end": 0.25, "fsi_h": None,
           "scheme": "generalized-alpha", "rho_inf": 0.5, "bench_steps": 0, "replay_end": 1.0,
           "rows": [row], "command": "python -m verification.mesh_motion_radius --replay-end 1"}
    text = mmr.markdown(res, res["command"])
    assert "| 0.5 | 1e-06 | 33.123 | +0.750 % | 20.500 | +2.625 % | +21.0 % |" in text


def test_render_of_a_folder_without_a_study_is_refused(tmp_path, capsys):
    assert mmr.main(["--render", str(tmp_path)]) == 2
    assert "expected the folder of an earlier mesh_motion_radius study" in capsys.readouterr().err
