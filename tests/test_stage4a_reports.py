"""The stage 4a report scripts on synthetic run folders (no solve)."""

import csv
import json

import numpy as np
import pytest

from verification import stage4a_refinement as ref
from verification import stage4a_runs as runs

HEAD = {"center": [1.5e-3, 1.5e-3], "diameter": 3.33e-4}


def _folder(path, t, uy, drag, lift, structure="elastic", E=4000.0, tail=None):
    path.mkdir(parents=True)
    tail = tail or {"shape": "tapered", "length": 1.4985e-3, "tip_radius": 2e-5, "attachment": "rear",
                    "root_width": 0.75 * 3.33e-4, "taper": "straight"}
    scene = {"name": "standard" if structure == "elastic" else "rigid-unsteady",
             "geometry": {"kind": "channel", "head": HEAD, "tail": tail},
             "physics": {"structure": structure}, "materials": {"biofilm": {"youngs_modulus": E}},
             "numerics": {"time": {"dt": float(t[1] - t[0])},
                          "mesh": {"interface_size": 4e-5, "wake_size": 8e-5, "far_size": 2.5e-4}}}
    (path / "summary.json").write_text(json.dumps({"scene": scene, "unknowns": {"fsi": 100}, "failures": {},
                                                    "results": {"command": "streamer run standard"}}))
    with open(path / "series.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["t", "drag", "lift", "tip_ux", "tip_uy", "min_det_fluid", "min_det_solid", "wall_s"])
        for k in range(t.size):
            w.writerow([t[k], drag[k], lift[k], 0.0, uy[k], 1 - 0.1 * abs(uy[k]) / 1e-5, 1.0, 0.5 * k])
    return path


def test_analyse_level_cuts_the_window_and_measures_the_tip(tmp_path):
    t = np.arange(0, 0.2 + 1e-12, 1e-4)
    uy = 1e-6 * np.exp(20 * t) * np.sin(2 * np.pi * 200 * t)
    f = _folder(tmp_path / "a", t, uy, 0.03 + 0 * t, 1e-3 * np.sin(2 * np.pi * 200 * t))
    r = ref.analyse_level(f, 0.1)
    assert abs(r["t_end"] - 0.1) < 1e-9 and r["steps"] == 1000
    assert abs(r["frequency"] / 200 - 1) < 1e-3 and abs(r["growth"] - 20) < 0.1
    assert not r["periodic"]  # growing: not a limit cycle
    # the last period before t = 0.1 s: the amplitude near 1e-6 exp(20 * 0.0975)
    assert abs(r["amplitude"] / (1e-6 * np.exp(20 * 0.0975)) - 1) < 0.06
    assert r["s_per_step"] == 0.5


def test_quick_uncertainty_bounds_the_quick_level_error():
    """phi(dt, h) = phi* + a dt^2 + b h^2 exactly: both studies asymptotic, and the combined
    half-width at the quick settings bounds its distance to phi*."""
    def phi(dt, h, star, a, b):
        return star + a * dt**2 + b * h**2

    def study(kind, levels):
        rows = []
        for v in levels:
            dt, h = (v, ref.QUICK_H) if kind == "dt" else (ref.QUICK_DT, v)
            rows.append({"level": v, "frequency": phi(dt, h, 200.0, -1e8, 3e9),
                         "amplitude": phi(dt, h, 1e-5, -20.0, 5e2), "growth": phi(dt, h, 10.0, -1e7, 2e8)})
        return {"kind": kind, "levels": rows, "bands": {q: b.as_dict() for q, b in ref.assess(kind, rows).items()}}

    studies = {"dt": study("dt", [4e-4, 2e-4, 1e-4]), "mesh": study("mesh", [6e-5, 4e-5, 2.7e-5])}
    for kind, st in studies.items():
        assert all(b["status"] == "asymptotic" for b in st["bands"].values()), kind
    u = ref.quick_uncertainty(studies)
    assert set(u) == {"frequency", "amplitude", "growth"}
    for q, star in (("frequency", 200.0), ("amplitude", 1e-5), ("growth", 10.0)):
        x = u[q]
        assert x.components["time"] > 0 and x.components["mesh"] > 0
        assert x.combined >= abs(x.value - star), q


def test_streamer_table_drag_against_the_rigid_run_and_the_shedding_verdict(tmp_path):
    t = np.arange(0, 0.1 + 1e-12, 2e-4)
    uy = 2e-5 * np.sin(2 * np.pi * 180 * t)
    a = _folder(tmp_path / "el", t, uy, 0.031 + 0.001 * np.sin(2 * np.pi * 360 * t),
                1e-3 * np.sin(2 * np.pi * 180 * t))
    b = _folder(tmp_path / "rig", t, 0 * t, 0.03 + 0 * t, 1e-4 * np.exp(-50 * t) * np.sin(2 * np.pi * 150 * t),
                structure="rigid")
    c = _folder(tmp_path / "old", t, uy, 0.031 + 0 * t, 0 * t,
                tail={"shape": "tapered", "length": 1.4985e-3, "tip_radius": 2e-5})
    res = [runs.analyse(p) for p in (a, b, c)]
    assert [r["streamer"]["tail"] for r in res] == ["rear, straight, 0.75 d, 20 µm"] * 2 + ["teardrop"]
    text = "\n".join(runs.streamer_table(res))
    row = next(line for line in text.splitlines() if line.startswith("| `el` | 0.031"))
    # mean drag 0.031 against the rigid 0.030; the sampled extremes of the drag's oscillation
    # (1e-3 at 360 Hz, sampled at 0.2 ms) are within (pi f dt)^2 = 5e-3 of its amplitude
    assert abs(float(row.split("|")[3]) - 0.031 / 0.030) < 2e-4
    old = next(line for line in text.splitlines() if line.startswith("| `old` | 0.031"))
    assert "| – |" in old  # no rigid run with the teardrop: no ratio
    assert "does not shed" in text and "decays at σ = -50" in text


def test_wall_clock_counts_a_resumed_run_whole():
    # 10 s build, 4 steps of 2 s; resumed: 7 s build + first step, then 2 steps of 3 s
    w = np.array([10, 12, 14, 16, 18, 7, 10, 13], dtype=float)
    total, per_step = runs.wall_clock(w)
    assert total == 18 + 13 and per_step == (4 * 2 + 2 * 3) / 6


def test_same_run_ignores_the_transport_numerics_of_a_transport_off_run():
    from streamer.scene import load_scene

    sets = ref.level_sets("dt", 2e-4, 4e-5, 2e-4, 0.05)
    a = load_scene("standard", sets).to_dict()
    b = load_scene("standard", sets + ["numerics.element_order=1", "numerics.time.end=0.3"]).to_dict()
    assert ref.same_run(a, b)  # the transport is off: its element order and the end time do not count
    c = load_scene("standard", ref.level_sets("dt", 1e-4, 4e-5, 2e-4, 0.05)).to_dict()
    d = load_scene("standard", ref.level_sets("mesh", 6e-5, 4e-5, 2e-4, 0.05)).to_dict()
    e = load_scene("standard", sets + ["materials.biofilm.youngs_modulus=1000"]).to_dict()
    assert not ref.same_run(a, c) and not ref.same_run(a, d) and not ref.same_run(a, e)


def test_ensure_level_resumes_only_a_checkpoint_of_its_own_time_step(tmp_path, monkeypatch):
    """A level's folder holds one Δt. The checkpoint's fingerprint leaves the time step out (a
    resume may change it), so ensure_level checks it itself: a checkpoint stepped with 1e-4 s is
    not resumed by a level at 2e-4 s (the run starts afresh); one stepped with 2e-4 s is."""
    from streamer.fsi_model import scene_fingerprint
    from streamer.scene import load_scene
    from streamer.solvers.stepping import State

    sets = ["numerics.time.dt=2e-4", "numerics.time.end=0.01"]
    fingerprint = scene_fingerprint(load_scene("standard", sets))
    calls = []
    monkeypatch.setattr(ref.subprocess, "run",
                        lambda cmd, **kw: calls.append(cmd) or ref.subprocess.CompletedProcess(cmd, 0, stderr=""))
    for dt, resumed in ((1e-4, False), (2e-4, True)):
        folder = tmp_path / f"dt{dt:g}"
        folder.mkdir()
        arrays = State(5e-3, np.zeros(3), dt, 50).to_arrays()
        np.savez(folder / "checkpoint.npz", fingerprint=np.array(fingerprint), **arrays)
        ref.ensure_level(folder, "standard", sets, 0.01, [])
        assert ("--resume" in calls[-1]) is resumed, (dt, calls[-1])


def test_a_failed_level_carries_the_runs_own_message(tmp_path, monkeypatch, capsys):
    """The run's stderr is passed on, and a failure raises with it (the studies record why)."""
    said = "streamer: error: det F = -0.2 < 0.05 in the fluid element 7\n"
    monkeypatch.setattr(ref.subprocess, "run",
                        lambda cmd, **kw: ref.subprocess.CompletedProcess(cmd, 1, stderr=said))
    with pytest.raises(ref.subprocess.CalledProcessError) as exc:
        ref.ensure_level(tmp_path / "x", "standard", ["numerics.time.end=0.01"], 0.01, [])
    assert exc.value.stderr == said and exc.value.returncode == 1
    assert said in capsys.readouterr().err
