"""The time schemes of streamer.solvers.stepping on linear ODEs with known behaviour:
BDF2 and the generalized-α method (Jansen, Whiting & Hulbert 2000) for first-order systems."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from streamer.solvers.newton import NewtonSolver
from streamer.solvers.stepping import (State, advance, generalized_alpha_parameters,
                                       generalized_alpha_weights, time_steps)


class LinearODE:
    """dx/dt = A x + f(t), written as the residual ∂_t x − A x − f(t) with ∂_t x = c0 x + xh."""

    def __init__(self, A, forcing=None):
        self.A = sp.csr_matrix(np.asarray(A, dtype=float))
        self.n = self.A.shape[0]
        self.free = np.arange(self.n)
        self.forcing = forcing or (lambda t: np.zeros(self.n))

    def residual_and_jacobian(self, x, t, hist, jacobian=True):
        R = hist["c0"] * x + hist["xh"] - self.A @ x - self.forcing(t)
        J = (hist["c0"] * sp.identity(self.n) - self.A).tocsr() if jacobian else None
        return R, J

    def apply_dirichlet(self, x, t):
        return np.array(x, dtype=float)

    def step_norm(self, dx, x):
        return float(np.max(np.abs(dx)) / max(np.max(np.abs(x)), 1e-300))


def _run(problem, x0, t_end, dt, scheme, rho_inf=0.5, xdot0=None):
    st = State(0.0, np.array(x0, dtype=float), dt)
    if xdot0 is not None:
        st.hist = {"c0": 0.0, "xh": np.array(xdot0, dtype=float)}
    states = [st]
    for st in time_steps(problem, st, t_end, dt, scheme=scheme, rho_inf=rho_inf,
                         newton=NewtonSolver(tol=1e-13, reuse=False)):
        states.append(st)
    return states


@pytest.mark.parametrize("rho_inf", [0.0, 0.3, 0.5, 0.8, 1.0])
def test_generalized_alpha_damps_the_stiff_limit_by_rho_inf(rho_inf):
    """For dx/dt = λ x with λΔt → −∞ the step's amplification matrix on (x_n, ẋ_n) has the
    spectral radius ρ∞: the parameter means what its name says."""
    lam, dt = -1e14, 1.0  # (ρ∞ = 0 is a double root: at finite λΔt it moves by ~|λΔt|^(-1/2))
    pr = LinearODE([[lam]])
    cols = []
    for x0, xd0 in ((1.0, 0.0), (0.0, 1.0)):  # the map (x_n, ẋ_n) → (x_{n+1}, ẋ_{n+1}), column by column
        st = State(0.0, np.array([x0]), dt)
        st.hist = {"c0": 0.0, "xh": np.array([xd0])}
        new, _ = advance(pr, st, dt, NewtonSolver(tol=1e-14, reuse=False), "generalized-alpha", rho_inf)
        cols.append([new.x[0], new.hist["xh"][0]])
    radius = np.max(np.abs(np.linalg.eigvals(np.array(cols).T)))
    assert abs(radius - rho_inf) < 1e-6, radius


def test_generalized_alpha_parameters_refuse_a_rho_outside_the_unit_interval():
    with pytest.raises(ValueError, match="rho_inf"):
        generalized_alpha_parameters(1.5)
    with pytest.raises(ValueError, match="time derivative"):
        generalized_alpha_weights(State(0.0, np.zeros(1), 0.1), 0.1, 0.5)


def test_rho_inf_one_is_the_midpoint_rule_and_keeps_an_oscillator_s_energy():
    """ρ∞ = 1 is the implicit midpoint rule: on the undamped oscillator q̈ = −ω² q it keeps
    q² ω² + p² to round-off over 400 steps at ωΔt = 0.25, where BDF2 loses a known share."""
    omega, dt = 2 * np.pi, 0.25 / (2 * np.pi)
    pr = LinearODE([[0.0, 1.0], [-omega**2, 0.0]])
    x0 = [1.0, 0.0]
    energy = lambda x: (omega * x[0]) ** 2 + x[1] ** 2  # noqa: E731
    ga = _run(pr, x0, 400 * dt, dt, "generalized-alpha", 1.0, xdot0=pr.A @ np.array(x0))
    bdf = _run(pr, x0, 400 * dt, dt, "bdf2")
    e0 = energy(x0)
    assert abs(energy(ga[-1].x) / e0 - 1) < 1e-10
    # BDF2 in A's eigenbasis: x_n = a ζ₁ⁿ + b ζ₂ⁿ, the roots of (3/2 − z) ζ² − 2 ζ + 1/2 = 0 at
    # z = iωΔt, with x_0 = 1 and x_1 = 1/(1 − z) (the backward-Euler start); after 400 steps
    # the parasitic root (|ζ₂| ≈ 0.35) is gone, and the energy ratio is |a|² |ζ₁|^800
    z = 1j * omega * dt
    z1, z2 = sorted(np.roots([1.5 - z, -2.0, 0.5]), key=abs, reverse=True)
    a = (1 / (1 - z) - z2) / (z1 - z2)
    expected = abs(a) ** 2 * abs(z1) ** 800
    assert abs(energy(bdf[-1].x) / e0 / expected - 1) < 1e-8


def test_rho_inf_zero_reproduces_bdf2():
    """With ρ∞ = 0 (α_m = 3/2, α_f = γ = 1) the generalized-α step is BDF2's: the same states
    from the same backward-Euler start, to round-off."""
    pr = LinearODE([[-1.0, 3.0], [-3.0, -0.5]], forcing=lambda t: np.array([np.sin(5 * t), 1.0]))
    a = _run(pr, [1.0, -1.0], 2.0, 0.05, "generalized-alpha", 0.0)
    b = _run(pr, [1.0, -1.0], 2.0, 0.05, "bdf2")
    np.testing.assert_allclose(a[-1].x, b[-1].x, rtol=0, atol=1e-11)


@pytest.mark.parametrize("rho_inf", [0.5, 1.0])
def test_generalized_alpha_is_second_order_with_time_dependent_forcing(rho_inf):
    """A forced, damped oscillator against its exact solution: the error at t = 2 falls at order
    2 ± 0.15 (the forcing is evaluated at the intermediate time t_n + α_f Δt)."""
    omega, zeta = 3.0, 0.1
    A = np.array([[0.0, 1.0], [-omega**2, -2 * zeta * omega]])
    pr = LinearODE(A, forcing=lambda t: np.array([0.0, np.cos(2.0 * t)]))
    # exact: x = homogeneous + particular; particular q_p = a cos 2t + b sin 2t
    M = np.array([[omega**2 - 4.0, 4 * zeta * omega], [-4 * zeta * omega, omega**2 - 4.0]])
    a, b = np.linalg.solve(M, [1.0, 0.0])
    xp = lambda t: np.array([a * np.cos(2 * t) + b * np.sin(2 * t),  # noqa: E731
                             -2 * a * np.sin(2 * t) + 2 * b * np.cos(2 * t)])
    x0 = np.array([1.0, 0.0])
    w, V = np.linalg.eig(A)
    coef = np.linalg.solve(V, x0 - xp(0.0))
    exact = np.real(V @ (coef * np.exp(w * 2.0))) + xp(2.0)
    xdot0 = A @ x0 + pr.forcing(0.0)
    dts = [0.04, 0.02, 0.01]
    err = [np.abs(_run(pr, x0, 2.0, dt, "generalized-alpha", rho_inf, xdot0=xdot0)[-1].x - exact).max()
           for dt in dts]
    rates = np.log2(np.array(err[:-1]) / np.array(err[1:]))
    assert np.all(np.abs(rates - 2.0) < 0.15), (rates, err)
