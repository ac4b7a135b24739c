"""Issue 28, a newcomer's path: bad inputs, inputs outside the model's validity, waiting, and a
summary that reports only what it measured."""

import json
import re
import subprocess
import sys

import numpy as np
import pytest

from streamer.cli import main
from streamer.scene import SceneError, load_scene

STEADY_CHANNEL = ["static", "--set", "physics.transport=off"]


# ----------------------------------------------------------------------------- bad inputs
def _refused(capsys, argv, out, *words):
    code = main(argv)
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert "Traceback" not in err and "\n" not in err, err
    for w in words:
        assert w in err, err
    assert not out.exists() or out.is_file()
    return err


def test_scene_not_utf8_exit_2(tmp_path, capsys):
    scene, out = tmp_path / "latin1.toml", tmp_path / "never"
    scene.write_bytes('name = "caf\xe9"\n[geometry]\nkind = "slab"\n'.encode("latin-1"))
    _refused(capsys, ["run", str(scene), "--out", str(out)], out,
             str(scene), "not UTF-8", "0xe9", "line 1")


def test_scene_is_a_directory_exit_2(tmp_path, capsys):
    folder, out = tmp_path / "scenes.toml", tmp_path / "never"
    folder.mkdir()
    err = _refused(capsys, ["run", str(folder), "--out", str(out)], out, "is a directory")
    assert "does not exist" not in err
    _refused(capsys, ["run", str(tmp_path), "--out", str(out)], out, "is a directory")


def test_folder_named_like_a_shipped_scene_does_not_hide_it(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "slab").mkdir()  # e.g. an output folder of an earlier run
    assert load_scene("slab").name == "slab"


@pytest.mark.parametrize("sub", [False, True])
def test_out_is_an_existing_file_refused_before_the_solve(tmp_path, capsys, monkeypatch, sub):
    """--out naming a file (or a path through one) is refused before anything is solved."""
    import streamer.runner

    def no_solve(*a, **k):
        raise AssertionError("the scene was run")

    monkeypatch.setattr(streamer.runner, "run_in_folder", no_solve)
    f = tmp_path / "result.txt"
    f.write_text("keep me")
    out = f / "run" if sub else f
    _refused(capsys, ["run", "slab", "--out", str(out)], f, "--out", str(out), "file")
    assert f.read_text() == "keep me"


def test_out_file_refused_for_sweep_verify_and_reproduce(tmp_path, capsys):
    from pathlib import Path

    f = tmp_path / "taken"
    f.write_text("")
    sweep = Path(__file__).resolve().parents[1] / "lessons" / "scripts" / "static_re_sweep.toml"
    _refused(capsys, ["sweep", str(sweep), "--out", str(f)], f, "--out", "existing file")
    _refused(capsys, ["sweep", str(sweep), "--out", str(tmp_path / "s"), "--cache", str(f)], f,
             "--cache", "existing file")
    assert not (tmp_path / "s").exists()
    _refused(capsys, ["verify", "1", "--out", str(f)], f, "--out", "existing file")
    _refused(capsys, ["reproduce", "--out", str(f)], f, "--out", "existing file")


def test_version(capsys):
    from streamer import __version__

    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.strip() == f"streamer {__version__}"


def test_version_console_script():
    p = subprocess.run([sys.executable, "-m", "streamer.cli", "--version"], capture_output=True,
                       text=True)
    assert p.returncode == 0 and p.stdout.startswith("streamer ") and "error" not in p.stderr


# ----------------------------------------------------------------------------- validity
def test_reynolds_far_above_the_paper_refused_with_override(tmp_path, capsys):
    out = tmp_path / "never"
    err = _refused(capsys, ["run", "standard", "--set", "boundaries.inlet.velocity=400",
                            "--out", str(out)], out,
                   "boundaries.inlet.velocity = 400.0", "Re = rho u0 d/mu = 1.33e+05",
                   "physics.max_reynolds = 1000", "--set physics.max_reynolds=133200")
    assert "laminar" in err
    # the override the message names lets it through
    sc = load_scene("standard", ["boundaries.inlet.velocity=400", "physics.max_reynolds=133200"])
    assert sc.groups()["Re"] == pytest.approx(1.332e5)


def test_reynolds_guard_changes_no_identity():
    from streamer.fsi_model import scene_fingerprint

    a = load_scene("standard")
    b = load_scene("standard", ["physics.max_reynolds=5000", "numerics.time.max_steps=10000000"])
    assert scene_fingerprint(a) == scene_fingerprint(b)
    assert a.identity_dict() == b.identity_dict()


def test_reynolds_above_the_3d_transition_warned(capsys):
    from streamer.scene import validity_warnings

    assert validity_warnings(load_scene("standard")) == []
    sc = load_scene("standard", ["boundaries.inlet.velocity=1.5"])  # Re 500
    (w,) = validity_warnings(sc)
    assert "Re = 500" in w and "three-dimensional" in w


def test_step_count_no_machine_finishes_refused(tmp_path, capsys):
    out = tmp_path / "never"
    _refused(capsys, ["run", "slab-transient", "--set", "numerics.time.dt=1e-9", "--set",
                      "numerics.time.end=1.0", "--out", str(out)], out,
             "numerics.time.dt = 1e-09", "1e+09 time steps", "numerics.time.max_steps = 1000000",
             "--set numerics.time.max_steps=1000000000")
    sc = load_scene("slab-transient", ["numerics.time.dt=1e-9", "numerics.time.end=1.0",
                                       "numerics.time.max_steps=1000000000"])
    assert sc.numerics.max_steps == 10**9


def test_step_guard_only_for_time_stepping_scenes():
    # a steady scene's dt is not read: no step count to refuse
    load_scene("static", ["numerics.time.dt=1e-12"])
    with pytest.raises(SceneError, match="numerics.time.max_steps"):
        load_scene("standard", ["numerics.time.dt=1e-8"])


def test_shipped_scenes_inside_the_guards():
    from streamer.scene import shipped_scenes

    for name in shipped_scenes():
        load_scene(name)


# ----------------------------------------------------------------------------- explained output
def test_every_printed_group_is_explained(capsys, tmp_path):
    from streamer.params import GROUP_MEANINGS, dimensionless_groups

    every = dimensionless_groups(length=1e-4, diffusivity=1e-9, inlet_concentration=1.0,
                                 uptake_rate=1.0, half_saturation=0.1, velocity=0.1,
                                 fluid_density=1e3, fluid_viscosity=1e-3, youngs_modulus=1e3,
                                 biofilm_density=1e3, time_scale=0.1)
    assert set(every) <= set(GROUP_MEANINGS), set(every) - set(GROUP_MEANINGS)
    assert main(["info", "standard"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert "FSI number" in info["group_definitions"]["Q"]
    assert "Young's modulus" in info["group_definitions"]["Q"]
    out = tmp_path / "slab"
    assert main(["run", "slab", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    summary = json.loads((out / "summary.json").read_text())
    for k in summary["groups"]:  # printed with its meaning, and so in summary.json
        line = next(x for x in printed.splitlines() if x.strip().startswith(k + " "))
        assert GROUP_MEANINGS[k][1][:24] in line, line
        assert GROUP_MEANINGS[k][1] in summary["group_definitions"][k]


def test_run_help_says_how_to_get_sherwood_numbers(capsys):
    with pytest.raises(SystemExit):
        main(["run", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    for words in ("Sherwood", "physics.transport", "coupled", "replay",
                  "numerics.replay.source", "estimate"):
        assert words in text, words
    from streamer.scene import shipped_scenes

    assert ("streamer run paper" in text) == ("paper" in shipped_scenes())


def test_scene_reference_explains_the_main_switches():
    from streamer.scene import SCHEMA

    for k in ("flow", "structure", "transport", "reaction"):
        assert len(SCHEMA["physics"][k].doc) > 40, k
    assert "Sherwood" in SCHEMA["physics"]["transport"].doc


# ----------------------------------------------------------------------------- the summary
def _series(t, y):
    return [{"t": float(a), "tip_uy": float(b), "tip_ux": 0.0, "drag": 1.0, "lift": float(b),
             "min_det_fluid": 1.0, "min_det_solid": 1.0, "newton_iterations": 3,
             "factorizations": 1} for a, b in zip(t, y)]


class _Model:
    """Just enough of an FSIModel for its ``summarise``."""

    def __init__(self, dt):
        from types import SimpleNamespace

        self.steady = False
        self.scene = SimpleNamespace(numerics=SimpleNamespace(dt=dt))


def _summarise(t, y, dt):
    from streamer.fsi_model import FSIModel

    return FSIModel.summarise(_Model(dt), _series(t, y))


def test_no_frequency_from_a_record_shorter_than_two_periods():
    dt = 1e-4
    t = np.arange(0, 0.015 + dt / 2, dt)  # 1.5 periods of 100 Hz
    out = _summarise(t, np.sin(2 * np.pi * 100 * t), dt)
    assert np.isnan(out["lift"]["frequency"])
    assert out["lift"]["frequency_note"].startswith("not measured (record too short")


def test_no_frequency_from_a_start_up_transient():
    dt = 1e-4
    t = np.arange(0, 0.2 + dt / 2, dt)
    y = np.exp(-t / 0.02) * np.sin(2 * np.pi * 50 * t)  # decaying: no limit cycle
    out = _summarise(t, y, dt)
    assert np.isnan(out["lift"]["frequency"]) and "no limit cycle" in out["lift"]["frequency_note"]


def test_no_frequency_from_step_scale_noise():
    dt = 2e-4
    t = np.arange(0, 0.02 + dt / 2, dt)
    y = np.cos(2 * np.pi * 1627 * t)  # about 3 steps a period: not the flow's
    out = _summarise(t, y, dt)
    if out["lift"]["periodic"]:
        assert np.isnan(out["lift"]["frequency"]) and "not resolved" in out["lift"]["frequency_note"]
    else:
        assert np.isnan(out["lift"]["frequency"])


def test_a_limit_cycle_frequency_is_measured():
    dt = 1e-4
    t = np.arange(0, 0.1 + dt / 2, dt)
    out = _summarise(t, 1e-5 * np.sin(2 * np.pi * 50 * t), dt)
    assert out["tip_uy"]["periodic"] and "frequency_note" not in out["tip_uy"]
    assert out["tip_uy"]["frequency"] == pytest.approx(50, rel=1e-3)


def test_printed_summary_says_not_measured_never_nan(capsys):
    from streamer.cli import _fmt_result

    short = {"mean": 1.0, "amplitude": 0.1, "frequency": float("nan"), "periodic": False,
             "periods_found": 1, "final": 0.9,
             "frequency_note": "not measured (record too short: 1 full period(s) in 0.01 s; ...)"}
    line = _fmt_result("lift", short)
    assert "nan" not in line and "Hz" not in line and "record too short" in line
    assert "final 0.9" in line
    coupled = {"final": 25.0, "max": 26.0, "mean": None, "amplitude": None, "frequency": None,
               "periodic": None}  # a coupled run's Sh of fewer than 9 steps
    assert "final 25" in _fmt_result("Sh_mean", coupled)
    cycle = {"mean": 1.0, "amplitude": 0.1, "frequency": 50.0, "periodic": True, "final": 1.0}
    assert "frequency 50 Hz" in _fmt_result("lift", cycle)


# ----------------------------------------------------------------------------- waiting
class _State:
    def __init__(self, t, step, info):
        self.t, self.step, self.info = t, step, info


def test_time_bar_shows_simulated_time_newton_and_an_estimate(capsys):
    from streamer.observers import ProgressObserver

    obs = ProgressObserver(1.0, "run: time", quiet=False, dt=1e-3, estimate_after=3)
    obs.start(_State(0.0, 0, {}), None)
    for k in range(1, 6):
        obs.step(_State(k * 1e-3, k, {"newton_iterations": 4, "residual": 1.5e-9}), None)
    text = obs.bar.__str__()
    obs.finish(None, None)
    assert "t = 5.00e-03 / 1 s" in text, text
    assert "Newton 4 it" in text and "residual 1.5e-09" in text and "s/step" in text, text
    assert not re.search(r"\bs/s\b", text), text  # no "18007.47 s/s" rate of simulated time
    assert obs.estimate is not None and "996 steps left" in obs.estimate
    assert "estimate" in capsys.readouterr().err


def test_time_bar_quiet_prints_nothing(capsys):
    from streamer.observers import ProgressObserver

    obs = ProgressObserver(1.0, "run: time", quiet=True, dt=1e-3)
    obs.start(_State(0.0, 0, {}), None)
    for k in range(1, 6):
        obs.step(_State(k * 1e-3, k, {"newton_iterations": 4}), None)
    obs.finish(None, None)
    assert capsys.readouterr().err == ""


def test_waiting_line_shows_the_solver_postfix(capsys):
    import time

    from streamer.observers import newton_monitor, waiting

    with waiting("steady flow", quiet=False, every=0.05, delay=0.0) as w:
        newton_monitor(w)(3, 1.25e-8, 1e-4)
        time.sleep(0.3)
    err = capsys.readouterr().err
    assert "steady flow" in err and "iteration 3, residual 1.25e-08" in err, err
    with waiting("quiet", quiet=True) as w:
        w.postfix("nothing")
    assert capsys.readouterr().err == ""


def test_steady_flow_shows_reynolds_and_newton(monkeypatch):
    """The steady Navier-Stokes solve (here: direct Newton, no continuation, which showed
    nothing before) shows the Reynolds number, Newton's iteration and residual."""
    import streamer.progress as observers
    from streamer.geometry import StreamerGeometry, build_mesh
    from streamer.physics.flow import solve_steady_ns

    seen = []

    class Spy(observers.waiting):
        def postfix(self, text):
            seen.append(text)
            super().postfix(text)

    monkeypatch.setattr(observers, "waiting", Spy)
    g = StreamerGeometry.schafer_turek()
    m = build_mesh(g, interface_size=0.02, biofilm_size=0.04, far_size=0.08, wake_size=0.04,
                   order=2, wake_half_width=0.1)
    solve_steady_ns(m, 1.0, 1e-3, inlet=("parabolic", 0.2), walls="no-slip",
                    no_slip_boundaries=("head_surface",), progress=True, solver="scipy")
    assert "Stokes solve" in seen
    assert any("Newton at Re = " in s and ": iteration 1, residual" in s for s in seen), seen


def test_resume_says_up_front_how_long_the_rest_takes():
    from streamer.cli import resume_estimate

    rows = [{"t": 1e-3 * k, "wall_s": w} for k, w in enumerate([2.0, 3.0, 4.0, 5.0, 0.5, 1.5])]
    text = resume_estimate(rows, 5e-3, 1.0, 1e-3)  # the restart's jump (5.0 -> 0.5) ignored
    assert "995 steps left" in text and "about 17 min" in text and "estimate" in text, text
    assert "follows after the first steps" in resume_estimate(rows[:1], 0.0, 1.0, 1e-3)


def test_format_duration():
    from streamer.observers import format_duration

    assert [format_duration(x) for x in (40, 720, 3 * 3600, 5 * 86400)] == [
        "40 s", "12 min", "3.0 h", "5.0 days"]
    assert format_duration(float("nan")) == "unknown"


def test_printed_summary_skips_what_a_scene_does_not_compute(tmp_path, capsys):
    """A structure alone: no empty group header, no 'drag nan', no Sherwood hint."""
    from streamer.cli import _fmt_result, is_streamer_without_transport

    assert "nan" not in _fmt_result("drag", float("nan"))
    assert "not computed" in _fmt_result("drag", float("nan"))
    assert is_streamer_without_transport(load_scene("standard"))
    assert not is_streamer_without_transport(load_scene("turek-hron-csm1"))
    assert not is_streamer_without_transport(load_scene("turek-hron-fsi2"))
    assert not is_streamer_without_transport(load_scene("static"))


def test_announcement_counts_the_steps(capsys):
    from streamer.cli import _announce

    _announce(load_scene("standard"))
    out = capsys.readouterr().out
    assert "5000 steps of numerics.time.dt = 0.0002 s to numerics.time.end = 1 s" in out
    assert "wall-time estimate" in out and "mass transfer: none" in out
    _announce(load_scene("static"))
    assert "time stepping" not in capsys.readouterr().out
    from streamer.scene import shipped_scenes

    if "paper" in shipped_scenes():  # the FSI, then the replay
        _announce(load_scene("paper"))
        out = capsys.readouterr().out
        assert "two parts" in out and "2500 steps" in out and "then the replayed substrate" in out
