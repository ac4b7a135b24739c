"""Steady solves of a transport problem: Newton, with continuation for stiff uptake laws and for
the discontinuity-capturing term.

Stiff kinetics
--------------
A zero-order law regularised as k c/(c + ε) with ε ≪ c0 (or a Monod law with K ≪ c0) has a
derivative k/ε at c = 0: from a constant first guess Newton overshoots into the extension
region and stalls. Continuation in the saturation constant — solve with K_j = max(K, c0 10⁻ʲ),
j = 1, 2, …, each from the previous solution — follows the solution branch into the stiff limit.

Shock capturing
---------------
With the crosswind discontinuity-capturing term of
:class:`streamer.physics.transport.TransportProblem` the problem is nonlinear even for linear
kinetics. It is solved in two stages:

1. the plain SUPG problem (the term switched off; one Newton step when the kinetics are
   linear, the continuation above when they are stiff) — the first guess;
2. Newton on the full residual with the *exact* Jacobian of the term (ν's derivative included,
   checked by a Taylor test), from that guess: first plain Newton (backtracking on ‖F‖∞,
   ``PLAIN_DC_MAXIT`` iterations), and if that stalls, again from the guess, Newton globalised
   by Deuflhard's affine-invariant damping (NLEQ-ERR, :func:`damped_newton`).

Why Newton can stall here: the term is nearly non-smooth. ν ∝ |R_h|/|∇c_h| is regularised only
where |∇c_h| falls to κ c_ref/h⊥ (κ = ``dc_eps``), and the limiter switches ν on over a ramp
of width δ = D + r ν_max (r = ``dc_ramp``, 0 by default), ~1/60 – 1/1000 of ν's range on the
channel meshes; the Jacobian then changes by O(1) over a short distance and a full step often
leaves its region of validity. Plain Newton with backtracking on ‖F‖∞ stalls (steps of 10⁻³
accepted for dozens of iterations, ‖F‖ stuck at 10⁻⁴ – 10⁻³ of its start: the static streamer
with 10 µm on Γ, the P2 step inflow, both with the former κ = 10⁻³). Measured on the coarse
static streamer: a wider ramp (r = 1/16, 1/4) did *not* make Newton converge, a larger κ did
(10⁻² and 10⁻¹: 4 – 10 iterations) — the default κ = 3·10⁻³ is the main cure, see
:mod:`streamer.physics.transport`. The damped Newton is the second line: its monotonicity test
on the *simplified Newton correction* ‖J(x_k)⁻¹F(x_k + λΔx_k)‖ instead of ‖F‖, with predicted
damping factors, is invariant under scaling of the equations (hence of the scene's units) and
reached the requested equation on those κ = 10⁻³ cases in 10 – 60 iterations. It is not the
first choice: where plain Newton converges it is as fast or faster, and on hard cases its path
(forced λ_min steps) is sensitive to round-off — at κ = 10⁻³ one coarse mesh took 73
iterations, and the same mesh scaled by 0.1 did not converge in 100.

If stage 2 still fails, a continuation in the limiter's ramp width is used: the ramp
δ = D + r ν_max with r = 1/16, 1/64, … and finally the requested value (from r = 1, 1/4, …
only if the first stage fails), each stage from the previous solution. Large r smooths the
switch (r → ∞ is plain SUPG). If the requested ramp is not reached, the solution of the last
converged stage is returned — a converged solution of a *different* (more regularised, still
consistent) equation — ``problem.dc_ramp`` is left at that value (so that residual-based
diagnostics see the equation actually solved), a warning names it, and the returned
``shock_capturing`` record says so (``converged`` False, ``solved_ramp`` ≠ ``requested_ramp``):
callers must report it (the channel model records it in the run's ``failures``, so the CLI
exits with an error; see :meth:`streamer.channel.ChannelModel.solve_transport`).
"""

from __future__ import annotations

import dataclasses
import logging

import numpy as np

from .newton import ConvergenceError, NewtonResult, newton

log = logging.getLogger(__name__)

#: ramp factors r of the shock-capturing homotopy (then the problem's own ``dc_ramp``); it
#: starts at DC_RAMP_LADDER[DC_RAMP_START] and only goes back to the smoother entries if that
#: first stage fails
DC_RAMP_LADDER = tuple(4.0**-j for j in range(0, 8))
DC_RAMP_START = 2
#: iterations of the plain Newton attempt of the shock-capturing stage before the damped one
PLAIN_DC_MAXIT = 25


def _solve_plain(problem, x: np.ndarray, c_scale: float, **newton_kw) -> NewtonResult:
    """Newton (with the saturation-constant continuation for stiff kinetics) on ``problem``."""
    kin = problem.kinetics  # the shock-capturing term is off here: linear iff the kinetics are
    kw = dict(solver=problem.solver, linear=kin.linear) | newton_kw
    stiff = kin.kind in ("monod", "zero-order") and kin.half_saturation < 1e-2 * c_scale
    if not stiff:
        try:
            return newton(problem.residual, problem.jacobian, x, problem.free, **kw)
        except ConvergenceError:
            if kin.kind not in ("monod", "zero-order"):
                raise
    ladder = [c_scale * 10.0**-j for j in range(1, 40) if c_scale * 10.0**-j > kin.half_saturation]
    total = NewtonResult(x, True, 0)
    try:
        for K in ladder + [kin.half_saturation]:
            problem.kinetics = dataclasses.replace(kin, half_saturation=K)
            r = newton(problem.residual, problem.jacobian, x, problem.free, **kw)
            x = r.x
            total.iterations += r.iterations
            total.factorizations += r.factorizations
            total.residual_norms += r.residual_norms
    finally:
        problem.kinetics = kin
    total.x = x
    return total


def _accumulate(total: NewtonResult, r: NewtonResult) -> None:
    total.iterations += r.iterations
    total.factorizations += r.factorizations
    total.residual_norms += r.residual_norms


def damped_newton(residual, jacobian, x0: np.ndarray, free: np.ndarray, *, scale: float,
                  rtol: float = 1e-11, xtol: float = 1e-11, maxit: int = 100, solver: str = "auto",
                  lam_min: float = 1e-4, monitor=None) -> NewtonResult:
    """Newton with Deuflhard's error-oriented, affine-invariant damping (NLEQ-ERR; P. Deuflhard,
    *Newton Methods for Nonlinear Problems*, Springer 2004, §3.3.3, the "restricted" monotonicity
    test), for residual(x)[free] = 0 from ``x0`` (non-free entries kept). Never raises.

    Each iteration factorises J(x_k), takes the Newton correction Δx_k = −J_k⁻¹F(x_k) and
    accepts x_k + λΔx_k when the simplified correction Δx̄ = −J_k⁻¹F(x_k + λΔx_k) (same
    factorisation) shrinks, Θ = ‖Δx̄‖/‖Δx_k‖ < 1 − λ/4; otherwise λ is reduced to the
    predicted λ' = min(½λ, ½‖Δx_k‖λ²/‖Δx̄ − (1 − λ)Δx_k‖). The first λ of an iteration is
    predicted from the previous one. The norms are root-mean-square values of the corrections
    divided by ``scale``, so the test does not depend on the units of c or of the equations
    (a scene scaled in every length takes the same steps).

    Parameters
    ----------
    scale : concentration scale [mol m⁻³] of the correction norms (e.g. c0)
    rtol : converged when ‖F‖∞ ≤ rtol ‖F(x0)‖∞ ...
    xtol : ... or when a full step's simplified correction has ‖Δx̄‖ ≤ xtol (relative to
        ``scale``); that correction is then added (the quadratically convergent last step)
    maxit : iterations (factorisations) allowed
    lam_min : smallest damping factor; a step of lam_min is taken when no larger one passes
        the test
    monitor : called as ``monitor(iteration, ‖F‖∞)`` after every iteration

    Returns
    -------
    NewtonResult (``residual_norms``: ‖F‖∞ after every iteration; ``converged`` False when
    ``maxit`` is used up or the residual is not finite)
    """
    from .. import linalg

    x = np.array(x0, dtype=float)
    F = residual(x)[free]
    norms = [float(np.max(np.abs(F))) if F.size else 0.0]
    result = NewtonResult(x, True, 0, norms)
    if norms[0] == 0.0 or F.size == 0:
        return result
    f0 = norms[0]
    sq = np.sqrt(F.size) * float(scale)

    def nrm(v):
        return float(np.linalg.norm(v)) / sq

    lam, prev = 1.0, None
    for it in range(1, maxit + 1):
        solve = linalg.factorize(jacobian(x)[free][:, free], solver)
        result.factorizations += 1
        dx = -solve(F)
        ndx = nrm(dx)
        if not np.isfinite(ndx):
            break
        if prev is not None:  # prediction from the last iteration's correction pair
            dx_p, dxbar_p, lam_p = prev
            den = nrm(dxbar_p - dx) * ndx
            lam = min(1.0, nrm(dx_p) * nrm(dxbar_p) / den * lam_p) if den > 0 else 1.0
        lam = max(lam, lam_min)
        reduced = False
        while True:
            xt = x.copy()
            xt[free] += lam * dx
            Ft = residual(xt)[free]
            dxbar = -solve(Ft)
            ndxbar = nrm(dxbar)
            theta = ndxbar / ndx if ndx > 0 else 0.0
            den = nrm(dxbar - (1.0 - lam) * dx)
            mu = 0.5 * ndx * lam**2 / den if den > 0 else np.inf
            if not np.isfinite(ndxbar) or theta >= 1.0 - lam / 4.0:
                if lam <= lam_min:
                    break
                lam = max(min(mu, 0.5 * lam), lam_min)
                reduced = True
                continue
            if not reduced and lam < 1.0 and min(1.0, mu) >= 4.0 * lam:
                lam = min(1.0, mu)  # the prediction was too cautious: retry with the larger λ
                continue
            break
        nt = float(np.max(np.abs(Ft)))
        if not np.isfinite(nt):
            result.iterations = it
            break
        # at λ = lam_min the step is taken even when the test fails (a tiny step and a fresh
        # Jacobian get Newton off a ridge of the limiter; convergence is judged only by the
        # residual and the corrections below, so this does not change what is accepted)
        x, F = xt, Ft
        norms.append(nt)
        result.iterations = it
        if monitor is not None:
            monitor(it, nt)
        log.debug("damped newton it %d |F|=%.3e lambda=%.3g theta=%.3g |dx|=%.3e", it, nt, lam, theta, ndx)
        if nt <= rtol * f0:
            result.x = x
            return result
        if lam == 1.0 and ndxbar <= xtol:
            x = x.copy()
            x[free] += dxbar
            F = residual(x)[free]
            norms.append(float(np.max(np.abs(F))))
            result.x = x
            return result
        prev = (dx, dxbar, lam)
    result.x = x
    result.converged = False
    return result


def solve_steady(problem, guess: np.ndarray, c_scale: float, *, dc_maxit: int = 100,
                 **newton_kw) -> NewtonResult:
    """Solve ``problem.residual(c) = 0`` (free DOFs) from ``guess``.

    Parameters
    ----------
    problem : a :class:`streamer.physics.transport.TransportProblem`
    guess : first guess (Dirichlet entries are overwritten with the data)
    c_scale : a typical concentration (e.g. c0) [mol m⁻³] for the continuation ladder and the
        norms of the damped Newton of the shock-capturing stage
    dc_maxit : Newton iterations allowed per shock-capturing stage
    newton_kw : passed to :func:`streamer.solvers.newton.newton` (the SUPG stage); ``rtol``,
        ``xtol``, ``solver`` and ``monitor`` also to :func:`damped_newton`

    Returns
    -------
    NewtonResult with the total iteration / factorisation counts. With shock capturing it has
    an extra attribute ``shock_capturing`` (dict): ``requested_ramp`` (the problem's
    ``dc_ramp`` on entry), ``solved_ramp`` (the ramp factor r of the equation the returned
    solution solves; also ``ramp``), ``converged`` (True when ``solved_ramp ==
    requested_ramp``), ``supg_iterations`` (stage 1), ``dc_iterations`` (stage 2, all
    continuation stages), ``stages`` (list of (ramp factor, iterations, converged)) and
    ``method``. When the requested ramp is not reached the result is *not* an error here: the
    caller must report ``converged`` False (module docstring).
    """
    x = np.array(guess, dtype=float)
    x[problem.D_dofs] = problem.dirichlet_values()[problem.D_dofs]
    if not getattr(problem, "shock_capturing_active", False):
        return _solve_plain(problem, x, c_scale, **newton_kw)

    with problem.shock_capturing_off():
        base = _solve_plain(problem, x, c_scale, **newton_kw)
    kw = {k: v for k, v in (dict(solver=problem.solver) | newton_kw).items()
          if k in ("rtol", "xtol", "solver", "monitor")}
    kw |= dict(maxit=dc_maxit, scale=c_scale)
    total = NewtonResult(base.x, True, base.iterations, list(base.residual_norms), base.factorizations)
    target = problem.dc_ramp
    info = {"method": "damped Newton (NLEQ-ERR), exact Jacobian", "requested_ramp": target,
            "solved_ramp": target, "ramp": target, "converged": True,
            "supg_iterations": base.iterations, "dc_iterations": 0, "stages": []}
    # 2a. plain Newton (backtracking on ‖F‖∞, factorisations reused while it contracts fast):
    # the fastest where it converges; 2b. the damped Newton, from the SUPG solution again
    nkw = dict(solver=problem.solver, maxit=min(dc_maxit, PLAIN_DC_MAXIT)) | newton_kw
    nkw |= dict(linear=False, raise_on_failure=False)
    r = newton(problem.residual, problem.jacobian, base.x, problem.free, **nkw)
    _accumulate(total, r)
    info["dc_iterations"] += r.iterations
    info["stages"].append((target, r.iterations, r.converged))
    if r.converged:
        info["method"] = "Newton, exact Jacobian"
    else:
        r = damped_newton(problem.residual, problem.jacobian, base.x, problem.free, **kw)
        _accumulate(total, r)
        info["dc_iterations"] += r.iterations
        info["stages"].append((target, r.iterations, r.converged))
    if r.converged:
        total.x = r.x
    else:
        log.info("shock capturing: damped Newton did not converge directly (|F| %.3e -> %.3e); "
                 "continuation in the limiter ramp", r.residual_norms[0], r.residual_norms[-1])
        x, reached = base.x, None
        ramps = [v for v in DC_RAMP_LADDER if v > target] + [target]
        start = min(DC_RAMP_START, len(ramps) - 1)
        queue = ramps[start:]
        try:
            while queue:
                ramp = queue.pop(0)
                problem.dc_ramp = ramp
                r = damped_newton(problem.residual, problem.jacobian, x, problem.free, **kw)
                _accumulate(total, r)
                info["dc_iterations"] += r.iterations
                info["stages"].append((ramp, r.iterations, r.converged))
                if r.converged:
                    x, reached = r.x, ramp
                elif reached is None and start > 0:  # the first stage failed: from r = 1
                    queue, start = list(ramps), 0
                else:
                    break
        finally:
            # the problem keeps the ramp its solution belongs to (residual-based diagnostics,
            # e.g. the consistent interface flux, need the residual of the equation solved)
            problem.dc_ramp = target if reached is None else reached
        if reached is None:
            raise ConvergenceError("shock capturing: Newton did not converge even with the "
                                   f"smoothest limiter ramp {DC_RAMP_LADDER[0]}", total)
        total.x = x
        info["ramp"] = info["solved_ramp"] = reached
        info["converged"] = reached == target
        if reached != target:
            total.converged = False
            log.warning("shock capturing: converged only with the limiter ramp δ = D + %.3g ν_max "
                        "(requested %.3g); the problem now holds dc_ramp = %.3g, the equation "
                        "this solution solves", reached, target, reached)
    log.info("shock capturing: %d SUPG + %d Newton iterations (%d factorisations in all)",
             info["supg_iterations"], info["dc_iterations"], total.factorizations)
    total.shock_capturing = info
    return total
