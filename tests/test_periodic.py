"""The periodic state by shooting (streamer.solvers.periodic) on a slab with a closed form.

A slab 0 ≤ x ≤ L, c(0, t) = c0 (1 + a sin ωt), no flux at x = L, ∂c/∂t = D ∂²c/∂x² − R(c). With
linear uptake R = k c its periodic solution is

    c_p(x, t) = c0 cosh(μ(L − x))/cosh(μL) + Im[a c0 e^{iωt} cosh(λ(L − x))/cosh(λL)],

μ² = k/D, λ² = (k + iω)/D. Discretised with second-order differences (a ghost node at the wall)
and BDF2 at N equal steps per period. The method of lines' own periodic solution is closed form
too (a complex linear solve), so the errors in h and in Δt are measured apart: the fully
discrete periodic state against the semi-discrete one is the time error (BDF2: order 2), the
semi-discrete one against c_p the space error (order 2).
"""

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from streamer.solvers.periodic import PeriodicNotConverged, solve_periodic

D, L, C0, A, OMEGA = 0.1, 1.0, 1.0, 0.5, 2 * np.pi  # T = 1 s
K_LIN = 0.1  # the slowest mode decays at k + π²D/(4L²) ≈ 0.35 /s: 0.70 per period
Q_MONOD, K_MONOD = 0.2, 0.3  # Monod uptake q c / (K + c)


class Slab:
    """Second-order differences on N cells, BDF2 with ``steps`` per period T = 2π/ω."""

    def __init__(self, cells: int, steps: int, reaction: str = "linear"):
        self.n, self.steps, self.reaction = cells, steps, reaction
        self.h = L / cells
        self.x = self.h * np.arange(1, cells + 1)  # the unknowns: nodes 1 … N (node 0 is Dirichlet)
        main = -2.0 * np.ones(cells)
        lower = np.ones(cells - 1)
        upper = np.ones(cells - 1)
        lower[-1] = 2.0  # the ghost node c_{N+1} = c_{N−1}: no flux at x = L
        self.Lap = sp.diags([lower, main, upper], [-1, 0, 1], format="csc") / self.h**2
        self.T = 2 * np.pi / OMEGA
        self.dt = self.T / steps
        self.I = sp.identity(cells, format="csc")
        self._lu = {}

    def boundary(self, t: float) -> float:
        return C0 * (1 + A * np.sin(OMEGA * t))

    def g(self, t: float) -> np.ndarray:
        out = np.zeros(self.n)
        out[0] = D * self.boundary(t) / self.h**2
        return out

    def R(self, c):
        return K_LIN * c if self.reaction == "linear" else Q_MONOD * c / (K_MONOD + c)

    def dR(self, c):
        return K_LIN * np.ones_like(c) if self.reaction == "linear" else Q_MONOD * K_MONOD / (K_MONOD + c) ** 2

    def step(self, c_n, c_prev, t_new, bdf1=False):
        """One step to t_new: (a0 c + a1 c_n + a2 c_prev) = D Lap c + g − R(c)."""
        dt = self.dt
        a0, a1, a2 = (1 / dt, -1 / dt, 0.0) if bdf1 else (1.5 / dt, -2 / dt, 0.5 / dt)
        rhs_hist = a1 * c_n + (a2 * c_prev if a2 else 0.0)
        g = self.g(t_new)
        c = c_n.copy()
        for _ in range(30):
            r = a0 * c + rhs_hist - D * (self.Lap @ c) - g + self.R(c)
            J = (a0 * self.I - D * self.Lap + sp.diags(self.dR(c))).tocsc()
            if self.reaction == "linear":
                key = (bdf1,)
                if key not in self._lu:
                    self._lu[key] = spla.splu(J)
                dc = -self._lu[key].solve(r)
            else:
                dc = -spla.spsolve(J, r)
            c = c + dc
            if np.max(np.abs(dc)) <= 1e-14 * max(np.max(np.abs(c)), 1.0):
                break
        return c

    def period_two_level(self, X, t0=0.0):
        """The marched scheme's period map on both levels X = [c_{−1}, c_0] (BDF2 throughout)."""
        c_prev, c_n = X[: self.n], X[self.n:]
        for k in range(1, self.steps + 1):
            c_prev, c_n = c_n, self.step(c_n, c_prev, t0 + k * self.dt)
        return np.concatenate([c_prev, c_n])

    def period_one_level(self, c, t0=0.0):
        """Another scheme: each period restarted from one level with a BDF1 step."""
        c_prev, c_n = c, self.step(c, None, t0 + self.dt, bdf1=True)
        for k in range(2, self.steps + 1):
            c_prev, c_n = c_n, self.step(c_n, c_prev, t0 + k * self.dt)
        return c_n

    def trajectory(self, X):
        """The states at the steps 0 … N of the period from X (the last is P(X)'s c_0)."""
        c_prev, c_n = X[: self.n], X[self.n:]
        out = [c_n]
        for k in range(1, self.steps + 1):
            c_prev, c_n = c_n, self.step(c_n, c_prev, k * self.dt)
            out.append(c_n)
        return np.array(out)

    def linearised_period(self, X, PX, V):
        """P'(X) V: the period of the linearised scheme along the trajectory from X."""
        n, dt = self.n, self.dt
        traj = self.trajectory(X)
        d_prev, d_n = V[:n], V[n:]
        for k in range(1, self.steps + 1):
            J = (1.5 / dt * self.I - D * self.Lap + sp.diags(self.dR(traj[k]))).tocsc()
            d_prev, d_n = d_n, spla.spsolve(J, 2 / dt * d_n - 0.5 / dt * d_prev)
        return np.concatenate([d_prev, d_n])

    def march(self, periods_max=2000, tol=1e-14):
        """From c ≡ c0 (BDF1 first step) until one period changes X by ≤ tol ‖X‖; returns X,
        the periods marched and the contraction per period measured at the end."""
        c_prev = np.full(self.n, C0)
        c_n = self.step(c_prev, None, self.dt, bdf1=True)
        for k in range(2, self.steps + 1):
            c_prev, c_n = c_n, self.step(c_n, c_prev, k * self.dt)
        X = np.concatenate([c_prev, c_n])
        diffs = []
        for m in range(1, periods_max):
            Xn = self.period_two_level(X)
            diffs.append(np.linalg.norm(Xn - X) / np.linalg.norm(Xn))
            X = Xn
            if diffs[-1] <= tol:
                break
        rho = diffs[-1] / diffs[-2] if diffs[-2] > 0 else 0.0
        return X, m + 1, rho, diffs

    # ---------------------------------------------------------------- exact periodic solutions
    def closed_form(self, x, t):
        mu = np.sqrt(K_LIN / D)
        lam = np.sqrt((K_LIN + 1j * OMEGA) / D)
        return (C0 * np.cosh(mu * (L - x)) / np.cosh(mu * L)
                + np.imag(A * C0 * np.exp(1j * OMEGA * t) * np.cosh(lam * (L - x)) / np.cosh(lam * L)))

    def semi_discrete(self, t):
        """The method of lines' periodic solution: steady part plus Im[e^{iωt} (iω + k − D Lap)^{-1} g1]."""
        g1 = np.zeros(self.n)
        g1[0] = D * C0 / self.h**2
        Aop = (K_LIN * self.I - D * self.Lap).tocsc()
        steady = spla.spsolve(Aop, g1)
        osc = spla.spsolve((Aop + 1j * OMEGA * self.I).tocsc(), A * g1.astype(complex))
        return steady + np.imag(np.exp(1j * OMEGA * t) * osc)


def _shoot(slab, **kw):
    X0 = np.full(2 * slab.n, C0)
    return solve_periodic(slab.period_two_level, X0, **kw)


def test_shooting_equals_the_marched_periodic_state_linear():
    slab = Slab(40, 32)
    Xm, periods, rho, _ = slab.march()
    tol = 1e-10
    r = _shoot(slab, tol=tol, raise_on_failure=True)
    # ‖X − X*‖ ≤ ‖(I − P')⁻¹‖ ‖F‖ ≈ ‖F‖ / (1 − ρ), ρ the slowest mode's contraction per period;
    # the marched state is periodic to 1e-14 / (1 − ρ) likewise
    bound = (tol + 1e-14) / (1 - rho)
    err = np.linalg.norm(r.x - Xm) / np.linalg.norm(Xm)
    assert r.converged and err <= bound, (err, bound, rho)
    assert 0.6 < rho < 0.8  # e^{-(k + π²D/4L²) T} = 0.70: the slowest mode sets the marching
    # an affine map: with the exact (linearised) product and the correction solved to the
    # tolerance, one Newton correction reaches it
    one = _shoot(slab, tol=tol, jvp=slab.linearised_period, forcing=1e-10, raise_on_failure=True)
    assert one.newton_iterations == 1
    # far fewer periods than marching to the same periodicity
    assert r.periods < periods


def test_shooting_with_the_linearised_period_matches_the_finite_difference():
    slab = Slab(40, 32)
    fd = _shoot(slab, tol=1e-10, raise_on_failure=True)
    lin = _shoot(slab, tol=1e-10, jvp=slab.linearised_period, raise_on_failure=True)
    assert lin.jvp == "linearised" and fd.jvp == "finite-difference"
    assert np.linalg.norm(lin.x - fd.x) <= 1e-9 * np.linalg.norm(fd.x) / (1 - 0.70)


def test_the_two_level_state_is_needed_a_one_level_restart_is_another_scheme():
    """Restarting each period with a BDF1 step has a fixed point of its own: it differs from the
    marched scheme's periodic state by the start-up's error, far above the solver tolerance."""
    slab = Slab(40, 32)
    Xm, _, rho, _ = slab.march()
    one = solve_periodic(slab.period_one_level, np.full(slab.n, C0), tol=1e-10, raise_on_failure=True)
    two = _shoot(slab, tol=1e-10, raise_on_failure=True)
    scale = np.linalg.norm(Xm[slab.n:])
    err_one = np.linalg.norm(one.x - Xm[slab.n:]) / scale
    err_two = np.linalg.norm(two.x[slab.n:] - Xm[slab.n:]) / scale
    assert err_two <= 2e-10 / (1 - rho)
    assert err_one > 1e3 * 2e-10 / (1 - rho), err_one


@pytest.mark.parametrize("what", ["time", "space"])
def test_the_periodic_state_converges_to_the_closed_form_at_second_order(what):
    """Time: the discrete periodic state against the semi-discrete one (same mesh), at every
    step of the period; space: the semi-discrete state against the closed form. BDF2 and
    central differences: order 2 (± 0.15)."""
    errors, sizes = [], []
    for level in range(3):
        if what == "time":
            slab = Slab(20, 16 * 2**level)
            r = _shoot(slab, tol=1e-12, raise_on_failure=True)
            traj = slab.trajectory(r.x)
            t = slab.dt * np.arange(slab.steps + 1)
            ref = np.array([slab.semi_discrete(tk) for tk in t])
            errors.append(np.max(np.abs(traj - ref)))
            sizes.append(slab.dt)
        else:
            slab = Slab(10 * 2**level, 8)
            t = np.linspace(0, slab.T, 9)
            errors.append(max(np.max(np.abs(slab.semi_discrete(tk) - slab.closed_form(slab.x, tk)))
                              for tk in t))
            sizes.append(slab.h)
    orders = np.log(np.array(errors[:-1]) / errors[1:]) / np.log(np.array(sizes[:-1]) / sizes[1:])
    assert np.all(np.abs(orders - 2) <= 0.15), (what, errors, orders)


def test_the_full_discretisation_converges_to_the_closed_form():
    """h and Δt halved together: the shot periodic state approaches c_p at order 2."""
    errors = []
    for level in range(3):
        slab = Slab(10 * 2**level, 16 * 2**level)
        r = _shoot(slab, tol=1e-12, raise_on_failure=True)
        traj = slab.trajectory(r.x)
        t = slab.dt * np.arange(slab.steps + 1)
        errors.append(max(np.max(np.abs(traj[k] - slab.closed_form(slab.x, tk))) for k, tk in enumerate(t)))
    orders = np.log2(np.array(errors[:-1]) / errors[1:])
    assert np.all(np.abs(orders - 2) <= 0.15), (errors, orders)


@pytest.mark.parametrize("jvp", ["finite-difference", "linearised"])
def test_monod_shooting_equals_marching_to_periodic(jvp):
    slab = Slab(40, 32, reaction="monod")
    Xm, periods, rho, _ = slab.march()
    tol = 1e-10
    r = _shoot(slab, tol=tol, raise_on_failure=True,
               jvp=slab.linearised_period if jvp == "linearised" else None, fd_eps=1e-7)
    err = np.linalg.norm(r.x - Xm) / np.linalg.norm(Xm)
    assert err <= (tol + 1e-14) / (1 - rho), (err, rho)
    assert r.newton_iterations >= 2  # nonlinear: more than one correction
    assert r.residual_history[-1] <= tol and r.residual_history[0] > 1e3 * tol


def test_no_silent_failure():
    slab = Slab(20, 16, reaction="monod")
    with pytest.raises(PeriodicNotConverged) as exc:
        _shoot(slab, tol=1e-12, maxit=1, raise_on_failure=True)
    assert exc.value.result.converged is False and "Newton iterations" in str(exc.value)
    r = _shoot(slab, tol=1e-12, max_products=2)
    assert r.converged is False and "products" in r.reason


def test_the_averaged_generator_preconditioner_clusters_the_spectrum(monkeypatch):
    """Time-invariant linear slab relaxing over ≈ 280 periods: I − P' reaches down to
    1 − e^{−T/τ₁}, while (I − P') M_P⁻¹ has its eigenvalues in the disk |λ − 1| ≤ 0.3 (theory:
    (1 − e^{−x})(1 + 1/x) ∈ [1, 1.3] for an exact period map; measured radius 0.25, condition
    number 1462 → 5.7); the preconditioned shooting needs fewer products and reaches the same
    state."""
    import test_periodic as tp
    from streamer.solvers.periodic import averaged_generator_preconditioner

    monkeypatch.setattr(tp, "D", 1e-3)
    monkeypatch.setattr(tp, "K_LIN", 1e-3)
    slab = tp.Slab(20, 16)
    n = slab.n
    L = (-tp.D * slab.Lap + tp.K_LIN * slab.I).tocsc()
    lu = spla.splu(L)
    pre = averaged_generator_preconditioner(lu.solve, lambda v: v, slab.T, levels=2)
    X = np.zeros(2 * n)
    zero_bc = lambda t: 0.0  # noqa: E731  the homogeneous problem: P' itself
    monkeypatch.setattr(slab, "boundary", zero_bc)
    E = np.eye(2 * n)
    Pp = np.column_stack([slab.period_two_level(E[:, i]) for i in range(2 * n)])
    A = np.eye(2 * n) - Pp
    AM = np.column_stack([A @ pre(X, E[:, i]) for i in range(2 * n)])
    ev, evp = np.linalg.eigvals(A), np.linalg.eigvals(AM)
    rate = tp.K_LIN + np.pi**2 * tp.D / (4 * tp.L**2)
    assert np.min(np.abs(ev)) == pytest.approx(1 - np.exp(-rate * slab.T), rel=0.05)
    # the mean (smooth) modes map into [1, 1.3]: a disk |λ − 1| ≤ 0.3; the two levels' coupling
    # turns some into complex pairs, inside the same disk
    assert np.max(np.abs(evp - 1)) <= 0.3, evp
    monkeypatch.undo()
    monkeypatch.setattr(tp, "D", 1e-3)
    monkeypatch.setattr(tp, "K_LIN", 1e-3)
    slab = tp.Slab(20, 16)
    plain = tp._shoot(slab, tol=1e-10, raise_on_failure=True)
    prec = tp._shoot(slab, tol=1e-10, preconditioner=pre, raise_on_failure=True)
    assert prec.krylov_products < plain.krylov_products
    assert np.linalg.norm(prec.x - plain.x) <= 1e-10 / (1 - np.exp(-rate * slab.T)) * np.linalg.norm(plain.x)
