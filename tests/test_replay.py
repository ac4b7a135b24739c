"""Stage 4b: record an FSI cycle, replay it for the transport (streamer.replay), coarse meshes."""

import csv
import json

import numpy as np
import pytest

from streamer.cli import main
from streamer.observers import load_checkpoint
from streamer.replay import load_cycle
from streamer.scene import load_scene

FSI = ["numerics.mesh.interface_size=6e-5", "numerics.mesh.biofilm_size=6e-5",
       "numerics.mesh.wake_size=1.2e-4", "numerics.mesh.far_size=3e-4", "numerics.time.dt=2e-4",
       "numerics.fsi.kick=0.1"]
TRANSPORT = ["numerics.transport_mesh.interface_size=4e-5", "numerics.transport_mesh.biofilm_size=4e-5",
             "numerics.transport_mesh.wake_size=8e-5", "numerics.transport_mesh.far_size=3e-4"]


def _args(keys):
    return [a for kv in keys for a in ("--set", kv)]


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    """A kicked tail on a coarse mesh, 9 ms recorded (the tail's free vibration, ≈ 4 ms period:
    not a limit cycle, which the recording must say)."""
    out = tmp_path_factory.mktemp("fsi") / "run"
    assert main(["run", "standard", "--quiet", "--out", str(out), "--set", "numerics.time.end=0.009",
                 "--set", "numerics.replay.record_window=0.009"] + _args(FSI)) == 0
    return out


def test_recording_writes_one_period_and_says_how_periodic(recording):
    cyc = load_cycle(recording)
    rows = list(csv.DictReader(open(recording / "series.csv")))
    t = np.array([float(r["t"]) for r in rows])
    assert 2 * cyc.period <= t[-1] - t[0] + 1e-12
    assert cyc.phases == round(cyc.period / 2e-4) and cyc.dt == pytest.approx(cyc.period / cyc.phases)
    assert cyc.t0 == pytest.approx(t[-1] - cyc.period)
    # the kicked tail's vibration drifts and decays: the defect is large, and reported as such
    assert cyc.defect["u"] > 0.05 and cyc.defect["tip_vy_periodic"] is False
    # the period is closed onto the run's last state: phase 0 is the state of the run's final
    # checkpoint, where a concurrent run resumed from that checkpoint starts
    s = json.loads((recording / "summary.json").read_text())
    assert s["results"]["t_final"] == pytest.approx(t[-1])
    ck, _, _ = load_checkpoint(recording)
    assert ck.t == pytest.approx(t[-1])
    np.testing.assert_allclose(cyc.states[0], ck.x, rtol=0, atol=1e-12 * np.abs(ck.x).max())
    assert np.isfinite(cyc.defect["closure_u"]) and cyc.defect["closure_u"] > 0


def test_replay_runs_with_kept_phases(recording, tmp_path):
    out = tmp_path / "replay"
    assert main(["run", "standard", "--quiet", "--out", str(out), "--set", "physics.transport=replay",
                 "--set", f"numerics.replay.source={recording}", "--set", "numerics.time.end=0.006"]
                + _args(FSI + TRANSPORT)) == 0
    s = json.loads((out / "summary.json").read_text())
    r = s["results"]
    cyc = load_cycle(recording)
    steps = int(np.ceil(0.006 / cyc.dt - 1e-9))
    assert r["replay"]["phases"] == cyc.phases
    assert r["replay"]["cached_phases"] == cyc.phases  # more than one period: every phase kept
    rows = list(csv.DictReader(open(out / "series.csv")))
    assert len(rows) == steps + 1
    sh = np.array([float(x["Sh_mean"]) for x in rows])
    assert np.all(np.isfinite(sh)) and r["Sh_mean_0"] == pytest.approx(sh[0])
    # the replayed tip is the recording's: phase k mod n
    uy = np.array([float(x["tip_uy"]) for x in rows])
    assert uy[cyc.phases + 1] == pytest.approx(uy[1], rel=1e-12, abs=1e-15)
    assert "replay:fsi-cycle" in s["components"] and not any(c.startswith("flow:") for c in s["components"])


def test_replay_of_another_scene_is_refused(recording, tmp_path, capsys):
    out = tmp_path / "other"
    code = main(["run", "standard", "--quiet", "--out", str(out), "--set", "physics.transport=replay",
                 "--set", f"numerics.replay.source={recording}", "--set", "numerics.time.end=0.002",
                 "--set", "materials.biofilm.youngs_modulus=1000"] + _args(FSI + TRANSPORT))
    assert code == 2
    err = capsys.readouterr().err
    assert "materials.biofilm.youngs_modulus" in err and "recorded" in err
    assert not out.exists()


def test_replay_without_a_recording_is_refused(tmp_path, capsys):
    code = main(["run", "standard", "--quiet", "--out", str(tmp_path / "x"), "--set",
                 "physics.transport=replay", "--set", f"numerics.replay.source={tmp_path}",
                 "--set", "numerics.time.end=0.002"] + _args(FSI + TRANSPORT))
    assert code == 2
    assert "cycle.npz" in capsys.readouterr().err


def test_a_resumed_recording_keeps_the_window_before_the_resume(recording, tmp_path):
    """Killed (here: stopped) at 5 ms and resumed to 9 ms, the recording is the straight run's:
    the window kept before the resume is saved with the checkpoints and taken up again."""
    out = tmp_path / "resumed"
    common = ["--quiet", "--out", str(out), "--set", "numerics.replay.record_window=0.009",
              "--set", "numerics.time.checkpoint_interval=0.001"] + _args(FSI)
    assert main(["run", "standard", "--set", "numerics.time.end=0.005"] + common) == 0
    assert main(["run", "standard", "--resume", str(out), "--set", "numerics.time.end=0.009"]
                + common) == 0
    straight, resumed = load_cycle(recording), load_cycle(out)
    # the resumed run's Newton starts without the straight run's factorisation: both runs are
    # converged to the FSI Newton tolerance (relative), not to round-off. So the states agree to
    # that tolerance, and the period's start, the tip velocity's zero crossing, to about
    # tol / ω < tol · T
    tol = load_scene("standard").numerics.newton_tol
    assert resumed.phases == straight.phases
    assert resumed.t0 == pytest.approx(straight.t0, abs=tol * straight.period)
    scale = np.abs(straight.states).max()
    assert np.abs(resumed.states - straight.states).max() <= tol * scale


class _TipOnly:
    """A stand-in model for make_cycle: the state is (tip vy, u) and nothing else."""

    tip_dof = 0

    class problem:
        @staticmethod
        def index(component, dofs):
            return np.asarray(dofs)

        @staticmethod
        def split(x):
            return {"u": x[1:2], "v": x[0:1]}

        @staticmethod
        def velocity_vector(v):
            return np.array([v[0], 0.0])

        @staticmethod
        def displacement_vector(u):
            return np.array([0.0, u[0]])


def test_a_last_step_cut_to_the_end_time_is_left_out_of_the_cycle():
    """A run whose end is not a whole number of steps shortens its last step: the recording
    drops that state instead of refusing the window as if steps had been retried."""
    from streamer.replay import make_cycle

    dt, f = 1e-4, 200.0
    t = dt * np.append(np.arange(251.0), 250.5)  # the last step is half a step
    X = np.column_stack([np.sin(2 * np.pi * f * t), np.cos(2 * np.pi * f * t)])
    cyc = make_cycle(t, X, _TipOnly(), {})
    assert cyc.period == pytest.approx(1 / f, rel=1e-3) and cyc.phases == 50


def test_a_window_with_retried_steps_is_recorded():
    """A stretch of the window stepped at Δt/2 (a retried step and its growth back) before the
    last period: the recording is made (once it was refused), with the run's step and phases,
    and it is the uniform record's to round-off — the phases are interpolated in time from the
    states around them, and those are the same."""
    from streamer.replay import make_cycle

    dt, f = 1e-4, 200.0
    w = 2 * np.pi * f
    signal = lambda t: np.column_stack([np.sin(w * t + 0.3), np.cos(w * t + 0.3)])  # noqa: E731
    t = dt * np.arange(251.0)
    t_var = np.concatenate([t[:101], t[100] + 0.5 * dt * np.arange(1, 21), t[111:]])  # dt/2 in [t100, t110]
    assert set(np.round(np.diff(t_var) / dt, 9)) == {0.5, 1.0}  # the window has two step sizes
    uniform, varied = make_cycle(t, signal(t), _TipOnly(), {}), make_cycle(t_var, signal(t_var), _TipOnly(), {})
    assert varied.phases == uniform.phases == 50 and varied.recorded_dt == pytest.approx(dt)
    assert varied.period == pytest.approx(uniform.period, rel=1e-12)
    np.testing.assert_allclose(varied.states, uniform.states, rtol=0, atol=1e-12)


def test_a_growing_motion_is_closed_into_a_period_without_a_seam():
    """A tip still growing by 20 % a period: the recorded period ends away from where it began.
    The cycle spreads that jump over the phases (displacement and velocity together), so that
    the repeated period is as smooth across its seam as between any two phases, starts at the
    run's last state, keeps the velocity the rate of the displacement, and reports the jump."""
    from streamer.replay import make_cycle

    dt, f, growth = 1e-4, 200.0, 40.0  # amplitude 1 + 40 t: +20 % over T = 5 ms
    w = 2 * np.pi * f
    t = dt * np.arange(401.0)
    amp = 1 + growth * t
    u = amp * np.sin(w * t + 0.7)
    v = growth * np.sin(w * t + 0.7) + amp * w * np.cos(w * t + 0.7)  # v = du/dt
    X = np.column_stack([v, u])
    cyc = make_cycle(t, X, _TipOnly(), {})
    n = cyc.phases
    assert n == 50
    np.testing.assert_allclose(cyc.states[0], X[-1], rtol=0, atol=1e-9 * np.abs(X).max())
    # the jump removed: |u(t_end) − u(t_end − T)| relative to the largest |u| of the period
    phases_t = t[-1] - cyc.period + cyc.period * np.arange(n) / n
    u_raw = np.interp(phases_t, t, X[:, 1])
    jump = abs(X[-1, 1] - u_raw[0])
    assert cyc.defect["closure_u"] == pytest.approx(jump / np.abs(u_raw).max(), rel=1e-9)
    # second differences of the repeated period: the seam's are like the others', while the
    # jump, had it been left in, would have been several times larger than any of them
    for k in (0, 1):
        y = cyc.states[:, k]
        second = np.abs(np.roll(y, -1) - 2 * y + np.roll(y, 1))
        assert max(second[0], second[-1]) <= 1.15 * second[1:-1].max(), k
    u_c = cyc.states[:, 1]
    assert jump > 3 * np.abs(np.roll(u_c, -1) - 2 * u_c + np.roll(u_c, 1)).max()
    # the closed velocity is still the rate of the closed displacement, over the whole period and
    # across the seam: to the central difference's error, (ωh)²/6 of the velocity (h = T/n)
    h = cyc.period / n
    rate = (np.roll(u_c, -1) - np.roll(u_c, 1)) / (2 * h)
    v_c = cyc.states[:, 0]
    assert np.abs(rate - v_c).max() <= 2 * (w * h) ** 2 / 6 * np.abs(v_c).max()


def test_the_motion_definition_holds_rho_inf_for_generalized_alpha_only():
    from streamer.replay import _fingerprint, motion_definition

    def definition(*sets):
        return motion_definition(load_scene("standard", list(sets)))

    bdf2 = definition()
    assert "rho_inf" not in bdf2["numerics"]  # a BDF2 recording's fingerprint is what it was
    assert definition("numerics.time.rho_inf=0.8") == bdf2  # ρ∞ does nothing under BDF2
    ga = 'numerics.time.scheme="generalized-alpha"'
    assert definition(ga)["numerics"]["rho_inf"] == 0.5
    # a recording at one ρ∞ does not drive a replay at another
    assert _fingerprint(definition(ga)) != _fingerprint(definition(ga, "numerics.time.rho_inf=0.8"))
    assert _fingerprint(definition(ga)) != _fingerprint(bdf2)
