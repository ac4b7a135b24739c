"""Stage 4b: the tail's recorded motion prescribed (physics.tail_motion = "prescribed"), coarse meshes."""

import csv
import json

import numpy as np
import pytest

from streamer.cli import main
from streamer.physics.fsi import PrescribedMotion
from streamer.replay import _fingerprint, load_cycle, motion_definition
from streamer.scene import SceneError, load_scene

FSI = ["numerics.mesh.interface_size=6e-5", "numerics.mesh.biofilm_size=6e-5",
       "numerics.mesh.wake_size=1.2e-4", "numerics.mesh.far_size=3e-4", "numerics.time.dt=2e-4"]


def _args(keys):
    return [a for kv in keys for a in ("--set", kv)]


def _rows(folder):
    rows = list(csv.DictReader(open(folder / "series.csv")))
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}


# ---------------------------------------------------------------------- the interpolant
@pytest.mark.parametrize("n", [7, 8])
def test_the_trigonometric_interpolant_is_exact_for_a_resolved_harmonic_and_its_rate(n):
    """Phases of x(t) = a + b cos ωt + c sin 2ωt (resolved by n ≥ 5 phases, the Nyquist term of
    an even n carrying nothing): the interpolant and its derivative are x and ẋ at any t."""
    T, a, b, c = 3e-3, np.array([0.5, -1.0, 2.0]), np.array([1.0, 0.3, -0.7]), np.array([0.2, -0.4, 0.1])
    w = 2 * np.pi / T

    def x(t):
        return a + b * np.cos(w * t) + c * np.sin(2 * w * t)

    def xdot(t):
        return -w * b * np.sin(w * t) + 2 * w * c * np.cos(2 * w * t)

    states = np.array([x(T * k / n) for k in range(n)])
    pm = PrescribedMotion(states, T, scale=2.5)
    pm.bind(np.array([0, 2]))
    for t in (0.0, 0.37 * T, 1.91 * T, -0.2 * T):
        np.testing.assert_allclose(pm.values(t), 2.5 * x(t)[[0, 2]], rtol=0, atol=1e-12)
        y, ydot = pm.state(t, u_block=slice(1, 2))
        # the bound entries (0, 2) and the displacement block (1) are scaled; nothing else is here
        np.testing.assert_allclose(y, 2.5 * x(t), rtol=0, atol=1e-12)
        np.testing.assert_allclose(ydot, 2.5 * xdot(t), rtol=0, atol=1e-9 * w)


def test_a_frequency_scale_plays_the_recording_faster_at_the_same_displacement():
    """φ = 3: the displacement block is scale · x(φ t), the bound velocities scale · φ · x(φ t),
    and the state's rate is their time derivative (one more φ): the imposed velocity is the
    rate of the imposed displacement at any φ."""
    T, n, phi, scale = 2e-3, 9, 3.0, 1.5
    w = 2 * np.pi / T

    def x(t):
        return np.array([np.sin(w * t), 0.3 + np.cos(w * t), np.sin(w * t) - 0.2 * np.cos(2 * w * t)])

    def xdot(t):
        return np.array([w * np.cos(w * t), -w * np.sin(w * t), w * np.cos(w * t) + 0.4 * w * np.sin(2 * w * t)])

    pm = PrescribedMotion(np.array([x(T * k / n) for k in range(n)]), T, scale=scale, frequency_scale=phi)
    assert pm.period == pytest.approx(T / phi)
    pm.bind(np.array([2]))
    for t in (0.0, 0.21 * T, 1.3 * T):
        np.testing.assert_allclose(pm.values(t), scale * phi * x(phi * t)[[2]], rtol=0, atol=1e-11)
        y, ydot = pm.state(t, u_block=slice(0, 1))
        np.testing.assert_allclose(y, [scale * x(phi * t)[0], x(phi * t)[1], scale * phi * x(phi * t)[2]],
                                   rtol=0, atol=1e-11)
        np.testing.assert_allclose(ydot, [scale * phi * xdot(phi * t)[0], phi * xdot(phi * t)[1],
                                          scale * phi**2 * xdot(phi * t)[2]], rtol=0, atol=1e-9 * phi**2 * w)


def test_evenness_reshapes_each_node_by_its_swing_and_keeps_the_widest():
    """γ = 0.5: a node of swing A gets w = (A_max / A)^γ on its velocity and its displacement,
    both components alike; the widest node keeps its motion, a still one stays still."""
    T, n = 2e-3, 8
    w0 = 2 * np.pi / T
    # entries: v of nodes a, b (x then y), u of the same, one liquid unknown
    amp = np.array([4e-5, 1e-5])
    t = T * np.arange(n) / n
    u = np.concatenate([0.1 * amp[None] * np.cos(w0 * t)[:, None], amp[None] * np.sin(w0 * t)[:, None]], axis=1)
    v = np.gradient(u, t, axis=0)
    states = np.concatenate([v, u, np.ones((n, 1))], axis=1)
    pm = PrescribedMotion(states, T, evenness=0.5)
    idx, disp = np.arange(4), np.arange(4, 8)
    pm.bind(idx, np.tile(amp, 2), disp)
    np.testing.assert_allclose(pm.weights, [1.0, 2.0, 1.0, 2.0])
    plain = PrescribedMotion(states, T)
    plain.bind(idx)
    for tt in (0.0, 0.3 * T):
        np.testing.assert_allclose(pm.values(tt), pm.weights * plain.values(tt), rtol=1e-12, atol=1e-15)
        y, ydot = pm.state(tt, u_block=slice(4, 8))
        y0, ydot0 = plain.state(tt, u_block=slice(4, 8))
        np.testing.assert_allclose(y[:8], np.tile(pm.weights, 2) * y0[:8], rtol=1e-12, atol=1e-18)
        np.testing.assert_allclose(ydot[:8], np.tile(pm.weights, 2) * ydot0[:8], rtol=1e-12, atol=1e-15)
        assert y[8] == y0[8]  # the liquid as recorded
    with pytest.raises(ValueError, match="swing"):
        PrescribedMotion(states, T, evenness=0.5).bind(idx)
    with pytest.raises(ValueError, match="evenness"):
        PrescribedMotion(states, T, evenness=1.0)


@pytest.mark.parametrize("phi", [0.0, -2.0, np.nan, np.inf])
def test_a_bad_frequency_scale_is_refused(phi):
    with pytest.raises(ValueError, match="frequency_scale"):
        PrescribedMotion(np.zeros((4, 3)), 1.0, 1.0, frequency_scale=phi)


@pytest.mark.parametrize("states, period, scale, what", [
    (np.zeros(5), 1.0, 1.0, "shape"), (np.zeros((2, 3)), 1.0, 1.0, "shape"),
    (np.zeros((4, 3)), 0.0, 1.0, "period"), (np.zeros((4, 3)), 1.0, -1.0, "scale"),
    (np.zeros((4, 3)), 1.0, np.nan, "scale")])
def test_a_bad_prescribed_motion_is_refused(states, period, scale, what):
    with pytest.raises(ValueError, match=what):
        PrescribedMotion(states, period, scale)


# ---------------------------------------------------------------------- the scene keys
@pytest.mark.parametrize("scene, sets, message", [
    ("standard", ["physics.tail_motion=prescribed"], "tail_motion_source = ''"),
    ("standard", ["physics.tail_motion_scale=2"], "read only with tail_motion = 'prescribed'"),
    ("standard", ['physics.tail_motion_source="x"'], "read only with tail_motion = 'prescribed'"),
    ("standard", ["physics.tail_motion=prescribed", 'physics.tail_motion_source="x"',
                  "physics.tail_motion_scale=-1"], "tail_motion_scale"),
    ("standard", ["physics.tail_motion_frequency_scale=2"], "read only with tail_motion = 'prescribed'"),
    ("standard", ["physics.tail_motion_evenness=0.5"], "read only with tail_motion = 'prescribed'"),
    ("standard", ["physics.tail_motion=prescribed", 'physics.tail_motion_source="x"',
                  "physics.tail_motion_evenness=1"], "expected 0 <= evenness < 1"),
    ("standard", ["physics.tail_motion=prescribed", 'physics.tail_motion_source="x"',
                  "physics.tail_motion_frequency_scale=0"], "tail_motion_frequency_scale"),
    ("rigid-unsteady", ["physics.tail_motion=prescribed", 'physics.tail_motion_source="x"'],
     "expected flow = 'unsteady' and structure = 'elastic'"),
    ("static", ["physics.tail_motion=prescribed", 'physics.tail_motion_source="x"'],
     "expected flow = 'unsteady' and structure = 'elastic'"),
])
def test_bad_prescribed_motion_keys_are_refused(scene, sets, message):
    with pytest.raises(SceneError, match=message.replace("(", r"\(")):
        load_scene(scene, sets)


def test_the_prescribed_keys_define_a_recording_only_when_the_motion_is_prescribed():
    plain = load_scene("standard")
    # the keys added later leave the FSI tail's recordings and checkpoints as they were
    assert "tail_motion" not in motion_definition(plain)["physics"]
    assert "tail_motion" not in plain.identity_dict()["physics"]

    def fp(scale, extra=()):
        return _fingerprint(motion_definition(load_scene("standard", [
            "physics.tail_motion=prescribed", 'physics.tail_motion_source="/r"', f"physics.tail_motion_scale={scale}",
            *extra])))

    assert fp(1) != _fingerprint(motion_definition(plain)) and fp(1) != fp(2)
    # the frequency scale, added later still, enters only when it is not 1
    assert fp(1, ["physics.tail_motion_frequency_scale=1"]) == fp(1)
    assert fp(1, ["physics.tail_motion_frequency_scale=2"]) != fp(1)
    assert fp(1, ["physics.tail_motion_evenness=0"]) == fp(1)
    assert fp(1, ["physics.tail_motion_evenness=0.5"]) != fp(1)


# ---------------------------------------------------------------------- runs (coarse mesh)
@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    """A kicked tail on a coarse mesh, 9 ms recorded (its free vibration: one period closed)."""
    out = tmp_path_factory.mktemp("fsi") / "run"
    assert main(["run", "standard", "--quiet", "--out", str(out), "--set", "numerics.time.end=0.009",
                 "--set", "numerics.replay.record_window=0.009", "--set", "numerics.fsi.kick=0.1"]
                + _args(FSI)) == 0
    return out


@pytest.fixture(scope="module")
def prescribed(recording, tmp_path_factory):
    """2 ms of the recorded motion at scales 1 and 2, and at scale 1 with another Young's modulus."""
    runs = {}
    for tag, sets in {"x1": [], "x2": ["physics.tail_motion_scale=2"],
                      "x1-E1000": ["materials.biofilm.youngs_modulus=1000"],
                      "f2": ["physics.tail_motion_frequency_scale=2", "numerics.time.dt=1e-4"],
                      "even": ["physics.tail_motion_evenness=0.5"]}.items():
        out = tmp_path_factory.mktemp("prescribed") / tag
        end = 0.001 if tag == "f2" else 0.002
        assert main(["run", "standard", "--quiet", "--out", str(out), "--set", f"numerics.time.end={end:g}",
                     "--set", "physics.tail_motion=prescribed",
                     "--set", f'physics.tail_motion_source="{recording}"'] + _args(FSI + sets)) == 0
        runs[tag] = _rows(out)
        runs[tag + "-folder"] = out
        if tag == "x1":
            comps = json.loads((out / "summary.json").read_text())["components"]
            runs["components"] = comps
    return runs


def test_the_tail_moves_as_the_recording_says_and_linearly_in_the_scale(recording, prescribed):
    one, two = prescribed["x1"], prescribed["x2"]
    cyc = load_cycle(recording)
    # the run starts in the recorded period's phase 0, the recording's last state
    rec = _rows(recording)
    assert one["tip_vy"][0] == pytest.approx(rec["tip_vy"][-1], rel=1e-12)
    assert one["tip_uy"][0] == pytest.approx(rec["tip_uy"][-1], rel=1e-12)
    assert two["tip_uy"][0] == pytest.approx(2 * rec["tip_uy"][-1], rel=1e-12)
    # the tip's velocity is Dirichlet data, scale times the period's interpolant
    np.testing.assert_allclose(two["tip_vy"], 2 * one["tip_vy"], rtol=1e-12, atol=1e-15)
    # the displacement follows from ∂u/∂t = v in the solid alone, a linear equation: the scale
    # carries over to round-off, whatever the liquid does
    scale = np.abs(one["tip_uy"]).max()
    np.testing.assert_allclose(two["tip_uy"], 2 * one["tip_uy"], rtol=0, atol=1e-9 * scale)
    # and it is the time integral of the velocity, to the scheme's second order: the local
    # error of a step is of the size (ω Δt)² |u|, ω = 2π / T
    t, v = one["t"], one["tip_vy"]
    integral = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t))])
    w_dt = 2 * np.pi / cyc.period * 2e-4
    assert np.abs(one["tip_uy"] - one["tip_uy"][0] - integral).max() <= w_dt**2 * scale
    assert np.ptp(one["tip_uy"]) > 0.1 * scale  # it does move


def test_twice_the_frequency_at_half_the_step_is_the_same_sequence_of_tail_states(prescribed):
    """φ = 2 with Δt / 2: step k imposes 2 · V at the recording's phase k · 2Δt, the x1 run's step
    k; the solid's kinematic update is in Δt · v, so its displacement repeats the x1 run's to
    round-off, in half the time."""
    one, fast = prescribed["x1"], prescribed["f2"]
    k = fast["t"].size
    assert k == 11 and one["t"].size >= k
    np.testing.assert_allclose(fast["t"], 0.5 * one["t"][:k], rtol=0, atol=1e-12)
    np.testing.assert_allclose(fast["tip_vy"], 2 * one["tip_vy"][:k], rtol=1e-10, atol=1e-12)
    scale = np.abs(one["tip_uy"]).max()
    np.testing.assert_allclose(fast["tip_uy"], one["tip_uy"][:k], rtol=0, atol=1e-9 * scale)


def test_an_evener_swing_is_the_recorded_one_reshaped_node_by_node(prescribed, recording):
    """γ = 0.5 over 2 ms: the solid's kinematic update is linear in v, so at the end each
    elastic node's displacement is its weight times the x1 run's, to round-off; the weights
    are (A_max / A)^γ of the recording, at least 1, and somewhere well above it."""
    from streamer.fsi_model import build_fsi_model
    from streamer.observers import load_checkpoint

    sets = FSI + ["physics.tail_motion=prescribed", f'physics.tail_motion_source="{recording}"']
    pr = build_fsi_model(load_scene("standard", sets + ["physics.tail_motion_evenness=0.5"])).problem
    w, du = pr.prescribed.weights, pr.prescribed.displacement_indices
    assert w.min() == pytest.approx(1.0) and w.max() > 1.5
    one, _, _ = load_checkpoint(prescribed["x1-folder"])
    even, _, _ = load_checkpoint(prescribed["even-folder"])
    assert even.t == pytest.approx(one.t)
    scale = np.abs(one.x[du]).max()
    np.testing.assert_allclose(even.x[du], w * one.x[du], rtol=0, atol=1e-9 * scale)


def test_a_prescribed_run_names_what_it_solves(prescribed):
    comps = prescribed["components"]
    assert "solid:prescribed-motion" in comps and "mesh-motion:harmonic-stiffened" in comps
    assert not any(c.startswith("solid:svk") for c in comps)


def test_the_prescribed_tail_does_not_feel_its_stiffness(prescribed):
    """The elastodynamics is dropped: the liquid's forces on a tail of E = 1000 Pa and 4000 Pa,
    moved alike, are the same."""
    a, b = prescribed["x1"], prescribed["x1-E1000"]
    for k in ("drag", "lift", "tip_uy"):
        np.testing.assert_allclose(b[k], a[k], rtol=1e-8, atol=1e-8 * np.abs(a[k]).max())


def test_a_recording_of_another_mesh_is_refused(recording, tmp_path, capsys):
    code = main(["run", "standard", "--quiet", "--out", str(tmp_path / "x"), "--set", "numerics.time.end=0.001",
                 "--set", "physics.tail_motion=prescribed", "--set", f'physics.tail_motion_source="{recording}"']
                + _args(FSI + ["numerics.mesh.interface_size=5e-5"]))
    assert code == 2
    err = capsys.readouterr().err
    assert "tail_motion_source" in err and "mesh.interface_size" in err
    assert not (tmp_path / "x").exists()


def test_a_missing_recording_is_refused(tmp_path, capsys):
    code = main(["run", "standard", "--quiet", "--out", str(tmp_path / "x"), "--set", "numerics.time.end=0.001",
                 "--set", "physics.tail_motion=prescribed", "--set", f'physics.tail_motion_source="{tmp_path}"']
                + _args(FSI))
    assert code == 2
    assert "physics.tail_motion_source" in capsys.readouterr().err


# ---------------------------------------------------------------------- the study
def test_the_study_reads_the_paper_crossing_between_the_scales_and_does_not_extrapolate():
    from verification.prescribed_motion import crossing

    rows = [{"scale": s, "fsi": {"speed_u0": 0.2 * s}, "replay": {"enh_mean": 1.0 * s, "enh_tail": 3.0 * s}}
            for s in (1.0, 2.0, 3.0)] + [{"scale": 4.0, "error": "failed"}]
    x = crossing(rows, "enh_tail", 7.5)  # between 2 (6 %) and 3 (9 %): at 2.5, 0.5 u0
    assert x["bracketed"] and x["speed_u0"] == pytest.approx(0.5)
    y = crossing(rows, "enh_mean", 11.0)
    assert not y["bracketed"] and y["speed_u0"] is None
    assert y["largest_speed_u0"] == pytest.approx(0.6) and y["largest"] == pytest.approx(3.0)


@pytest.mark.parametrize("args, message", [
    (["--scales", "0,1"], "factors > 0"), (["--scales", "a"], "comma-separated"), (["--scales", ""], "at least one"),
    (["--end", "0.04"], "--end"), (["--jobs", "0"], "--jobs"), (["--reuse", "/nonexistent"], "--reuse")])
def test_the_study_refuses_bad_arguments_before_it_runs(args, message, tmp_path, capsys):
    from verification.prescribed_motion import main as study

    assert study(args + ["--runs", str(tmp_path / "runs"), "--out", str(tmp_path / "out")]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "runs").exists() and not (tmp_path / "out").exists()


def test_the_mesh_extension_reproduces_a_solved_mesh_and_is_linear_in_the_tail(recording):
    """A recorded state already solves the mesh-motion equation: re-solving its liquid mesh
    changes nothing. The equation's coefficients live on the reference mesh, so the extension
    of three times the tail's displacement is three times the extension; a stiffer extension
    moves the liquid's mesh, not the tail."""
    from streamer.fsi_model import build_fsi_model

    cyc = load_cycle(recording)
    pr = build_fsi_model(load_scene("standard", FSI)).problem
    s, x = 2 * pr.N2, cyc.states[3]
    u_scale = np.abs(x[s:2 * s]).max()
    np.testing.assert_allclose(pr.extend_mesh(x)[s:2 * s], x[s:2 * s], rtol=0, atol=1e-10 * u_scale)
    z = x.copy()
    z[s:2 * s] *= 3.0
    np.testing.assert_allclose(pr.extend_mesh(z)[s:2 * s], 3.0 * x[s:2 * s], rtol=0, atol=3e-10 * u_scale)
    stiff = build_fsi_model(load_scene("standard", FSI + ["numerics.fsi.mesh_stiffening=2"])).problem
    y = stiff.extend_mesh(x)
    tail = np.concatenate([pr.index(2, pr.solid_dofs), pr.index(3, pr.solid_dofs)])
    np.testing.assert_array_equal(y[tail], x[tail])
    assert np.abs(y[s:2 * s] - x[s:2 * s]).max() > 1e-3 * u_scale


def test_the_power_law_recovers_an_exact_one_and_marks_its_extrapolation():
    from verification.prescribed_motion import power_law

    rows = [{"scale": s, "fsi": {"speed_u0": 0.1 * s}, "replay": {"enh_tail": 2.0 * (0.1 * s) ** 1.5}}
            for s in (1.0, 2.0, 4.0)] + [{"scale": 0.5, "error": "failed"}]
    fit = power_law(rows, "enh_tail", 2.0)  # 2 (v)^1.5 = 2 at v = 1
    assert fit["exponent"] == pytest.approx(1.5) and fit["speed_u0"] == pytest.approx(1.0)
    assert fit["extrapolated"] and fit["largest_residual"] < 1e-12
    assert not power_law(rows, "enh_tail", 0.1)["extrapolated"]  # 2 v^1.5 = 0.1 at v ≈ 0.14, inside
    assert power_law(rows[:1], "enh_tail", 1.0) is None


def test_the_study_splits_its_rows_into_wider_and_faster_families():
    """The × 1 row belongs to both; a row from before the frequency key is of the recorded frequency;
    a reshaped swing belongs to neither."""
    from verification.prescribed_motion import family

    rows = [{"scale": 1.0}, {"scale": 2.0, "frequency_scale": 1.0}, {"scale": 1.0, "frequency_scale": 4.0},
            {"scale": 3.0}, {"label": "FSI"}, {"scale": 1.0, "evenness": 0.5}]
    assert [r["scale"] for r in family(rows, "amplitude")] == [1.0, 2.0, 3.0]
    assert [r.get("frequency_scale", 1.0) for r in family(rows, "frequency")] == [1.0, 4.0]
    with pytest.raises(ValueError, match="kind"):
        family(rows, "speed")


@pytest.mark.parametrize("args, message", [
    (["--frequency-scales", "0"], "factors > 0"), (["--frequency-scales", "x"], "--frequency-scales"),
    (["--evenness", "1"], "--evenness"), (["--evenness", "-0.2"], "--evenness")])
def test_the_study_refuses_bad_frequency_scales_before_it_runs(args, message, tmp_path, capsys):
    from verification.prescribed_motion import main as study

    assert study(args + ["--runs", str(tmp_path / "runs"), "--out", str(tmp_path / "out")]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "runs").exists() and not (tmp_path / "out").exists()
