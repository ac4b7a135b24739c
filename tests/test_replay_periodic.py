"""The replay's periodic substrate state by shooting (numerics.replay.periodic = "shooting")
against a marched replay, on coarse meshes (streamer.replay_periodic).

The case: test_replay's kicked tail (9 ms recorded, T ≈ 4.3 ms, 22 phases) with a stronger,
nearly first-order Monod uptake (q = 200 mol m⁻³ s⁻¹, K = 1 mol m⁻³ ≫ c0: q/K = 200 s⁻¹), so
that the biofilm's substrate relaxes within a period. What is left relaxing is the liquid's
concentration boundary layer along the tail: its slowest modes contract by ≈ 0.92 per period
(τ ≈ 53 ms, measured as the leading eigenvalues of the linearised period map). A march of 60
periods from the static state is then periodic to ≈ Δ ρ/(1 − ρ) (Δ its last period-to-period
change, ρ ≈ 0.92), which the test computes from the run itself and states.
"""

import csv
import json

import numpy as np
import pytest

from streamer.cli import main

FSI = ["numerics.mesh.interface_size=6e-5", "numerics.mesh.biofilm_size=6e-5",
       "numerics.mesh.wake_size=1.2e-4", "numerics.mesh.far_size=3e-4", "numerics.time.dt=2e-4",
       "numerics.fsi.kick=0.1"]
TRANSPORT = ["numerics.transport_mesh.interface_size=4e-5", "numerics.transport_mesh.biofilm_size=4e-5",
             "numerics.transport_mesh.wake_size=8e-5", "numerics.transport_mesh.far_size=3e-4",
             "materials.substrate.uptake_rate=200", "materials.substrate.half_saturation=1.0",
             "physics.transport=replay"]
END = 0.26  # 60 periods
RHO = 0.92  # the slowest contraction per period (module docstring)


def _args(keys):
    return [a for kv in keys for a in ("--set", kv)]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    base = tmp_path_factory.mktemp("periodic")
    rec = base / "fsi"
    assert main(["run", "standard", "--quiet", "--out", str(rec), "--set", "numerics.time.end=0.009",
                 "--set", "numerics.replay.record_window=0.009"] + _args(FSI)) == 0
    out = {}
    for method in ("march", "shooting"):
        out[method] = base / method
        assert main(["run", "standard", "--quiet", "--out", str(out[method]),
                     "--set", f"numerics.replay.source={rec}", "--set", f"numerics.time.end={END}",
                     "--set", f"numerics.replay.periodic={method}"] + _args(FSI + TRANSPORT)) == 0
    return out


def _summary(folder):
    return json.loads((folder / "summary.json").read_text())["results"]["replay"]["periodic"]


def test_shooting_converges_and_says_so(runs):
    p = _summary(runs["shooting"])
    assert p["method"] == "shooting" and p["converged"] is True
    assert p["residual"] <= p["tol"] == 1e-8
    assert p["residual_history"][0] > 1e3 * p["tol"]  # it started far from periodic
    assert p["newton_iterations"] >= 1 and p["krylov_products"] >= p["newton_iterations"]
    # the two periods marched from it stay periodic: the state's residual after them is the
    # solve's (a fixed point of the marched scheme, not of another one)
    assert p["state_residual_history"][-1] <= 2 * p["tol"]
    assert p["Sh_mean_period_change"] <= 1e-7 and p["Sh_tail_period_change"] <= 1e-7
    m = _summary(runs["march"])
    assert m["method"] == "march" and m["periods_marched"] >= 55
    # the marched state's periodicity residual decays with the slowest contraction
    h = np.array(m["state_residual_history"])
    ratio = (h[-1] / h[-11]) ** 0.1
    assert abs(ratio - RHO) <= 0.03, ratio


def test_shooting_equals_marching_sherwood_numbers(runs):
    """Sh̄, Sh̄_tail, Sh̄_head over the last period: within 0.05 %, or within the marched run's
    own distance from periodic, Δ ρ/(1 − ρ), where that is larger (the marched run's error)."""
    m, s = _summary(runs["march"]), _summary(runs["shooting"])
    for key in ("Sh_mean", "Sh_tail", "Sh_head"):
        marched_error = m[f"{key}_period_change"] * RHO / (1 - RHO)
        diff = abs(m[f"{key}_last_period"] - s[f"{key}_last_period"]) / abs(s[f"{key}_last_period"])
        assert diff <= max(5e-4, 2 * marched_error), (key, diff, marched_error)
        assert diff <= 5e-4, (key, diff, marched_error)  # on this case the march is that close
        # and the difference *is* the march's remaining transient: its geometric tail
        # Δ ρ/(1 − ρ) with the contraction ρ fitted to the march's own state residuals
        rho = m["relaxation"]["contraction_per_period"]
        tail = m[f"{key}_period_change"] * rho / (1 - rho)
        assert 0.7 * tail <= diff <= 1.3 * tail, (key, diff, tail)


def test_shooting_equals_marching_local_sherwood_over_the_period(runs):
    """The local Sh(s, t) over the last period (surface.npz, n phase rows), as a whole."""
    a = {k: np.load(runs[k] / "surface.npz") for k in runs}
    n = _phases(runs["march"])
    sh_m, sh_s = a["march"]["Sh"][-n:].astype(float), a["shooting"]["Sh"][-n:].astype(float)
    np.testing.assert_allclose(a["march"]["t"][-n:], a["shooting"]["t"][-n:], rtol=0, atol=1e-9)
    rel = np.linalg.norm(sh_m - sh_s) / np.linalg.norm(sh_s)
    m = _summary(runs["march"])
    marched_error = m["Sh_tail_period_change"] * RHO / (1 - RHO)  # the surface's worst part
    assert rel <= max(5e-4, 2 * marched_error), (rel, marched_error)


def _phases(folder):
    return json.loads((folder / "summary.json").read_text())["results"]["replay"]["phases"]


def test_the_shooting_series_holds_the_static_row_then_the_last_periods(runs):
    rows = list(csv.DictReader(open(runs["shooting"] / "series.csv")))
    n = _phases(runs["shooting"])
    t = np.array([float(r["t"]) for r in rows])
    assert t[0] == 0.0 and len(rows) - 1 >= 2 * n and len(rows) - 1 < 3 * n
    t_march = [float(r["t"]) for r in csv.DictReader(open(runs["march"] / "series.csv"))]
    assert t[-1] == pytest.approx(t_march[-1], abs=1e-9)  # the same last step (ceil(END/Δt))
    np.testing.assert_allclose(t[1:], t_march[-(len(t) - 1):], rtol=0, atol=1e-9)
    bal = [abs(float(r["balance_relative"])) for r in rows[2:]]
    marched = [abs(float(r["balance_relative"])) for r in
               list(csv.DictReader(open(runs["march"] / "series.csv")))[-len(bal):]]
    # the store's rate right after the jump to the periodic state is the marched run's
    assert max(bal) <= 2 * max(marched) + 1e-12


def test_shooting_refuses_too_short_a_run(runs, tmp_path, capsys):
    code = main(["run", "standard", "--quiet", "--out", str(tmp_path / "x"),
                 "--set", f"numerics.replay.source={runs['march'].parent / 'fsi'}",
                 "--set", "numerics.time.end=0.01", "--set", "numerics.replay.periodic=shooting"]
                + _args(FSI + TRANSPORT))
    assert code != 0
    assert "periodic = 'shooting' needs numerics.time.end" in capsys.readouterr().err


@pytest.mark.parametrize("form", ["convective", "conservative"])
def test_the_linearised_period_is_the_derivative_of_the_period_map(runs, form):
    """LinearisedPeriod (exact Jacobians along the trajectory) against the finite difference of
    the replay's own period map, in both ALE forms: their difference is the one-sided
    difference's truncation error, first order in h (measured: 5e-6, 5e-7 relative at
    h = 1e-3, 1e-4 relative, in both forms; the steps' tolerance, 1e-8, is below it)."""
    from streamer.replay import build_replay_model
    from streamer.replay_periodic import LinearisedPeriod, period_map
    from streamer.scene import load_scene

    sets = FSI + TRANSPORT + [f"numerics.replay.source={runs['march'].parent / 'fsi'}",
                              "numerics.time.end=0.26", f"numerics.transport.ale_form={form}"]
    model = build_replay_model(load_scene("standard", sets))
    state = model.initial_state()
    tr, n = model.transport, model.cycle.phases
    P, traj, last, _ = period_map(model, 0, state)
    c = tr.split(state.aux["transport"].x)[0]
    X = P(np.concatenate([c, c]))  # a point one period into the transient
    PX = P(X)
    lin = LinearisedPeriod(tr, n, model.cycle.dt, "bdf2", traj)
    v = np.random.default_rng(0).standard_normal(X.size) * np.abs(X).max()
    Jv = lin(X, v)
    diffs = []
    for eps in (1e-3, 1e-4):
        h = eps * np.linalg.norm(X) / np.linalg.norm(v)
        fd = (P(X + h * v) - PX) / h
        diffs.append(np.linalg.norm(Jv - fd) / np.linalg.norm(fd))
    order = np.log10(diffs[0] / diffs[1])
    assert abs(order - 1) <= 0.15 and diffs[1] <= 1e-5, (diffs, order)
