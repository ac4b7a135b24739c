"""The periodic state of a periodically driven problem, by shooting (Newton–Krylov on the period map).

A problem driven with period T (a replayed FSI cycle, a periodically varying boundary value)
relaxes towards a state that repeats every period. Marching to it costs as many periods as the
slowest relaxation needs (e^{−t/τ} to the tolerance: ≈ τ/T · ln(1/tol) periods). Shooting solves
for it directly: with P the *period map* — the discrete scheme advancing a state by one period —
the periodic state is the root of

    F(x) = x − P(x) = 0,

found by Newton's method, each Newton correction solved by GMRES on the operator I − P'(x):

    (I − P'(x_k)) δ = −F(x_k),   x_{k+1} = x_k + δ.

Each GMRES iteration needs one product P'(x) v: either supplied (``jvp``: the period of the
*linearised* scheme along the trajectory from x_k, e.g. on the factorisations the steps kept) or
the finite difference of P,

    P'(x) v ≈ (P(x + h v) − P(x)) / h,   h = fd_eps · max(‖x‖, ‖P(x)‖) / ‖v‖,

which costs one period of the full scheme per product. For an affine P (linear uptake) the
difference is exact for any h (the only error is round-off, ≈ u ‖x‖ / (h ‖v‖) relative); for a
nonlinear P its truncation error is O(h) and the noise of the steps' own solver tolerance
(δ_step relative) adds δ_step / fd_eps: fd_eps ≈ √δ_step balances them.

The spectrum of P' for a decaying (diffusion–reaction) problem lies in [0, e^{−T/τ}]: I − P' is
well conditioned except for the few slowest modes (eigenvalue 1 − e^{−T/τ} ≈ T/τ), which GMRES
resolves in about as many iterations as there are such modes — independent of how slow they are,
while marching needs ≈ τ/T periods per decade.

Preconditioning (``preconditioner``, applied on the right, so that GMRES's residual is the
true one): the slow modes make I − P' ill conditioned — with M ċ = −L c the semi-discrete
problem, a mode of rate 1/τ (M⁻¹L's eigenvalue) has 1 − e^{−T/τ}, from ≈ T/τ (slow) to ≈ 1
(fast). The *averaged-generator* preconditioner (:func:`averaged_generator_preconditioner`)

    M_P⁻¹ = I + (T L̄)⁻¹ M̄,

with L̄, M̄ the operators averaged over the period, maps each such mode to
(1 − e^{−x})(1 + 1/x), x = T/τ, which lies in [1, 1.3] for every x > 0: the preconditioned
operator's spectrum is clustered whatever the relaxation times (exactly so for a normal,
time-invariant problem; a moving mesh and an advective operator make it approximate). One solve
with L̄ per product.

Forcing term (the GMRES tolerance, relative to ‖F(x_k)‖): ``forcing="eisenstat-walker"``
(choice 2 of Eisenstat & Walker 1996, γ = 0.9, α = 2, with their safeguard γ η_{k−1}^α when it
exceeds 0.1, capped at ``eta_max``; η_0 = ``eta_max``), floored at ``0.5 tol ‖x‖ / ‖F‖`` so that
the last correction is not solved far beyond the Newton tolerance (oversolving), or a fixed
number η (every correction solved to η, floored the same way). Newton stops when the periodicity
residual ‖x − P(x)‖₂ / ‖x‖₂ ≤ ``tol``.

The state and a multistep scheme: with BDF2 a step depends on two levels, so the marched
scheme's periodic state is a fixed point of the map of *both* levels (x_{n−1}, x_n) ↦
(x_{n−1+N}, x_{n+N}) — the unknown must hold both for the fixed point to be exactly the periodic
state of the marched scheme. Restarting every period from one level with a BDF1 start-up step
is another scheme (its start-up error, O(Δt²) once per period, is a periodic forcing of its
own): its fixed point differs from the marched one by about that error (measured in
``tests/test_periodic.py``). This module does not care: x is whatever vector the caller's P maps.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import scipy.sparse.linalg as spla

__all__ = ["PeriodicResult", "PeriodicNotConverged", "solve_periodic",
           "averaged_generator_preconditioner"]


@dataclass
class PeriodicResult:
    """What :func:`solve_periodic` found."""

    x: np.ndarray
    converged: bool
    #: Newton iterations (corrections taken)
    newton_iterations: int
    #: P'(x) v products (GMRES matrix–vector products)
    krylov_products: int
    #: evaluations of the period map P itself (the residuals, finite-difference bases, line search)
    period_evaluations: int
    #: ‖x_k − P(x_k)‖ / ‖x_k‖ at every Newton iterate (the first is the start's)
    residual_history: list[float] = field(default_factory=list)
    #: GMRES products per Newton iteration
    krylov_per_newton: list[int] = field(default_factory=list)
    #: the forcing terms used
    forcing_terms: list[float] = field(default_factory=list)
    #: P(x) at the returned x (the state one period on; equal to x to the residual)
    px: np.ndarray | None = None
    reason: str = ""
    wall_s: float = 0.0
    jvp: str = "finite-difference"

    @property
    def residual(self) -> float:
        return self.residual_history[-1] if self.residual_history else float("nan")

    @property
    def periods(self) -> int:
        """Periods of the scheme run: P evaluations plus (finite-difference) products; a supplied
        linearised product counts as one period of the linearised scheme, reported apart."""
        return self.period_evaluations + (self.krylov_products if self.jvp == "finite-difference" else 0)

    def record(self) -> dict:
        """A JSON-able summary."""
        return {"converged": self.converged, "newton_iterations": self.newton_iterations,
                "krylov_products": self.krylov_products, "period_evaluations": self.period_evaluations,
                "periods": self.periods, "jvp": self.jvp, "residual": self.residual,
                "residual_history": list(self.residual_history),
                "krylov_per_newton": list(self.krylov_per_newton),
                "forcing_terms": list(self.forcing_terms), "reason": self.reason,
                "wall_s": self.wall_s}


class PeriodicNotConverged(RuntimeError):
    """Shooting did not reach its tolerance; ``result`` holds the history."""

    def __init__(self, message: str, result: PeriodicResult):
        super().__init__(message)
        self.result = result


def _norm(v: np.ndarray) -> float:
    return float(np.linalg.norm(v))


def solve_periodic(period_map: Callable[[np.ndarray], np.ndarray], x0: np.ndarray, *,
                   jvp: Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray] | None = None,
                   tol: float = 1e-8, maxit: int = 20, forcing: str | float = "eisenstat-walker",
                   eta_max: float = 0.1, fd_eps: float = 1e-6, restart: int = 60,
                   max_products: int = 400, line_search: int = 3,
                   preconditioner: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
                   raise_on_failure: bool = False) -> PeriodicResult:
    """The periodic state x = P(x) by Newton–Krylov (see the module docstring).

    period_map : P, a callable advancing a state vector by one period (returns a new array)
    x0 : the start (e.g. the state after a few marched periods, or the static state)
    jvp : optional ``jvp(x, px, v)`` → P'(x) v, the linearised period along the trajectory from
        x (``px`` = P(x), already computed); default: the finite difference of P
    tol : Newton stops at ‖x − P(x)‖₂ ≤ tol ‖x‖₂
    forcing : "eisenstat-walker" or a fixed forcing term η ∈ (0, 1)
    eta_max : the largest (and first) Eisenstat–Walker forcing term
    fd_eps : the finite difference's relative step (module docstring)
    restart : GMRES restart length; max_products: the limit on all products of the solve
    line_search : halvings of a Newton step that does not reduce ‖F‖ (each one period)
    preconditioner : optional ``preconditioner(x, v)`` ≈ (I − P'(x))⁻¹ v, applied on the right
    raise_on_failure : raise :class:`PeriodicNotConverged` instead of returning converged=False
    """
    if isinstance(forcing, str):
        if forcing != "eisenstat-walker":
            raise ValueError(f"solve_periodic: forcing = {forcing!r}; expected 'eisenstat-walker' "
                             "or a number in (0, 1)")
    elif not 0 < float(forcing) < 1:
        raise ValueError(f"solve_periodic: forcing = {forcing!r} must lie in (0, 1)")
    if not (tol > 0 and fd_eps > 0):
        raise ValueError("solve_periodic: tol and fd_eps must be positive")
    t_start = time.perf_counter()
    res = PeriodicResult(np.array(x0, dtype=float), False, 0, 0, 0,
                         jvp="linearised" if jvp is not None else "finite-difference")

    def P(x):
        res.period_evaluations += 1
        return np.asarray(period_map(x), dtype=float)

    x = res.x
    px = P(x)
    F = x - px
    scale = lambda y: max(_norm(y), 1e-300)  # noqa: E731
    res.residual_history.append(_norm(F) / scale(x))
    eta_prev = None
    f_prev = None
    gamma, alpha = 0.9, 2.0
    while res.residual_history[-1] > tol:
        if res.newton_iterations >= maxit:
            res.reason = f"no convergence in {maxit} Newton iterations (residual {res.residual:.3e})"
            break
        if res.krylov_products >= max_products:
            res.reason = f"the limit of {max_products} Krylov products was reached (residual {res.residual:.3e})"
            break
        fn = _norm(F)
        # the forcing term
        if isinstance(forcing, str):
            if eta_prev is None:
                eta = eta_max
            else:
                eta = gamma * (fn / f_prev) ** alpha
                safeguard = gamma * eta_prev ** alpha
                if safeguard > 0.1:
                    eta = max(eta, safeguard)
                eta = min(eta, eta_max)
        else:
            eta = float(forcing)
        eta = min(max(eta, 0.5 * tol * scale(x) / fn), 0.9)
        res.forcing_terms.append(eta)

        xn = scale(x)
        count = [0]

        def matvec(v, x=x, px=px, xn=xn):
            v = np.asarray(v, dtype=float).ravel()
            count[0] += 1
            vn = _norm(v)
            if vn == 0.0:
                return np.zeros_like(v)
            if jvp is not None:
                return v - np.asarray(jvp(x, px, v), dtype=float)
            h = fd_eps * max(xn, _norm(px)) / vn
            return v - (P(x + h * v) - px) / h

        if preconditioner is None:
            A = spla.LinearOperator((x.size, x.size), matvec=matvec, dtype=float)
        else:  # right preconditioning: (I − P') M⁻¹ y = −F, δ = M⁻¹ y
            A = spla.LinearOperator((x.size, x.size), dtype=float,
                                    matvec=lambda y, x=x: matvec(preconditioner(x, np.ravel(y))))
        budget = max_products - res.krylov_products
        delta, info = spla.gmres(A, -F, rtol=eta, atol=0.0, restart=min(restart, budget),
                                 maxiter=max(1, -(-budget // max(1, min(restart, budget)))))
        if preconditioner is not None:
            delta = preconditioner(x, delta)
        # (a finite-difference product's P evaluation is counted as a product, not a residual)
        if jvp is None:
            res.period_evaluations -= count[0]
        res.krylov_products += count[0]
        res.krylov_per_newton.append(count[0])
        # a step that does not reduce the residual is halved (each trial one period)
        lam = 1.0
        for halving in range(line_search + 1):
            xt = x + lam * delta
            pt = P(xt)
            Ft = xt - pt
            if _norm(Ft) < fn or halving == line_search:
                break
            lam *= 0.5
        x, px, F = xt, pt, Ft
        res.newton_iterations += 1
        res.residual_history.append(_norm(F) / scale(x))
        f_prev, eta_prev = fn, eta
        if not np.isfinite(res.residual_history[-1]):
            res.reason = "the periodicity residual is not finite"
            break
        if info != 0 and res.residual_history[-1] > tol and res.krylov_products >= max_products:
            res.reason = (f"GMRES did not reach its tolerance {eta:.2e} within the {max_products} "
                          f"products allowed (residual {res.residual:.3e})")
            break
    res.x, res.px = x, px
    res.converged = res.residual_history[-1] <= tol
    if res.converged:
        res.reason = (f"periodicity residual {res.residual:.3e} <= {tol:.1e} after "
                      f"{res.newton_iterations} Newton iterations, {res.krylov_products} products")
    res.wall_s = time.perf_counter() - t_start
    if not res.converged and raise_on_failure:
        raise PeriodicNotConverged(f"shooting for the periodic state did not converge: {res.reason}", res)
    return res


def averaged_generator_preconditioner(solve_L: Callable[[np.ndarray], np.ndarray],
                                      mass: Callable[[np.ndarray], np.ndarray], period: float,
                                      levels: int = 1) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    """M_P⁻¹ v = v + (T L̄)⁻¹ M̄ v (module docstring) for a state of ``levels`` equal-length
    levels (a multistep scheme's): the correction is computed from the levels' mean, the
    smooth part that the slow modes live in, and added to every level (the levels' differences,
    which P' damps within a few steps, are left alone). ``solve_L(b)`` solves L̄ y = b (zero on
    constrained unknowns), ``mass(v)`` is M̄ v."""
    if levels < 1:
        raise ValueError(f"levels = {levels!r} must be at least 1")

    def apply(x, v):
        v = np.asarray(v, dtype=float)
        parts = v.reshape(levels, -1)
        corr = solve_L(mass(parts.mean(axis=0))) / period
        return (parts + corr[None, :]).ravel()

    return apply
