"""Stage 4b: the replay's periodic substrate state by shooting (``numerics.replay.periodic``).

A replayed FSI cycle drives the transport with period T; from the static start the substrate
relaxes to a state that repeats every period (the paper's "≈ 1 s", ≈ 200 tip periods). With
``periodic = "shooting"`` that state is solved for directly by Newton–Krylov on the period map
(:func:`streamer.solvers.periodic.solve_periodic`) instead of marching to it:

* the unknown is *both* BDF2 levels at phase 0, X = (c_{−1}, c_0) — the period's last phase and
  its first — so that the fixed point X = P(X) is exactly the periodic state of the marched
  replay (a period restarted from one level with a BDF1 step is another scheme, whose fixed
  point differs by its start-up error; see :mod:`streamer.solvers.periodic`);
* P(X) is one period of the replay itself: the n phases stepped with BDF2 on the phases' kept
  problems and factorisations (the same cache keys and per-phase Newton solvers as the marched
  replay, so the map is the marched scheme's, step for step);
* each Krylov product P'(X) V (``numerics.replay.periodic_jvp``) is the finite difference of P
  (``"finite-difference"``, the default: one period of the full transport,
  h = √(transport tol) relative, the balance of the difference's truncation error against the
  steps' solver tolerance) or one period of the *linearised* transport. A step is linear in its
  history and nonlinear only through the uptake (shock capturing, whose lagged viscosity is
  nonlinear in the previous level, is refused), so its linearisation along the trajectory c*_i
  from X is

      J_i δc_i = −H_i(δc_{i−1}, δc_{i−2}),   J_i = ∂r_i/∂c at c*_i,

  H_i the step's history part (convective form: M_i (a1 δc_{i−1} + a2 δc_{i−2}), M_i the mass
  with its SUPG part; conservative form: a1 M^g_{i−1} δc_{i−1} + a2 M^g_{i−2} δc_{i−2} plus the
  SUPG mass's share, M^g_k the Galerkin mass on phase k's configuration), zero on the Dirichlet
  nodes (tested against the finite difference of P: first order in h, both forms).
  ``"linearised"`` assembles and factorises the exact J_i at c*_i once per Newton iterate (n
  more factorisations per iteration, kept beside the phases' own: the memory of the phases'
  factorisations doubles); ``"chord"`` solves with the factorisation each phase's Newton solver
  keeps (J_i at an earlier iterate): a product is n sparse products and back-substitutions
  and needs no factorisation, but the stale J_i slow Newton. Measured (coarse test case,
  22 phases, 6921 unknowns, preconditioned): convective form — all three 3 Newton iterations,
  22–24 products; conservative form — finite difference and linearised 4 iterations / 30
  products, chord 14 / 70 (linear convergence, factor 0.5). Quick preset (26 phases, 29 079
  unknowns, convective): all three 3 iterations / 18 products, 18–24 s under shared load. The
  finite difference is the default: as fast, exact to O(h) whatever the step's form, and no
  memory beyond the march's;
* GMRES is preconditioned (``numerics.replay.periodic_precondition``) with the period-averaged
  generator I + (T L̄)⁻¹ M̄ (:func:`~streamer.solvers.periodic.averaged_generator_preconditioner`;
  L̄, M̄ the phases' steady Jacobians and time-derivative operators averaged over the period,
  one factorisation per Newton iterate): it maps every relaxation mode's 1 − e^{−T/τ} into
  [1, 1.3], so the number of products no longer grows with τ/T;
* Newton starts from the static field on both levels and stops at
  ‖X − P(X)‖₂ / ‖X‖₂ ≤ ``numerics.replay.periodic_tol``.

The run then marches the last :data:`FINAL_PERIODS` periods (and the part of a period after the
last whole one) before ``numerics.time.end`` from the periodic state, writing series.csv and
surface.npz as usual: Sh̄, Sh̄_tail and the local Sh(s) of the last period come from the
periodic state. The series holds the static row (t = 0) and then those periods. Shooting that
does not converge is a failed run (:class:`~streamer.solvers.stepping.StepFailure`, named in
summary.json), never a marched fallback.

Either method's summary (``results.replay.periodic``) holds: the method; for shooting its Newton
iterations, Krylov products, periods run and wall time, the periodicity residual reached; for
marching the state's periodicity residual ‖c(kT) − c((k−1)T)‖/‖c(kT)‖ at every whole period and
the relaxation time τ fitted to its decay (∝ e^{−kT/τ}); for both the means of Sh̄, Sh̄_tail and
Sh̄_head over the last period (the mean of its n phase samples: the periodic trapezoid rule) and
the change of those means from the period before (the series' own periodicity error).
"""

from __future__ import annotations

import math
import time

import numpy as np
import scipy.sparse as sp

from .scene import SceneError
from .solvers.newton import NewtonSolver
from .solvers.periodic import averaged_generator_preconditioner, solve_periodic
from .solvers.stepping import State, StepFailure

__all__ = ["FINAL_PERIODS", "period_map", "shoot", "observe_phase", "periodic_summary", "relaxation_time",
           "slowest_modes", "LinearisedPeriod"]

#: periods marched from the periodic state before the end (two: a limit cycle is recognised in
#: the series, whose last two periods must agree)
FINAL_PERIODS = 2


def _method(model) -> str:
    return model.scene.numerics.replay.get("periodic", "march")


def period_map(model, start_step: int, state: State | None = None):
    """P: one period of the replay from phase 0 at step ``start_step``, on the two BDF2 levels
    X = (c_{−1}, c_0) (module docstring). Returns (P, traj, last, calls): ``traj`` the last
    evaluation's trajectory [c_{−1}, c_0, …, c_n], ``last`` its input X, end state and problem,
    ``calls`` the evaluations so far ([count]). ``state``: kept in a failure's report."""
    cyc, tr, n = model.cycle, model.transport, model.cycle.phases
    dt, scheme, nc = cyc.dt, model.scene.numerics.transport_time_scheme, tr.ndofs
    disp = [model.displacement_of(cyc.states[j]) for j in range(n)]
    vel = [model.velocity_of(cyc.states[j]) for j in range(n)]
    t_a = start_step * dt
    last: dict = {}
    traj: list = []
    calls = [0]

    def period(X):
        calls[0] += 1
        c_prev, c_now = X[:nc], X[nc:]
        sub = State(t_a, tr.join(c_now, disp[0]), dt, start_step, (t_a - dt, tr.join(c_prev, disp[n - 1])))
        pr = None
        traj[:] = [c_prev, c_now]
        for i in range(1, n + 1):
            j = i % n
            key = j if model.cache else None
            newton = (model._newtons.setdefault(j, NewtonSolver(tr.solver, tol=tr.tol, maxit=20))
                      if model.cache else None)
            try:
                sub, pr, _ = tr.step(sub, dt, disp[j], vel[j], scheme, cache_key=key, newton=newton)
            except RuntimeError as exc:
                raise StepFailure(f"shooting for the periodic state: {exc}", state,
                                  {"t": sub.t + dt, "transport": str(exc)})
            traj.append(tr.split(sub.x)[0])
        last.update(X=X, sub=sub, pr=pr)
        return np.concatenate([tr.split(sub.previous[1])[0], tr.split(sub.x)[0]])

    return period, traj, last, calls


def shoot(model, state: State, **options) -> State:
    """The periodic state at phase 0, FINAL_PERIODS whole periods (and the end's part of one)
    before ``numerics.time.end``; returns the replay's state there (see the module docstring).
    ``options``: passed to :func:`~streamer.solvers.periodic.solve_periodic` (studies of its
    settings: forcing, restart, ...)."""
    cyc, tr, n = model.cycle, model.transport, model.cycle.phases
    sc = model.scene
    if sc.numerics.shock_capturing:
        raise SceneError("numerics.replay.periodic = 'shooting' is not allowed with "
                         "numerics.shock_capturing = true: the lagged crosswind viscosity makes a "
                         "step depend on a third level; expected shock_capturing = false or "
                         "periodic = 'march'")
    dt, t_end = cyc.dt, sc.numerics.t_end
    steps_total = int(math.ceil(t_end / dt - 1e-9))
    whole = steps_total // n
    K = n * (whole - FINAL_PERIODS)
    if K < n:
        raise SceneError(f"numerics.replay.periodic = 'shooting' needs numerics.time.end >= "
                         f"{FINAL_PERIODS + 1} periods ({(FINAL_PERIODS + 1) * cyc.period:.4g} s): "
                         f"it marches the last {FINAL_PERIODS} from the periodic state")
    scheme = sc.numerics.transport_time_scheme
    tol = float(sc.numerics.replay.get("periodic_tol", 1e-8))
    jvp_kind = str(sc.numerics.replay.get("periodic_jvp", "finite-difference"))
    if jvp_kind in ("linearised", "chord") and not model.cache:
        raise SceneError(f"numerics.replay.periodic_jvp = {jvp_kind!r} needs numerics.replay.cache "
                         "= true (the linearised period runs on the phases' kept problems); "
                         "expected cache = true or periodic_jvp = 'finite-difference'")
    period, traj, last, calls = period_map(model, K - n, state)

    c_static = tr.split(state.aux["transport"].x)[0]
    t0 = time.perf_counter()
    ops = (LinearisedPeriod(tr, n, dt, scheme, traj, model._newtons if jvp_kind == "chord" else None)
           if model.cache else None)
    lin = ops if jvp_kind in ("linearised", "chord") else None
    precondition = bool(options.pop("precondition", sc.numerics.replay.get("periodic_precondition", True)))
    if precondition and ops is None:
        raise SceneError("numerics.replay.periodic_precondition = true needs numerics.replay.cache = "
                         "true (the preconditioner averages the phases' kept problems)")

    def ensure_trajectory(x):  # the trajectory from x (the averaged operators are taken on it)
        if last.get("X") is None or not np.array_equal(last["X"], x):
            period(x)

    pre = ops.preconditioner(cyc.period, ensure_trajectory) if precondition else None

    def jvp(x, px, v):
        if last.get("X") is None or not np.array_equal(last["X"], x):
            period(x)  # (the solver evaluates P at x before its products there)
        return lin(x, v)

    res = solve_periodic(period, np.concatenate([c_static, c_static]), tol=tol,
                         jvp=jvp if lin is not None else None, preconditioner=pre,
                         **({"fd_eps": math.sqrt(tr.tol), "max_products": 400,
                             "restart": 400} | options))
    rec = res.record()
    rec["preconditioner"] = "averaged generator" if pre is not None else None
    # every period of the full transport run, the finite-difference products' included
    rec["period_calls"] = calls[0]
    if ops is not None:
        rec["linearised"] = dict(ops.stats)
    rec.update(method="shooting", jvp=jvp_kind, tol=tol, fd_eps=math.sqrt(tr.tol), start_period=K // n,
               final_periods=FINAL_PERIODS, state="both BDF2 levels at phase 0",
               wall_s=time.perf_counter() - t0)
    model.periodic = rec
    if not res.converged:
        raise StepFailure(f"shooting for the periodic state did not converge: {res.reason}", state,
                          {"shooting": rec})
    if last.get("X") is None or not np.array_equal(last["X"], res.x):
        period(res.x)  # the state one period on from the solution (normally the last evaluated)
    sub = last["sub"]
    sub.t, sub.step = K * dt, K
    # the store the next steps' balance differentiates: the periodic state's two levels
    model._storage = [((K - 1) * dt, float(tr.galerkin_mass_times(sub.previous[1]).sum())),
                      (K * dt, float(tr.galerkin_mass_times(sub.x).sum()))]
    model._problem_now = last["pr"]
    out = State(sub.t, cyc.states[0].copy(), dt, K, ((K - 1) * dt, cyc.states[-1].copy()))
    out.aux = {"transport": sub}
    out.info = {"phase": 0}
    return out


class LinearisedPeriod:
    """P'(X) V along the trajectory ``traj`` = [c*_{−1}, c*_0, …, c*_n] of the last period
    evaluated (module docstring); the phases' Jacobians factorised once per trajectory."""

    def __init__(self, tr, n: int, dt: float, scheme: str, traj: list, kept: dict | None = None):
        from .linalg import Factorizer

        self.tr, self.n, self.dt, self.traj = tr, n, dt, traj
        #: the phases' Newton solvers, whose factorisations a "chord" product reuses
        self.kept = kept
        if scheme == "bdf1":
            self.a = (1.0 / dt, -1.0 / dt, 0.0)
        else:  # equal steps: ω = 1
            self.a = (1.5 / dt, -2.0 / dt, 0.5 / dt)
        self.cons = tr.form == "conservative"
        self._factorizers = [Factorizer(tr.solver) for _ in range(n)]
        self._solves: list | None = None
        self._at = None
        self._ops: dict = {}
        self.stats = {"factorizations": 0, "factorization_s": 0.0, "products": 0, "product_s": 0.0}

    def _operators(self, j: int) -> dict:
        """Phase j's kept problem: its matrices (fixed with the phase)."""
        if j not in self._ops:
            pr, _, E, _ = self.tr._cache[j]
            ops = {"pr": pr, "free": pr.free}
            if self.cons:
                ops["Mg"] = pr.M.tocsr()
                ops["Ms"] = None if pr.M_supg is None else pr.M_supg.tocsr()
                ops["E"] = E
            else:
                ops["M"] = pr.mass_matrix()
            self._ops[j] = ops
        return self._ops[j]

    def _factorise(self) -> None:
        a0 = self.a[0]
        t0 = time.perf_counter()
        self._solves = []
        for i in range(1, self.n + 1):
            j = i % self.n
            kept = None if self.kept is None or j not in self.kept else self.kept[j]._solve
            if kept is not None:  # the phase's own (chord) factorisation, as its steps use it
                self._solves.append(kept)
                self.stats["kept"] = self.stats.get("kept", 0) + 1
                continue
            ops = self._operators(j)
            pr, free = ops["pr"], ops["free"]
            with pr.shock_capturing_off():
                R = pr.jacobian(self.traj[i + 1], None, None, dcdt_dc=a0)
            if self.cons:
                J = a0 * ops["Mg"] + ops["E"] + R + (0 if ops["Ms"] is None else a0 * ops["Ms"])
            else:
                J = a0 * ops["M"] + R
            J = sp.csr_matrix(J)[free][:, free]
            self._solves.append(self._factorizers[j](J))
            self.stats["factorizations"] += 1
        self.stats["factorization_s"] += time.perf_counter() - t0

    def preconditioner(self, period: float, ensure_trajectory=None):
        """The averaged-generator preconditioner (:func:`~streamer.solvers.periodic.
        averaged_generator_preconditioner`): L̄ and M̄ the phases' steady Jacobians (at the
        trajectory) and time-derivative operators averaged over the period, L̄ factorised once
        per Newton iterate."""
        from .linalg import Factorizer

        fac = Factorizer(self.tr.solver)
        state: dict = {}

        def build(x):
            a0 = self.a[0]
            Lsum = Msum = None
            for i in range(1, self.n + 1):
                j = i % self.n
                ops = self._operators(j)
                pr = ops["pr"]
                with pr.shock_capturing_off():
                    R = pr.jacobian(self.traj[i + 1], None, None, dcdt_dc=a0)
                Mt = (ops["Mg"] + (0 if ops["Ms"] is None else ops["Ms"])) if self.cons else ops["M"]
                L = (R + ops["E"]) if self.cons else R
                Lsum = L if Lsum is None else Lsum + L
                Msum = Mt if Msum is None else Msum + Mt
            free = self._operators(0)["free"]
            state.update(at=x.copy(), M=sp.csr_matrix(Msum / self.n), free=free,
                         solve=fac(sp.csr_matrix(Lsum / self.n)[free][:, free]))

        def solve_L(b):
            y = np.zeros_like(b)
            y[state["free"]] = state["solve"](b[state["free"]])
            return y

        inner = averaged_generator_preconditioner(solve_L, lambda v: state["M"] @ v, period, levels=2)

        def apply(x, v):
            if state.get("at") is None or not np.array_equal(state["at"], x):
                t0 = time.perf_counter()
                if ensure_trajectory is not None:
                    ensure_trajectory(x)
                build(x)
                self.stats["preconditioner_s"] = self.stats.get("preconditioner_s", 0.0) + time.perf_counter() - t0
            return inner(x, v)

        return apply

    def __call__(self, x: np.ndarray, v: np.ndarray) -> np.ndarray:
        if self._at is None or not np.array_equal(self._at, x):
            self._factorise()
            self._at = x.copy()
        t0 = time.perf_counter()
        nc, (_, a1, a2) = self.tr.ndofs, self.a
        d = [v[:nc], v[nc:]]  # δc_{−1}, δc_0
        for i in range(1, self.n + 1):
            j = i % self.n
            ops = self._operators(j)
            free = ops["free"]
            dn, dp = d[-1], d[-2]
            hist = a1 * dn + (a2 * dp if a2 else 0.0)
            if self.cons:
                Mg_n = self._operators((i - 1) % self.n)["Mg"]
                H = a1 * (Mg_n @ dn)
                if a2:
                    H = H + a2 * (self._operators((i - 2) % self.n)["Mg"] @ dp)
                if ops["Ms"] is not None:
                    H = H + ops["Ms"] @ hist
            else:
                H = ops["M"] @ hist
            dc = np.zeros(nc)
            dc[free] = -self._solves[i - 1](H[free])
            d.append(dc)
        self.stats["products"] += 1
        self.stats["product_s"] += time.perf_counter() - t0
        return np.concatenate([d[-2], d[-1]])


def observe_phase(model, sub: State, phase: int) -> None:
    """Marching: the state's periodicity residual at every whole period (phase 0)."""
    if phase != 0:
        return
    rec = model.periodic
    c = model.transport.split(sub.x)[0].copy()
    prev = rec.pop("_c", None)
    rec["_c"] = c
    if prev is not None:
        rec.setdefault("state_residual_history", []).append(
            float(np.linalg.norm(c - prev) / max(np.linalg.norm(c), 1e-300)))


def relaxation_time(residuals, period: float, floor: float = 1e-7) -> dict:
    """τ from r_k ∝ e^{−kT/τ}: a least-squares line through log r_k over the second half of the
    periods whose residual is above ``floor`` (the steps' solver noise); NaN with < 4 points."""
    r = np.asarray(residuals, dtype=float)
    k = np.arange(1, r.size + 1)
    keep = np.isfinite(r) & (r > floor)
    k, r = k[keep], r[keep]
    if r.size < 8:
        return {"tau_s": math.nan, "periods_fitted": int(r.size)}
    k, r = k[r.size // 2:], r[r.size // 2:]
    slope, icpt = np.polyfit(k, np.log(r), 1)
    fit = icpt + slope * k
    return {"tau_s": float(-period / slope) if slope < 0 else math.inf,
            "contraction_per_period": float(math.exp(slope)), "periods_fitted": int(r.size),
            "fit_rms_log": float(np.sqrt(np.mean((np.log(r) - fit) ** 2)))}


def periodic_summary(model, series: list[dict]) -> dict:
    """``results.replay.periodic`` (module docstring)."""
    rec = {k: v for k, v in model.periodic.items() if not k.startswith("_")}
    rec.setdefault("method", _method(model))
    n, T = model.cycle.phases, model.cycle.period
    if rec["method"] == "march":
        hist = rec.get("state_residual_history", [])
        rec["periods_marched"] = len(hist)
        rec["state_residual"] = hist[-1] if hist else None
        rec["relaxation"] = relaxation_time(hist, T, floor=1e3 * model.transport.tol)
    rows = [r for r in series if r.get("t", 0.0) > 0.0]
    for key in ("Sh_mean", "Sh_tail", "Sh_head"):
        if len(rows) < n or key not in rows[-1]:
            continue
        y = np.array([r[key] for r in rows], dtype=float)
        rec[f"{key}_last_period"] = float(np.mean(y[-n:]))
        if y.size >= 2 * n:
            rec[f"{key}_period_change"] = float(abs(np.mean(y[-n:]) - np.mean(y[-2 * n:-n]))
                                                / abs(np.mean(y[-n:])))
            rec[f"{key}_periodicity"] = float(np.max(np.abs(y[-n:] - y[-2 * n:-n])) / abs(np.mean(y[-n:])))
    return rec


def slowest_modes(model, state: State, k: int = 4, tol: float = 1e-6) -> list[dict]:
    """The k slowest relaxation modes of the replayed transport about its periodic state: the
    eigenvalues μ of largest modulus of the linearised period map P' (ARPACK on the
    ``"linearised"`` product, exact Jacobians along the periodic trajectory), each with its
    relaxation time τ = −T / ln|μ|, the fraction of the mode (‖·‖² of its new level) in the
    biofilm and its centroid on the reference mesh [m]. ``state``: the replay's state at phase 0
    of the periodic state (what :func:`shoot` returns). What sets the march's relaxation
    (the paper's "≈ 1 s") is μ₁."""
    import scipy.sparse.linalg as spla

    cyc, tr, n = model.cycle, model.transport, model.cycle.phases
    dt, scheme = cyc.dt, model.scene.numerics.transport_time_scheme
    sub = state.aux["transport"]
    nc = tr.ndofs
    X = np.concatenate([tr.split(sub.previous[1])[0], tr.split(sub.x)[0]])
    traj = [X[:nc], X[nc:]]
    s = State(0.0, tr.join(X[nc:], model.displacement_of(cyc.states[0])), dt, 5,
              (-dt, tr.join(X[:nc], model.displacement_of(cyc.states[-1]))))
    for i in range(1, n + 1):
        j = i % n
        x = cyc.states[j]
        s, _, _ = tr.step(s, dt, model.displacement_of(x), model.velocity_of(x), scheme,
                          cache_key=j, newton=model._newtons.get(j))
        traj.append(tr.split(s.x)[0])
    lin = LinearisedPeriod(tr, n, dt, scheme, traj)
    count = [0]

    def mv(v):
        count[0] += 1
        return lin(X, np.ravel(v))

    t0 = time.perf_counter()
    vals, vecs = spla.eigs(spla.LinearOperator((2 * nc, 2 * nc), matvec=mv, dtype=float), k=k,
                           which="LM", tol=tol)
    wall = time.perf_counter() - t0
    bio = np.unique(tr.reference.basis.element_dofs[:, model.biofilm])
    X0 = tr.reference.basis.doflocs
    out = []
    for i in np.argsort(-np.abs(vals)):
        v = np.abs(vecs[nc:, i]) ** 2
        w = v / v.sum()
        out.append({"mu_real": float(vals[i].real), "mu_imag": float(vals[i].imag),
                    "tau_s": float(-cyc.period / np.log(abs(vals[i]))),
                    "biofilm_fraction": float(w[bio].sum()),
                    "centroid_m": [float(np.sum(w * X0[0])), float(np.sum(w * X0[1]))],
                    "products": count[0], "wall_s": wall})
    return out
