"""Crosswind discontinuity capturing: exact Jacobian, consistency, inertness, MMS orders, solver.

The sharp-layer acceptance cases themselves (≤ 1 % of the data range) are in
tests/test_stability_convection.py (step inflow) and tests/test_stage3.py (static streamer).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from streamer import mesh as meshing
from streamer.physics.kinetics import Kinetics
from streamer.physics.transport import TransportProblem
from streamer.scene import load_scene
from streamer.solvers.steady import solve_steady
from verification import mms, stage2
from verification.fe import errors, mms_problem

TOL = 0.01  # 1 % of the data range


def _taylor_orders(F, J, x, dx):
    """Observed orders of the zeroth- and first-order Taylor remainders for ε = 10⁻³ … 10⁻⁶
    (the limiter's ramp is only C¹ with width ~D, so ε must be small enough to stay inside a
    smooth branch at every quadrature point)."""
    f0 = F(x)
    Jdx = J(x) @ dx
    eps = 10.0 ** -np.arange(3, 7)
    r0 = [np.linalg.norm(F(x + e * dx) - f0) for e in eps]
    r1 = [np.linalg.norm(F(x + e * dx) - f0 - e * Jdx) for e in eps]
    return np.diff(np.log(r0)) / np.diff(np.log(eps)), np.diff(np.log(r1)) / np.diff(np.log(eps))


def _dc(problem, **kw):
    """The same problem with the shock-capturing term switched on."""
    return dataclasses.replace(problem, shock_capturing=True, **kw)


@pytest.mark.parametrize("order", [1, 2])
@pytest.mark.parametrize("mode", ["element", "pointwise"])
def test_jacobian_taylor_with_shock_capturing(order, mode):
    """Newton uses the exact derivative of the term (ν's dependence on c included):
    ‖F(x+εδ) − F(x) − εJδ‖ = O(ε²), with Monod uptake, a source and SUPG."""
    ms = mms.get("convection-diffusion-reaction-2d")
    pr = _dc(mms_problem(ms, meshing.square_mesh(0.2), order, lumped_reaction=False), dc_mode=mode)
    assert pr.shock_capturing_active and "shock-capturing" in pr.assembled
    rng = np.random.default_rng(3)
    x = 0.5 + 0.3 * rng.random(pr.ndofs)
    dx = rng.standard_normal(pr.ndofs)
    nu = pr.crosswind_viscosity(x)
    assert np.mean(nu > 0) > 0.5  # the term really is active at this state
    o0, o1 = _taylor_orders(pr.residual, pr.jacobian, x, dx)
    assert np.all(np.abs(o0 - 1) < 0.05)
    assert np.all(np.abs(o1 - 2) < 0.1)


def test_jacobian_taylor_transient_strong_residual():
    """With ∂c/∂t in the strong residual (BDF: ċ = (a0 c − hist)/Δt) the Jacobian is exact too."""
    ms = mms.get("convection-diffusion-reaction-2d")
    pr = _dc(mms_problem(ms, meshing.square_mesh(0.2), 1))
    rng = np.random.default_rng(4)
    hist = 0.5 + 0.3 * rng.random(pr.ndofs)
    a0, dt = 1.5, 0.05
    F = lambda x: pr.residual(x, 0.0, dcdt=(a0 * x - hist) / dt)  # noqa: E731
    J = lambda x: pr.jacobian(x, 0.0, dcdt=(a0 * x - hist) / dt, dcdt_dc=a0 / dt)  # noqa: E731
    x = hist + 0.05 * rng.standard_normal(pr.ndofs)
    o0, o1 = _taylor_orders(F, J, x, rng.standard_normal(pr.ndofs))
    assert np.all(np.abs(o1 - 2) < 0.1)


def test_inactive_without_velocity_flag_or_second_dimension():
    """Diffusion–reaction problems and 1D problems are exactly what they were."""
    m = meshing.square_mesh(0.1)
    kw = dict(order=1, diffusivity=1.0, kinetics=Kinetics("monod", 2.0, 0.1), dirichlet={"left": 1.0})
    a = TransportProblem(m, shock_capturing=True, **kw)
    b = TransportProblem(m, shock_capturing=False, **kw)
    assert a.assembled == b.assembled == ["diffusion", "mass", "reaction"]
    assert not a.shock_capturing_active
    c = np.linspace(0.0, 1.0, a.ndofs)
    assert np.array_equal(a.residual(c), b.residual(c))
    assert abs(a.jacobian(c) - b.jacobian(c)).max() == 0
    # with a velocity but the flag off (the TransportProblem default)
    vel = lambda x: np.stack([np.ones_like(x[0]), np.zeros_like(x[0])])  # noqa: E731
    off = TransportProblem(m, velocity=vel, **kw)
    assert "shock-capturing" not in off.assembled and not off.shock_capturing_active
    assert "shock-capturing" in TransportProblem(m, velocity=vel, shock_capturing=True, **kw).assembled
    # 1D: there is no crosswind direction
    line = TransportProblem(meshing.interval_mesh(1.0, 20), velocity=lambda x: np.ones_like(x),
                            shock_capturing=True, dirichlet={"base": 0.0, "surface": 1.0})
    assert "shock-capturing" not in line.assembled and line.linear


def test_context_switch_and_linearity_flag():
    pr = _dc(stage2.inflow_problem(8, 1e4, math.pi / 6, "step", 1))
    assert pr.shock_capturing_active and not pr.linear
    c = stage2.solve_linear_steady(dataclasses.replace(pr, shock_capturing=False))
    with pr.shock_capturing_off():
        assert not pr.shock_capturing_active and pr.linear
        r_off = pr.residual(c)
    assert pr.shock_capturing_active
    assert np.abs(r_off[pr.free]).max() < 1e-12  # the plain SUPG residual of the SUPG solution
    assert np.abs(pr.residual(c)[pr.free]).max() > 1e-6  # the term acts at the sharp layer


def test_vanishes_for_exact_solutions():
    """Consistency: where R_h(c) = 0 the term is zero, so an exactly representable solution is
    reproduced (P1: linear c; P2: quadratic c, including −DΔc in the strong residual)."""
    b = np.array([1.0, 0.5])
    D = 1e-5
    vel = lambda x: np.stack([b[0] + 0 * x[0], b[1] + 0 * x[0]])  # noqa: E731
    cases = {
        1: (lambda x: 1.0 + 2.0 * x[0] - x[1], lambda x, t: b[0] * 2.0 - b[1] + 0 * x[0]),
        2: (lambda x: x[0] ** 2 + x[0] * x[1],
            lambda x, t: b[0] * (2 * x[0] + x[1]) + b[1] * x[0] - 2 * D),
    }
    m = meshing.square_mesh(0.2)
    for order, (c, f) in cases.items():
        pr = TransportProblem(m, order=order, diffusivity=D, velocity=vel, shock_capturing=True,
                              dirichlet={k: (lambda x, c=c: c(x)) for k in m.boundaries}, source=f)
        exact = c(pr.basis.doflocs)
        assert np.abs(pr.crosswind_viscosity(exact)).max() == 0.0
        r = solve_steady(pr, pr.dirichlet_values(), 1.0)
        assert np.abs(r.x - exact).max() < 1e-9


@pytest.mark.parametrize("order", [1, 2])
def test_mms_orders_kept(order):
    """Convection dominated MMS (Pe = 10⁴): SUPG's orders p + ½ (L²) and p (H¹) − 0.15 hold with
    the term on, and on the finest level the error is SUPG's to 10 %."""
    ms = stage2.mms_solution("convection-diffusion-2d", 1e4)
    h, e_dc, e_supg, h1 = [], [], [], []
    for n in stage2.QUICK_LEVELS:
        m = stage2.square(n)
        base = mms_problem(ms, m, order)
        guess = base.dirichlet_values()
        guess[base.free] = float(np.mean(guess[base.D_dofs]))
        pr = _dc(base)
        r = solve_steady(pr, guess, 1.0)
        assert r.shock_capturing["converged"]
        l2, hh1 = errors(pr, r.x, ms)
        h.append(stage2.mesh_h(m))
        e_dc.append(l2)
        h1.append(hh1)
        e_supg.append(errors(base, solve_steady(base, guess, 1.0).x, ms)[0])
    lh = np.log(h)
    assert np.polyfit(lh, np.log(e_dc), 1)[0] >= order + 0.5 - 0.15
    assert np.polyfit(lh, np.log(h1), 1)[0] >= order - 0.15
    assert e_dc[-1] <= 1.1 * e_supg[-1]


def test_newton_iterations_on_the_sharp_layer():
    """P1 step inflow: plain SUPG first (1 step, linear), then Newton with the exact Jacobian
    converges directly, in well under 20 iterations."""
    pr = _dc(stage2.inflow_problem(32, 1e4, math.pi / 6, "step", 1))
    r = solve_steady(pr, pr.dirichlet_values(), 1.0)
    info = r.shock_capturing
    assert info["supg_iterations"] == 1
    assert info["converged"] and info["stages"] == [(0.0, info["dc_iterations"], True)]
    assert info["dc_iterations"] < 20
    assert np.abs(pr.residual(r.x)[pr.free]).max() < 1e-9 * np.abs(pr.load() - pr.A @ pr.dirichlet_values()).max()


def test_stalled_newton_recovers_the_requested_ramp():
    """P2, n = 16, with the former regularisation κ = 10⁻³: plain Newton stalls at the layer
    (backtracking on ‖F‖∞ accepts ever smaller steps); the damped Newton (NLEQ-ERR) or, failing
    that, the continuation δ = D + r ν_max, r = 1/16, … , 0, reaches the requested term and a
    true root of it. With the default κ = 3·10⁻³ plain Newton converges directly."""
    pr = _dc(stage2.inflow_problem(16, 1e4, math.pi / 6, "step", 2), dc_eps=1e-3)
    r = solve_steady(pr, pr.dirichlet_values(), 1.0)
    info = r.shock_capturing
    assert not info["stages"][0][2]  # the direct attempt did not converge ...
    assert info["converged"] and info["stages"][-1][2]  # ... a later stage did
    assert info["ramp"] == info["solved_ramp"] == info["requested_ramp"] == 0.0
    assert pr.dc_ramp == 0.0  # restored
    scale = np.abs(pr.residual(pr.dirichlet_values())[pr.free]).max()
    assert np.abs(pr.residual(r.x)[pr.free]).max() < 1e-8 * scale
    assert stage2.overshoot(r.x) <= TOL


@pytest.mark.parametrize("theta", [0.0, math.pi / 4])
def test_layer_aligned_with_the_flow_is_damped_not_removed(theta):
    """Known limit of a residual-based term: a crosswind wiggle generated at the discontinuous
    inflow and then constant along the streamlines has R_h ≈ 0 downstream, so it is damped only
    where it is generated. P1, n = 32, mesh Pe 10⁴: SUPG 9.6 % (θ = 0) / 13.7 % (θ = π/4);
    with the term ≈ 5 %: at least a 40 % reduction, not the 1 % of the θ = π/6 case."""
    base = stage2.inflow_problem(32, 1e4, theta, "step", 1)
    before = stage2.overshoot(stage2.solve_linear_steady(base))
    r = solve_steady(_dc(base), base.dirichlet_values(), 1.0)
    assert r.shock_capturing["converged"]
    assert stage2.overshoot(r.x) <= 0.6 * before


def test_solver_reports_an_unreached_ramp():
    """Forced non-convergence (dc_maxit = 5 on the case above, where r = 0 needs 17 damped
    iterations and r = 1 needs 4): the solution returned solves a
    smoother limiter, the record says which (``converged`` False, ``solved_ramp`` > the
    requested 0), the problem holds that ramp, and the result is marked not converged."""
    pr = _dc(stage2.inflow_problem(16, 1e4, math.pi / 6, "step", 2), dc_eps=1e-3)
    r = solve_steady(pr, pr.dirichlet_values(), 1.0, dc_maxit=5)
    info = r.shock_capturing
    assert info["requested_ramp"] == 0.0 and not info["converged"] and not r.converged
    assert info["solved_ramp"] > 0.0 and pr.dc_ramp == info["solved_ramp"]
    scale = np.abs(pr.residual(pr.dirichlet_values())[pr.free]).max()
    assert np.abs(pr.residual(r.x)[pr.free]).max() < 1e-8 * scale  # a root of *that* equation


def test_scene_key_default_and_override():
    sc = load_scene("static")
    assert sc.numerics.shock_capturing is True
    off = load_scene("static", ["numerics.shock_capturing=false"])
    assert off.numerics.shock_capturing is False
