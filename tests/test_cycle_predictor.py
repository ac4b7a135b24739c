"""Newton's initial guess from the previous period of a limit cycle
(:class:`streamer.solvers.stepping.CyclePredictor`, ``numerics.fsi.predictor = "cycle"``)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from streamer.solvers.newton import NewtonSolver
from streamer.solvers.stepping import CyclePredictor, State, predict, time_steps

W = 2 * np.pi  # a period of 1


def _periodic(t):
    """A smooth state of period 1 with harmonics (not a pure sine)."""
    return np.array([np.sin(W * t) + 0.3 * np.cos(2 * W * t + 0.4), 0.2 * np.sin(3 * W * t + 1.0) + 0.5,
                     np.cos(W * t) * np.sin(W * t)])


def _rate(t):
    return np.array([W * np.cos(W * t) - 0.6 * W * np.sin(2 * W * t + 0.4),
                     0.6 * W * np.cos(3 * W * t + 1.0), W * np.cos(2 * W * t)])


def _guess_errors(steps_per_period: int):
    """Largest error of the cycle guess and of :func:`predict` over the fourth period of exact
    states, and the period's error. Δt = 1 / (N + ½): t − T falls halfway between two steps at
    every level, so the levels differ only in Δt."""
    h = 1.0 / (steps_per_period + 0.5)
    cp = CyclePredictor(lambda x: x[0], max_states=400)
    st, e_cycle, e_poly = None, [], []
    for n in range(4 * steps_per_period):
        t = n * h
        st = State(t, _periodic(t), h, n, None if st is None else (st.t, st.x))
        st.hist = {"c0": 0.0, "xh": _rate(t)}
        cp.observe(st)
        if n >= 3 * steps_per_period:
            e_cycle.append(np.abs(cp.cycle_guess(st, h) - _periodic(t + h)).max())
            e_poly.append(np.abs(predict(st, h) - _periodic(t + h)).max())
    return h, max(e_cycle), max(e_poly), abs(cp.period - 1.0)


def test_the_cycle_guess_is_fifth_order_where_the_polynomial_is_third():
    """The cycle guess interpolates (cubically) the step of one period earlier: the errors at
    two points one step apart, at the same offset from the steps, cancel to O(Δt⁵); the period,
    from an inverse cubic interpolation of the signal's crossings, errs by O(Δt⁴) and enters
    multiplied by the step's change, O(Δt). The quadratic :func:`predict` is O(Δt³)."""
    h1, c1, p1, _ = _guess_errors(40)
    h2, c2, p2, _ = _guess_errors(80)
    order = lambda a, b: np.log(a / b) / np.log(h1 / h2)  # noqa: E731
    assert abs(order(c1, c2) - 5.0) < 0.15, order(c1, c2)
    assert abs(order(p1, p2) - 3.0) < 0.15, order(p1, p2)


def test_without_a_period_every_guess_is_the_polynomial_one():
    """A decaying motion never crosses the middle of its range three times: no period is
    trusted, no cycle guess is made, and the predictor returns :func:`predict`'s guess."""
    cp = CyclePredictor(lambda x: x[0])
    st = None
    for n in range(60):
        t = 0.05 * n
        st = State(t, np.array([np.exp(-t), 1.0 + t]), 0.05, n, None if st is None else (st.t, st.x))
        cp.observe(st)
        assert cp.period is None and cp.cycle_guess(st, 0.05) is None
        np.testing.assert_array_equal(cp(st, 0.05), predict(st, 0.05))
        assert cp.current_guess == "polynomial"


def test_the_history_is_bounded():
    """Once the period is known, 1.5 periods of states (and four steps) are kept; never more
    than ``max_states``."""
    cp = CyclePredictor(lambda x: x[0], max_states=50)
    h = 1.0 / 20.5
    for n in range(200):
        cp.observe(State(n * h, _periodic(n * h), h, n))
        assert len(cp.states) <= 50
    assert cp.period is not None
    assert cp.times[-1] - cp.times[0] <= 1.5 * cp.period + 5 * h


def test_bad_settings_are_refused():
    with pytest.raises(ValueError, match="max_states"):
        CyclePredictor(lambda x: x[0], max_states=3)
    with pytest.raises(ValueError, match="period_tol"):
        CyclePredictor(lambda x: x[0], period_tol=0.0)


class VanDerPol:
    """q̇ = p, ṗ = μ (1 − q²) p − q: a self-excited oscillator with a limit cycle, in the residual
    form of :func:`streamer.solvers.stepping.time_steps` (∂_t x = c0 x + xh)."""

    def __init__(self, mu: float):
        self.mu, self.free = mu, np.arange(2)

    def rate(self, x):
        q, p = x
        return np.array([p, self.mu * (1 - q * q) * p - q])

    def residual_and_jacobian(self, x, t, hist, jacobian=True):
        R = hist["c0"] * x + hist["xh"] - self.rate(x)
        if not jacobian:
            return R, None
        q, p = x
        J = np.array([[0.0, 1.0], [-2 * self.mu * q * p - 1.0, self.mu * (1 - q * q)]])
        return R, sp.csr_matrix(hist["c0"] * np.eye(2) - J)

    def apply_dirichlet(self, x, t):
        return np.array(x, dtype=float)

    def step_norm(self, dx, x):
        return float(np.max(np.abs(dx)) / max(np.max(np.abs(x)), 1e-300))


@pytest.mark.parametrize("scheme", ["bdf2", "generalized-alpha"])
def test_a_limit_cycle_is_stepped_to_the_same_solution_in_fewer_newton_iterations(scheme):
    """Van der Pol (μ = 0.3) from near its cycle, 40 steps a period, ten periods. With the cycle
    guess the states agree with the polynomial guess's to what the Newton tolerance allows (each
    step's error ≤ tol · max|x|, accumulating at most linearly along the cycle's neutral phase
    direction), and once the guess takes over (after about three periods) the last three
    periods need fewer Newton iterations."""
    pr, tol = VanDerPol(0.3), 1e-10
    dt = 6.35 / 40
    runs = {}
    for name in ("polynomial", "cycle"):
        st = State(0.0, np.array([2.0, 0.0]), dt)
        st.hist = {"c0": 0.0, "xh": pr.rate(st.x)}
        cp = CyclePredictor(lambda x: x[0]) if name == "cycle" else None
        states = list(time_steps(pr, st, 10 * 6.35, dt, scheme=scheme, newton=NewtonSolver(tol=tol),
                                 predictor=cp))
        runs[name] = (np.array([s.x for s in states]), np.array([s.info["newton_iterations"] for s in states]),
                      [s.info.get("guess") for s in states], cp)
    x_poly, it_poly, _, _ = runs["polynomial"]
    x_cyc, it_cyc, guesses, cp = runs["cycle"]
    assert np.abs(x_cyc - x_poly).max() <= len(x_poly) * tol * np.abs(x_poly).max()
    last = 120  # three periods
    assert it_cyc[-last:].mean() < it_poly[-last:].mean()
    assert guesses[-last:] == ["cycle"] * last
    assert cp.record["last_error"]["cycle"] < cp.record["last_error"]["polynomial"]


def test_the_scene_key():
    """``numerics.fsi.predictor`` is validated, and it does not enter the fingerprint of a
    run's state (a run may be resumed with either guess)."""
    from streamer.fsi_model import scene_fingerprint
    from streamer.scene import SceneError, load_scene

    sc = load_scene("standard", ['numerics.fsi.predictor="cycle"'])
    assert sc.numerics.predictor == "cycle"
    assert load_scene("standard").numerics.predictor == "polynomial"
    assert scene_fingerprint(sc) == scene_fingerprint(load_scene("standard"))
    with pytest.raises(SceneError, match="predictor"):
        load_scene("standard", ['numerics.fsi.predictor="quartic"'])


def test_the_streamer_model_measures_its_period_on_the_tip():
    """The FSI model's cycle signal is the tail tip's transverse displacement; a rigid body's is
    the transverse velocity one head diameter behind its tip (the shed wake)."""
    from streamer.fsi_model import build_fsi_model
    from streamer.scene import load_scene

    coarse = ["numerics.mesh.interface_size=6e-5", "numerics.mesh.biofilm_size=6e-5",
              "numerics.mesh.wake_size=1.2e-4", "numerics.mesh.far_size=3e-4"]
    m = build_fsi_model(load_scene("standard", coarse + ['numerics.fsi.predictor="cycle"']))
    pr = m.problem
    x = np.zeros(pr.ndofs)
    x[pr.index(3, np.array([m.tip_dof]))] = 7e-5  # u_y at the tip
    assert isinstance(m.predictor(), CyclePredictor)
    assert m.cycle_signal()(x) == 7e-5
    assert build_fsi_model(load_scene("standard", coarse)).predictor() is None
    r = build_fsi_model(load_scene("rigid-unsteady", coarse + ['numerics.fsi.predictor="cycle"']))
    y = np.zeros(r.problem.ndofs)
    y[r.problem.index(1, np.arange(r.problem.N2))] = 0.1  # v_y everywhere
    assert r.cycle_signal()(y) == 0.1
