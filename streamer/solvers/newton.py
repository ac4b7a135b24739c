"""Newton's method with exact Jacobians, factorisation reuse and backtracking.

Works on any problem object exposing ``residual(x, t)``, ``jacobian(x)``, ``free`` (indices of
the unknowns not fixed by Dirichlet data) and ``dirichlet_values(t)``.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from .. import linalg

log = logging.getLogger(__name__)


class ConvergenceError(RuntimeError):
    """Newton did not converge; ``result`` holds the history."""

    def __init__(self, message: str, result: "NewtonResult"):
        super().__init__(message)
        self.result = result


@dataclass
class NewtonResult:
    x: np.ndarray
    converged: bool
    iterations: int
    residual_norms: list[float] = field(default_factory=list)
    factorizations: int = 0


def newton(
    residual: Callable[[np.ndarray], np.ndarray],
    jacobian: Callable[[np.ndarray], object],
    x0: np.ndarray,
    free: np.ndarray,
    *,
    rtol: float = 1e-11,
    xtol: float = 1e-11,
    maxit: int = 40,
    solver: str = "auto",
    linear: bool = False,
    reuse_ratio: float = 0.1,
    raise_on_failure: bool = True,
    monitor: Callable[[int, float], None] | None = None,
) -> NewtonResult:
    """Solve residual(x)[free] = 0, starting from ``x0`` (whose non-free entries are kept).

    Parameters
    ----------
    rtol : stop when ||F|| ≤ rtol ||F(x0)|| (max-norm over free unknowns)
    xtol : or when the update ||δ||∞ ≤ xtol · max(||x||∞, 1e-300)
    linear : the Jacobian is constant: factorise once, one exact step (plus a check)
    reuse_ratio : keep the last factorisation while each step reduces ||F|| by at least this
        factor (modified Newton while convergence is fast), refresh it otherwise
    monitor : called as ``monitor(iteration, ||F||)`` after every iteration (progress displays)
    """
    x = np.array(x0, dtype=float)
    F = residual(x)[free]
    norms = [float(np.max(np.abs(F))) if F.size else 0.0]
    f0 = norms[0]
    result = NewtonResult(x, True, 0, norms)
    if f0 == 0.0 or F.size == 0:
        return result
    solve = None
    for it in range(1, maxit + 1):
        if solve is None:
            solve = linalg.factorize(jacobian(x)[free][:, free], solver)
            result.factorizations += 1
        dx = -solve(F)
        # backtracking on the residual norm (full steps when Newton behaves)
        lam = 1.0
        while True:
            xt = x.copy()
            xt[free] += lam * dx
            Ft = residual(xt)[free]
            nt = float(np.max(np.abs(Ft)))
            if linear or lam < 1e-3 or (np.isfinite(nt) and nt < norms[-1]):
                break
            lam *= 0.5
        ratio = nt / norms[-1] if norms[-1] > 0 else 0.0
        x, F = xt, Ft
        norms.append(nt)
        result.iterations = it
        step = lam * float(np.max(np.abs(dx)))
        log.debug("newton it %d |F|=%.3e step=%.3e lam=%.3g", it, nt, step, lam)
        if monitor is not None:
            monitor(it, nt)
        if not np.isfinite(nt):
            break
        if nt <= rtol * f0 or step <= xtol * max(float(np.max(np.abs(x))), 1e-300):
            result.x = x
            return result
        # modified Newton: keep the factorisation only while it contracts fast
        if not linear and (ratio > reuse_ratio or lam < 1.0):
            solve = None
    result.x = x
    result.converged = False
    if raise_on_failure:
        raise ConvergenceError(
            f"Newton did not converge in {result.iterations} iterations "
            f"(|F| {norms[0]:.3e} -> {norms[-1]:.3e})", result)
    return result


@dataclass
class NewtonReport:
    """What one :meth:`NewtonSolver.solve` did."""

    converged: bool
    iterations: int
    factorizations: int
    residual_norms: list[float]
    step_norms: list[float]
    reason: str = ""


class NewtonSolver:
    """Newton's method with an exact Jacobian and a factorisation kept *across* solves.

    ``fun(x, jacobian) -> (R, J)`` returns the residual over all dofs and, when asked, the Jacobian
    restricted to ``free`` × ``free``. The last factorisation is reused (chord steps: one residual
    and one back-solve each) for as long as that is cheaper than a fresh one. After each step the
    contraction ρ (ratio of successive step norms; residual ratio for the first step) predicts
    how many more chord steps reach ``tol``; their measured cost is weighed against one
    assembly + factorisation + two steps, and the cheaper is taken (``policy="cost"``). A step
    that contracts by less than ``reuse_ratio`` always triggers a refresh with
    ``policy="ratio"``, the simpler rule; ``reuse_below`` allows chord steps only once the
    relative step is that small (close to the solution). So a slowly changing problem — a time
    step after a time step — pays a factorisation every few steps, not one per iteration.
    ``refresh()`` forgets the factorisation (after Δt changes, for example).

    ``linear_rtol``: the relative residual ‖J δ + R‖ / ‖R‖ each linear solve must reach (an
    inexact-Newton forcing term η, which Pardiso's solve without refinement steps,
    ``refinement=0``, meets on the FSI Jacobians). The iteration then contracts by max(η, ρ), and
    the contraction ρ of a chord step is 1e-3–0.5, so η = 1e-5 changes neither the iteration
    count nor the converged state beyond ``tol``. A solve that misses η is refined, re-analysed
    or redone with SuperLU (:class:`~streamer.linalg.Factorizer`).

    ``factorizer``: a :class:`~streamer.linalg.Factorizer` to use instead of a new one (a
    problem that solves several Newton problems on one pattern shares its analysis).

    ``line_search = k``: backtracking — a step that does not lower the residual's max norm is
    halved up to k times (the steady Navier–Stokes solves from a Stokes start need it).

    ``atol``: a start whose residual (max norm over the free unknowns) is already at most ``atol``
    is returned as converged with no step (a state polished elsewhere: a linear solve of a
    round-off right-hand side is noise, and direct solvers can miss their own residual check on it).

    Converged when the relative step ``step_norm(dx, x)`` ≤ ``tol``, when quadratic convergence
    predicts the next step below ``tol`` after a fresh-Jacobian step, or when a step below
    ``stall_tol`` no longer halves (round-off: the report says so).
    """

    def __init__(self, solver: str = "auto", *, tol: float = 1e-8, maxit: int = 12,
                 reuse: bool = True, reuse_ratio: float = 0.1, max_age: int = 200,
                 divergence: float = 1e6, refinement: int | None = 0, stall_tol: float = 1e-7,
                 policy: str = "cost", line_search: int = 0, reuse_below: float = np.inf,
                 linear_rtol: float = 1e-5, factorizer: linalg.Factorizer | None = None,
                 atol: float = 0.0):
        if policy not in ("cost", "ratio"):
            raise ValueError(f"NewtonSolver: policy = {policy!r} is not allowed: 'cost' or 'ratio'")
        self.solver, self.tol, self.maxit, self.refinement = solver, tol, maxit, refinement
        self.stall_tol, self.policy, self.atol = stall_tol, policy, float(atol)
        self.line_search, self.reuse_below = int(line_search), reuse_below
        self.reuse, self.reuse_ratio, self.max_age, self.divergence = reuse, reuse_ratio, max_age, divergence
        self._solve = None
        #: one factorisation alive at a time: Pardiso's analysis is reused while the pattern holds
        self._factorizer = factorizer or linalg.Factorizer(solver, refinement, linear_rtol)
        self._age = 0
        self._t_chord: float | None = None  # residual + back-solve [s]
        self._t_fresh: float | None = None  # residual + Jacobian + factorisation [s]
        self.stats = {"factorizations": 0, "iterations": 0, "solves": 0, "factorization_s": 0.0,
                      "backsolve_s": 0.0, "residual_s": 0.0}

    def refresh(self) -> None:
        self._solve = None

    @staticmethod
    def _avg(old: float | None, new: float) -> float:
        return new if old is None else 0.7 * old + 0.3 * new

    def _want_fresh(self, rho: float, step: float, iterations_left: int) -> bool:
        """Refresh the factorisation before the next step?"""
        if not self.reuse or not np.isfinite(rho) or rho >= 0.9 or step >= self.reuse_below:
            return True
        if self.policy == "ratio" or self._t_chord is None or self._t_fresh is None:
            return rho > self.reuse_ratio
        need = np.log(self.tol / max(step, 1e-300)) / np.log(max(rho, 1e-300))
        if need > iterations_left:
            return True
        return need * self._t_chord > self._t_fresh + 2.0 * self._t_chord

    def solve(self, fun, x0: np.ndarray, free: np.ndarray, step_norm,
              monitor=None) -> tuple[np.ndarray, NewtonReport]:
        """``monitor``: called as ``monitor(iteration, residual max norm, relative step)`` after
        every iteration (progress displays)."""
        import time

        x = np.array(x0, dtype=float)
        rep = NewtonReport(False, 0, 0, [], [])
        need_J = self._solve is None or not self.reuse
        t0 = time.perf_counter()
        R, J = fun(x, need_J)
        t_res = time.perf_counter() - t0
        self.stats["residual_s"] += t_res
        r = R[free]
        rep.residual_norms.append(float(np.max(np.abs(r))) if r.size else 0.0)
        if rep.residual_norms[0] <= self.atol:
            rep.converged, rep.reason = True, f"start already converged (residual {rep.residual_norms[0]:.2e})"
            return x, rep
        fresh = False
        for it in range(1, self.maxit + 1):
            t_fac = 0.0
            if J is not None:
                t0 = time.perf_counter()
                self._solve = self._factorizer(J)
                t_fac = time.perf_counter() - t0
                self.stats["factorization_s"] += t_fac
                self.stats["factorizations"] += 1
                rep.factorizations += 1
                self._age = 0
                fresh = True
            else:
                fresh = False
            t0 = time.perf_counter()
            dxf = -self._solve(r)
            t_bs = time.perf_counter() - t0
            self.stats["backsolve_s"] += t_bs
            if fresh:
                self._t_fresh = self._avg(self._t_fresh, t_res + t_fac + t_bs)
            else:
                self._t_chord = self._avg(self._t_chord, t_res + t_bs)
            dx = np.zeros_like(x)
            dx[free] = dxf
            x_old = x
            lam = 1.0
            x = x_old + dx
            rn = None
            if self.line_search:  # backtracking on the residual's max norm
                for halving in range(self.line_search + 1):
                    t0 = time.perf_counter()
                    R, _ = fun(x, False)
                    t_res = time.perf_counter() - t0
                    self.stats["residual_s"] += t_res
                    rn = float(np.max(np.abs(R[free])))
                    if np.isfinite(rn) and rn < rep.residual_norms[-1]:
                        break
                    if halving < self.line_search:
                        lam *= 0.5
                        x = x_old + lam * dx
            rep.iterations = it
            self.stats["iterations"] += 1
            step = lam * float(step_norm(dx, x))
            rep.step_norms.append(step)
            if not np.isfinite(step):
                rep.reason = "non-finite Newton update"
                break
            if monitor is not None:
                monitor(it, rn if rn is not None else float("nan"), step)
            steps = rep.step_norms
            predicted = steps[-1] ** 2 / steps[-2] if len(steps) > 1 and steps[-2] > 0 else np.inf
            # a fresh-Jacobian step that no longer shrinks while already tiny is round-off
            stalled = (fresh and len(steps) > 1 and step < self.stall_tol and step > 0.5 * steps[-2])
            if stalled:
                rep.reason = f"stalled at round-off (step {step:.2e})"
            if step <= self.tol or stalled or (fresh and lam == 1.0 and len(steps) > 1
                                               and steps[-1] < 1e-2 * steps[-2] and predicted <= self.tol):
                rep.converged = True
                if rn is not None:
                    rep.residual_norms.append(rn)
                self._age += 1
                if self._age >= self.max_age:
                    self._solve = None
                break
            # next residual; decide whether to refactorise there
            if rn is None:
                t0 = time.perf_counter()
                R, _ = fun(x, False)
                t_res = time.perf_counter() - t0
                self.stats["residual_s"] += t_res
                rn = float(np.max(np.abs(R[free])))
            r = R[free]
            rep.residual_norms.append(rn)
            if not np.isfinite(rn) or rn > self.divergence * max(rep.residual_norms[0], 1e-300):
                rep.reason = f"residual diverged ({rep.residual_norms[0]:.3e} -> {rn:.3e})"
                break
            rho = (steps[-1] / steps[-2] if len(steps) > 1 and steps[-2] > 0
                   else rn / max(rep.residual_norms[-2], 1e-300))
            if lam < 1.0 or self._want_fresh(rho, step, self.maxit - it):
                t0 = time.perf_counter()
                R, J = fun(x, True)
                t_res = time.perf_counter() - t0  # this residual comes with its Jacobian
                self.stats["residual_s"] += t_res
                r = R[free]
            else:
                J = None
        else:
            rep.reason = f"no convergence in {self.maxit} iterations (last step {rep.step_norms[-1]:.3e})"
        if not rep.converged:
            self._solve = None
        log.debug("newton: %s steps %s residuals %s", rep.converged,
                  ["%.1e" % s for s in rep.step_norms], ["%.1e" % r for r in rep.residual_norms])
        return x, rep
