"""Lesson 5: mass transfer to a moving body — why motion thins the concentration boundary layer.

A prescribed-motion analogue of the flapping streamer, small enough to run in seconds, on the
project's own moving-mesh transport (``streamer.physics.ale_transport.ALETransport``):

* a circular cylinder (diameter d = 1) whose surface is a perfect sink (c = 0) in a uniform
  stream U = 1 carrying c = 1, at Péclet number Pe = U d / D = 400, P2 on a graded O-grid;
* the liquid's velocity is the *potential* (slip) flow past the cylinder at its current position
  (uniform stream + the dipole of a cylinder moving with velocity V): the idealisation that makes
  the layer's physics that of a renewed surface (penetration theory, Sh ∝ Pe^½), with an exact
  thin-layer answer for the body at rest (Boussinesq: Sh̄ = 4√2/π^{3/2} √Pe);
* the cylinder oscillates across the stream, y_c(t) = A sin(2πft); the mesh moves rigidly with it
  out to r = 1.5 d and relaxes to rest at r = 5 d (the box, r = 8 d, stays put).

It measures:

1. the static Sherwood number on three O-grids and the local Sh(θ) against the Boussinesq
   thin-layer theory, and Sh̄ against Pe (the exponent ½ of a slip surface);
2. the time-averaged Sh̄ of the oscillating cylinder against its amplitude (the velocity ratio
   κ = 2πfA/U) beside the quasi-steady prediction Sh̄₀ (|U_rel|/U)^½, the doubling of Sh̄(t)'s
   frequency, where in the stroke it peaks, and two other frequencies at the same κ;
3. (the exercise) the same stroke along the stream instead of across it.

The motion is exactly periodic, so every run keeps each phase's assembled problem and
factorisation after its first period (the replay of lesson 6, whose script checks it against the
direct run: the same Sh̄(t) to round-off); the periods after the first cost back-substitutions.
The ALE transport, its conservation law, the wall velocity, the time step and the replay itself
are lesson 6's (``lesson6_ale.py``, which imports this file's cylinder).

Run:   python lessons/scripts/lesson5_moving.py [--quick] [--out DIR]
Writes DIR/lesson5_static.png, DIR/lesson5_moving.png, DIR/lesson5_moving.txt (every number the
lesson quotes) and, not with --quick, the exercise's answer DIR/lesson5_exercise.txt. ``--quick``
(the tests): the coarse mesh only, one amplitude, no Pe or frequency study, no exercise. Ends with
checks (assertions): the static Sh̄ and Sh(θ) against thin-layer theory, Sh̄ ∝ Pe^½, Sh̄(t)
periodic at twice the motion's frequency, the enhancement positive and growing with the amplitude.
"""

from __future__ import annotations

import argparse
import math
import os
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.tri import Triangulation  # noqa: E402
from skfem import MeshTri  # noqa: E402

from streamer.diagnostics import boundary_flux, boundary_nodal_flux, local_flux_density  # noqa: E402
from streamer.physics.ale_transport import ALETransport  # noqa: E402
from streamer.scene import load_scene  # noqa: E402
from streamer.solvers.newton import NewtonSolver  # noqa: E402

lines: list[str] = []


def say(text: str = "") -> None:
    print(text, flush=True)
    lines.append(text)


def clock() -> str:
    """Wall and CPU time since the script started (CPU: this process, all threads)."""
    return f"{time.perf_counter() - T_START:.0f} s wall, {time.process_time() - C_START:.0f} s CPU"


T_START, C_START = time.perf_counter(), time.process_time()

# nondimensional: d = 1, U = 1, c0 = 1; D = 1/Pe
A_R = 0.5  # cylinder radius
R_RIGID, R_FREE, R_BOX = 1.5, 5.0, 8.0  # the mesh moves rigidly inside r = 1.5, is at rest beyond 5
PE = 400.0
F0 = 0.2  # the motion's frequency f d / U
TOL = 1e-10  # Newton's tolerance (relative step)
MESHES = {"coarse": (64, 20), "fine": (96, 30), "finer": (128, 40)}  # (cells around, cells across)
STEPS = 20  # time steps per period
PERIODS = 3  # simulated periods (the last one is averaged)
A_REF = 0.5  # the reference amplitude A/d
BOUSSINESQ = 4 * math.sqrt(2) / math.pi**1.5  # Sh̄ = 1.0157 √Pe, thin layer on a slip cylinder


def o_grid(n_around: int, n_across: int, first: float = 0.005):
    """Annulus a ≤ r ≤ R_BOX around the cylinder: n_around cells in θ, n_across in r, graded
    geometrically from a first cell of ``first`` (so the layer, ~d/20 thick, gets ~5 cells).
    Boundaries: "surface" (r = a) and "inlet" (r = R_BOX, x < 0: the upstream half)."""
    lo, hi = 1.0 + 1e-9, 2.0
    for _ in range(200):  # growth ratio q: first (q^n − 1)/(q − 1) = R_BOX − a
        q = 0.5 * (lo + hi)
        lo, hi = (lo, q) if first * (q**n_across - 1) / (q - 1) > R_BOX - A_R else (q, hi)
    r = A_R + np.concatenate([[0.0], np.cumsum(first * q ** np.arange(n_across))])
    r[-1] = R_BOX
    th = 2 * np.pi * np.arange(n_around) / n_around
    p = np.array([np.outer(r, np.cos(th)).ravel(), np.outer(r, np.sin(th)).ravel()])
    i, j = np.meshgrid(np.arange(n_across), np.arange(n_around), indexing="ij")
    a0, a1 = i * n_around + j, i * n_around + (j + 1) % n_around
    b0, b1 = a0 + n_around, a1 + n_around
    t = np.hstack([np.array([a0, a1, b1]).reshape(3, -1), np.array([a0, b1, b0]).reshape(3, -1)])
    mesh = MeshTri(p, t)
    return mesh.with_boundaries({
        "surface": lambda x: np.hypot(x[0], x[1]) < A_R + 1e-9,
        "inlet": lambda x: (np.hypot(x[0], x[1]) > R_BOX - 1e-6) & (x[0] < 0)})


class Motion:
    """y_c(t) = A sin(2π f t), V = dy_c/dt; the mesh displacement s(r) y_c e_y with s = 1 for
    r ≤ R_RIGID, 0 for r ≥ R_FREE, a smooth (C¹) blend between."""

    def __init__(self, amplitude: float, frequency: float = F0, axis: int = 1):
        self.A, self.f, self.axis = amplitude, frequency, axis  # axis 1: across, 0: along the stream
        self.w = 2 * math.pi * frequency

    def yc(self, t):
        return self.A * math.sin(self.w * t)

    def V(self, t):
        return self.A * self.w * math.cos(self.w * t)

    def V_h(self, t, dt, first=False):
        """The body's velocity as the mesh sees it: the BDF2 derivative of y_c (BDF1 on the first
        step), the same weights as the transport's mesh velocity. The liquid's velocity at the wall
        must be this one (the kinematic condition, discretely), not the exact V: their O(Δt²)
        difference would be a flow *through* the moving wall."""
        if first:
            return (self.yc(t) - self.yc(t - dt)) / dt
        return (3 * self.yc(t) - 4 * self.yc(t - dt) + self.yc(t - 2 * dt)) / (2 * dt)

    @staticmethod
    def blend(nodes):
        s = np.clip((R_FREE - np.hypot(nodes[0], nodes[1])) / (R_FREE - R_RIGID), 0.0, 1.0)
        return s * s * (3 - 2 * s)

    def displacement(self, nodes, t):
        d = np.zeros_like(nodes)
        d[self.axis] = self.yc(t) * self.blend(nodes)
        return d

    def flow(self, t, V):
        """The potential flow past the cylinder displaced to y_c(t) (or x_c, axis 0) moving at V."""
        if self.axis == 1:
            return lambda x, t_, yc=self.yc(t), V=V: potential_flow(x, yc, V)
        return lambda x, t_, xc=self.yc(t), V=V: potential_flow(x, xc=xc, Vx=V)


def potential_flow(x, yc=0.0, V=0.0, U=1.0, xc=0.0, Vx=0.0):
    """Velocity of the potential flow past a cylinder of radius a centred at (xc, yc) moving with
    (Vx, V) in a stream (U, 0): the uniform stream past it at rest, plus the doublets that make
    u·n = (Vx, V)·n on its surface (the exact inviscid flow of a translating cylinder)."""
    X, Y = x[0] - xc, x[1] - yc
    r4 = (X * X + Y * Y) ** 2
    a2 = A_R * A_R
    sxy, dxy = a2 * 2 * X * Y / r4, a2 * (X * X - Y * Y) / r4
    u = U * (1 - dxy) + V * sxy + Vx * dxy
    v = -U * sxy - V * dxy + Vx * sxy
    return np.array([u, v])


def transport(mesh, pe=PE, inlet=1.0):
    return ALETransport(mesh, order=2, diffusivity=1.0 / pe, dirichlet={"surface": 0.0, "inlet": inlet},
                        tol=TOL, solver="scipy")


def sherwood(tr, pr, state, pe=PE):
    """Sh̄ = (flux into the sink) d / (D c0 π d), the flux from the unsteady residual."""
    c = tr.split(state.x)[0]
    dcdt = None if state.hist is None else state.hist["dcdt"]
    return -boundary_flux(pr, c, "surface", dcdt) * pe / math.pi


def local_sherwood(tr, pr, state, yc=0.0, pe=PE):
    """(θ, Sh(θ)) at the surface's vertices; θ from the front point (x < 0), over the top.

    The nodal fluxes are the consistent ones (the unsteady residual at the surface's DOFs); turned
    into a density they alternate between P2's vertex and mid-edge nodes, so they are tested with
    the P1 hat functions instead (a vertex's hat = its P2 function + half of each neighbouring
    edge's), divided by the hat's length on the surface. Σ over the surface is unchanged."""
    c = tr.split(state.x)[0]
    dcdt = None if state.hist is None else state.hist["dcdt"]
    dofs, q = boundary_nodal_flux(pr, c, "surface", dcdt)
    qf = np.zeros(pr.ndofs)
    qf[dofs] = q
    mesh = pr.mesh
    f = mesh.boundaries["surface"]
    v = mesh.facets[:, f]
    q_edge = qf[pr.basis.facet_dofs[0, f]]
    length = np.linalg.norm(mesh.p[:, v[1]] - mesh.p[:, v[0]], axis=0)
    q1, m1 = qf[: mesh.p.shape[1]].copy(), np.zeros(mesh.p.shape[1])
    for k in (0, 1):
        np.add.at(q1, v[k], 0.5 * q_edge)
        np.add.at(m1, v[k], 0.5 * length)
    verts = np.unique(v)
    xy = mesh.p[:, verts]
    th = np.arctan2(xy[1] - yc, -xy[0])  # 0 at the front, +π/2 on top
    o = np.argsort(th)
    return th[o], -(q1[verts] / m1[verts])[o] * pe


def static(tr, pe=PE):
    """The steady field: backward-Euler steps of 1, 10, …, 10⁴ convective times from c = 1 (the
    problem is linear; one huge step is ill-conditioned enough to stall Newton at 10⁻⁸). Returns
    (state without history, problem, relative change of Sh̄ over the last step)."""
    st = tr.initial_state(np.ones(tr.ndofs), dt=1.0)
    sh = []
    for dt in (1.0, 10.0, 100.0, 1e3, 1e4):
        st, pr, _ = tr.step(st, dt, np.zeros((2, tr.n_nodes)), lambda x, t: potential_flow(x), scheme="bdf1")
        sh.append(sherwood(tr, pr, st, pe))
    return tr.initial_state(tr.split(st.x)[0]), pr, abs(sh[-1] / sh[-2] - 1)


def run_moving(tr, motion: Motion, steps=STEPS, periods=PERIODS, start=None, replay=False, exact_v=False):
    """From the static field, ``periods`` periods of the motion with ``steps`` steps each.
    ``replay``: phase j = k mod steps keeps its problem and its Newton solver (with its
    factorisation) from the first period on (the first step, BDF1, is not kept).
    Returns a dict: t, sh (Sh̄(t)), yc, V, wall and cpu (wall and CPU time [s] per period), facs
    (factorisations per period), state and problem (the last step's)."""
    st = start
    dt = 1.0 / motion.f / steps
    newtons: dict[int, NewtonSolver] = {}
    rows, wall, cpu, facs = [], [], [], []
    n_fac = 0
    t_period, c_period = time.perf_counter(), time.process_time()
    for k in range(1, steps * periods + 1):
        t_new = k * dt
        d = motion.displacement(tr.nodes0, t_new)
        yc = motion.yc(t_new)
        V = motion.V(t_new) if exact_v else motion.V_h(t_new, dt, first=k == 1)
        key = newton = None
        if replay and k >= 2:
            key = k % steps
            newton = newtons.setdefault(key, NewtonSolver(tr.solver, tol=tr.tol, maxit=20))
        st, pr, info = tr.step(st, dt, d, motion.flow(t_new, V), cache_key=key, newton=newton)
        n_fac += info["factorizations"]
        rows.append((t_new, sherwood(tr, pr, st), yc, V))
        if k % steps == 0:
            wall.append(time.perf_counter() - t_period)
            cpu.append(time.process_time() - c_period)
            facs.append(n_fac)
            t_period, c_period, n_fac = time.perf_counter(), time.process_time(), 0
    tr.clear_cache()
    r = np.array(rows)
    return dict(t=r[:, 0], sh=r[:, 1], yc=r[:, 2], V=r[:, 3], wall=wall, cpu=cpu, facs=facs, state=st,
                problem=pr)


def harmonics(y, steps):
    """Amplitudes of the mean, the f and the 2f components over the last period."""
    z = np.fft.rfft(y[-steps:]) / steps
    return abs(z[0]), 2 * abs(z[1]), 2 * abs(z[2])


def peak_phase(t, y, motion):
    """The motion's phase [°] after mid-stroke (0: mid-stroke, ±90: an extreme) at which the
    sampled periodic y peaks, from a parabola through the largest sample and its neighbours."""
    k = int(np.argmax(y))
    ym, y0, yp = y[k - 1], y[k], y[(k + 1) % len(y)]
    shift = 0.5 * (ym - yp) / (ym - 2 * y0 + yp)  # in steps, |shift| ≤ 1/2
    tk = t[k] + shift * (t[1] - t[0])
    return (math.degrees(motion.w * tk) + 90.0) % 180.0 - 90.0


def quasi_steady(kappa, n=4096):
    """Mean over a period of (|U_rel|/U)^½ = (1 + κ² cos² ωt)^¼: Sh̄ ∝ √|U_rel| at every instant."""
    s = np.cos(2 * np.pi * np.arange(n) / n)
    return float(np.mean((1 + (kappa * s) ** 2) ** 0.25))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parents[1] / "figures")
    ap.add_argument("--quick", action="store_true", help="coarse mesh, one amplitude (also STREAMER_QUICK=1)")
    args = ap.parse_args()
    quick = args.quick or os.environ.get("STREAMER_QUICK") == "1"
    args.out.mkdir(parents=True, exist_ok=True)
    main_mesh = "coarse" if quick else "fine"

    # ======================================================================= 0. the scales
    sc = load_scene("standard")
    m = sc.materials
    d_h, u0 = sc.geometry.head_diameter, sc.boundaries.inlet_velocity
    Re = m.fluid_density * u0 * d_h / m.fluid_viscosity
    Sc = m.fluid_viscosity / (m.fluid_density * m.diffusivity)
    say(f"0. the paper's standard case (scene standard): d = {d_h * 1e6:.0f} µm, u0 = {u0:g} m/s, "
        f"Re = {Re:.0f}, Sc = {Sc:.0f}, Pe = Re Sc = {Re * Sc:.3g}; Sc^(-1/3) = {Sc ** (-1 / 3):.3f} "
        f"(δ_c/δ_u at a no-slip wall), Sc^(-1/2) = {Sc ** -0.5:.3f} (at a slip surface); "
        f"laminar boundary layer δ_u ~ d Re^(-1/2) = {d_h * Re ** -0.5 * 1e6:.0f} µm, "
        f"δ_c ~ δ_u Sc^(-1/3) = {d_h * Re ** -0.5 * Sc ** (-1 / 3) * 1e6:.1f} µm")

    # ======================================================================= 1. at rest
    say()
    say(f"1. the cylinder at rest, Pe = {PE:g} (potential flow, c = 0 on the surface)")
    meshes = {k: o_grid(*v) for k, v in MESHES.items() if k == main_mesh or not quick}
    tr_main = transport(meshes[main_mesh])
    static_sh = {}
    for name, mesh in meshes.items():
        tr = tr_main if name == main_mesh else transport(mesh)
        c0 = time.process_time()
        st0, pr0, settled = static(tr)
        static_sh[name] = sherwood(tr, pr0, st0)
        say(f"{name} O-grid {MESHES[name][0]} x {MESHES[name][1]} cells ({mesh.nelements} triangles, "
            f"{tr.ndofs} P2 unknowns): Sh̄0 = {static_sh[name]:.3f}; Boussinesq's thin layer "
            f"{BOUSSINESQ:.4f} √Pe = {BOUSSINESQ * math.sqrt(PE):.3f} "
            f"({static_sh[name] / (BOUSSINESQ * math.sqrt(PE)) - 1:+.2%}; steady to {settled:.0e}) "
            f"({time.process_time() - c0:.1f} s CPU)")
        if name == main_mesh:
            st_static, pr_static = st0, pr0
    Sh0 = static_sh[main_mesh]
    th_s, sh_s = local_sherwood(tr_main, pr_static, st_static)
    sh_theory = 2 * math.sqrt(PE / math.pi) * np.sqrt(1 + np.cos(th_s))
    front = np.abs(th_s) < np.pi / 2
    dev_front = float(np.max(np.abs(sh_s[front] / sh_theory[front] - 1)))
    # P2's own density (nodal fluxes through the boundary mass matrix), for comparison
    dofs_p2, j_p2 = local_flux_density(pr_static, tr_main.split(st_static.x)[0], "surface")
    xy_p2 = pr_static.basis.doflocs[:, dofs_p2]
    th_p2 = np.arctan2(xy_p2[1], -xy_p2[0])
    fr_p2 = np.abs(th_p2) < np.pi / 2
    sh_p2_theory = 2 * math.sqrt(PE / math.pi) * np.sqrt(1 + np.cos(th_p2[fr_p2]))
    dev_p2 = float(np.max(np.abs(-j_p2[fr_p2] * PE / sh_p2_theory - 1)))
    say(f"local Sh(θ) = 2 √(Pe/π) √(1 + cos θ) on the front half (|θ| < 90°): largest deviation "
        f"{dev_front:.1%} (P2's nodal fluxes tested with P1 hats; through P2's boundary mass matrix instead, "
        f"{dev_p2:.0%}, alternating between vertex and mid-edge nodes); front stagnation point "
        f"{np.interp(0.0, th_s, sh_s):.2f} (theory {2 * math.sqrt(2 * PE / math.pi):.2f}); "
        f"rear (θ = 180°) {sh_s[np.argmax(np.abs(th_s))]:.2f}")
    pe_exp = None
    if not quick:
        c0 = time.process_time()
        pes = (100.0, 400.0, 1600.0)
        sh_pe = []
        for pe in pes:
            if pe == PE:
                sh_pe.append(static_sh["finer"])
                continue
            tr = transport(meshes["finer"], pe)
            st, pr, _ = static(tr, pe)
            sh_pe.append(sherwood(tr, pr, st, pe))
        pe_exp = float(np.polyfit(np.log(pes), np.log(sh_pe), 1)[0])
        say("Sh̄0 against Pe (finer mesh): " + ", ".join(
            f"Pe = {p:g}: {s:.3f} (theory {BOUSSINESQ * math.sqrt(p):.3f})" for p, s in zip(pes, sh_pe))
            + f"; fitted exponent {pe_exp:.3f} (thin-layer theory: 1/2) ({time.process_time() - c0:.1f} s CPU)")

    # ======================================================================= 2. oscillating
    say()
    say(f"2. the cylinder oscillating across the stream, y_c = A sin(2π f t), f d/U = {F0:g}, "
        f"{STEPS} steps per period, {PERIODS} periods from the static field, Sh̄_t = the mean over the last; "
        f"each phase's problem kept after the first period (the replay, lesson 6)")
    amps = (0.5,) if quick else (0.125, 0.25, 0.5, 1.0)
    runs = {}
    for A in amps:
        mo = Motion(A)
        kappa = mo.A * mo.w
        c0 = time.process_time()
        r = run_moving(tr_main, mo, start=st_static, replay=True)
        sh = r["sh"]
        mean, a1, a2 = harmonics(sh, STEPS)
        last = slice(-STEPS, None)
        # where in the stroke Sh̄ peaks: the motion's phase 2πft at the maximum (mid-stroke: 0°, 180°)
        phase = peak_phase(r["t"][last], sh[last], mo)
        qs = quasi_steady(kappa)
        r.update(mean=mean, a1=a1, a2=a2, qs=qs, kappa=kappa, phase=phase,
                 prev_mean=float(np.mean(sh[-2 * STEPS:-STEPS])))
        runs[A] = r
        say(f"A/d = {A:g} (κ = V0/U = {kappa:.3f}): Sh̄_t = {mean:.3f}, enhancement {mean / Sh0 - 1:+.2%} "
            f"(quasi-steady {qs - 1:+.2%}); Sh̄(t) from {sh[last].min():.3f} to {sh[last].max():.3f} "
            f"(maximum {sh[last].max() / Sh0 - 1:+.2%}); amplitude at 2f {a2:.4f}, at f {a1:.1e}; "
            f"peak at {phase:+.0f}° of the motion's phase after mid-stroke (extreme: ±90°); "
            f"previous period's mean {r['prev_mean']:.3f} ({time.process_time() - c0:.1f} s CPU)")
    ref = runs[A_REF]
    # the local Sh at the last step of the reference run (the end of a period: mid-stroke, moving up)
    th_m, sh_m = local_sherwood(tr_main, ref["problem"], ref["state"], ref["yc"][-1])
    kap_now = ref["V"][-1]
    rot = math.atan(kap_now)  # the relative stream (U, −V) comes from the direction tilted by atan(V/U)
    sh_qs_local = 2 * math.sqrt(PE * math.hypot(1.0, kap_now) / math.pi) * np.sqrt(
        np.maximum(1 + np.cos(th_m - rot), 0.0))
    say(f"at mid-stroke (A/d = {A_REF:g}, moving up at V/U = {kap_now:.3f}): the front stagnation point of "
        f"the relative flow at θ = {math.degrees(rot):.0f}° (over the top); local Sh there "
        f"{np.interp(rot, th_m, sh_m):.2f} (quasi-steady "
        f"{2 * math.sqrt(2 * PE * math.hypot(1.0, kap_now) / math.pi):.2f}, at rest "
        f"{np.interp(0.0, th_s, sh_s):.2f})")
    other_f = {}
    if not quick:
        for f in (0.1, 0.8):
            mo = Motion(ref["kappa"] / (2 * math.pi * f), f)
            c0 = time.process_time()
            sh = run_moving(tr_main, mo, start=st_static, replay=True)["sh"]
            mean, a1, a2 = harmonics(sh, STEPS)
            other_f[f] = mean
            say(f"same κ = {ref['kappa']:.3f} at f d/U = {f:g} (A/d = {mo.A:.3f}): Sh̄_t = {mean:.3f}, "
                f"enhancement {mean / Sh0 - 1:+.2%} (quasi-steady {ref['qs'] - 1:+.2%}); amplitude at 2f "
                f"{a2:.4f} ({time.process_time() - c0:.1f} s CPU)")

    # ======================================================================= figures
    fig, axs = plt.subplots(1, 2, figsize=(11, 4), layout="constrained")
    ax = axs[0]
    ax.plot(np.degrees(th_s), sh_s, "o", ms=3, label=f"computed, at rest (Pe = {PE:g})")
    ax.plot(np.degrees(th_s), sh_theory, "-", label="thin layer (Boussinesq): 2√(Pe/π) √(1 + cos θ)")
    ax.plot(np.degrees(th_m), sh_m, "s", ms=3, label=f"computed, mid-stroke (A/d = {A_REF:g}, V/U = {kap_now:.2f})")
    ax.plot(np.degrees(th_m), sh_qs_local, "--", label="quasi-steady: the same layer turned into the relative stream")
    ax.set_xlabel("θ [°] (0: front point, +90: top)")
    ax.set_ylabel("local Sh")
    ax.set_xlim(-180, 180)
    ax.legend(fontsize=7.5)
    ax.grid(alpha=0.3)
    ax.set_title("local Sherwood number around the cylinder", fontsize=10)
    ax = axs[1]
    msh = meshes[main_mesh]
    nv = msh.p.shape[1]
    c_end = tr_main.split(ref["state"].x)[0]
    p_end = msh.p + tr_main.split(ref["state"].x)[1][:, :nv]
    c_st = tr_main.split(st_static.x)[0]
    tri = Triangulation(p_end[0], p_end[1], msh.t.T)
    ax.tricontourf(tri, c_end[:nv], levels=np.linspace(0, 1, 11), cmap="viridis", extend="both")
    ax.tricontour(Triangulation(msh.p[0], msh.p[1], msh.t.T), c_st[:nv], levels=[0.5, 0.9],
                  colors="w", linewidths=0.8, linestyles="--")
    ax.tricontour(tri, c_end[:nv], levels=[0.5, 0.9], colors="k", linewidths=0.8)
    ax.set_xlim(-1.2, 3.0)
    ax.set_ylim(-1.3, 1.3)
    ax.set_aspect("equal")
    ax.set_title("c at mid-stroke (colours, black: c = 0.5, 0.9); white dashed: at rest", fontsize=10)
    fig.savefig(args.out / "lesson5_static.png", dpi=80)
    plt.close(fig)

    fig, axs = plt.subplots(1, 2, figsize=(11, 4), layout="constrained")
    ax = axs[0]
    for A, r in runs.items():
        ax.plot(r["t"] * F0, r["sh"] / Sh0, label=f"A/d = {A:g} (κ = {r['kappa']:.2f})")
    ax2 = ax.twinx()
    ax2.plot(ref["t"] * F0, ref["yc"], "k:", lw=0.8)
    ax2.set_ylabel(f"y_c / d (dotted, A/d = {A_REF:g})")
    ax.set_xlabel("t f (periods of the motion)")
    ax.set_ylabel("Sh̄(t) / Sh̄0")
    ax.legend(fontsize=7.5, loc="upper left")
    ax.grid(alpha=0.3)
    ax.set_title("Sh̄ of the oscillating cylinder: twice the motion's frequency", fontsize=10)
    ax = axs[1]
    kk = np.linspace(0, max(r["kappa"] for r in runs.values()) * 1.05, 100)
    ax.plot(kk, [100 * (quasi_steady(k) - 1) for k in kk], "-", label="quasi-steady: mean of (1 + κ² cos²)^¼")
    ax.plot([r["kappa"] for r in runs.values()], [100 * (r["mean"] / Sh0 - 1) for r in runs.values()], "o",
            label=f"computed, f d/U = {F0:g}")
    ax.plot([r["kappa"] for r in runs.values()], [100 * (r["sh"][-STEPS:].max() / Sh0 - 1) for r in runs.values()],
            "v", label="computed, maximum of Sh̄(t)")
    for f, mean in other_f.items():
        ax.plot([ref["kappa"]], [100 * (mean / Sh0 - 1)], "s", label=f"computed, f d/U = {f:g}")
    ax.set_xlabel("κ = V0 / U (peak velocity of the body / stream)")
    ax.set_ylabel("ΔSh̄ [%]")
    ax.legend(fontsize=7.5)
    ax.grid(alpha=0.3)
    ax.set_title("enhancement of the time-averaged Sh̄", fontsize=10)
    fig.savefig(args.out / "lesson5_moving.png", dpi=80)
    plt.close(fig)

    # ======================================================================= the exercise (full)
    if not quick:
        # an in-line (streamwise) oscillation at the same κ: |U_rel| = |U − V|, not √(U² + V²)
        mi = Motion(A_REF, axis=0)
        sh_in = run_moving(tr_main, mi, start=st_static, replay=True)["sh"]
        mean_in, a1_in, a2_in = harmonics(sh_in, STEPS)
        k_in = mi.A * mi.w
        qs_in = float(np.mean(np.abs(1 - k_in * np.cos(2 * np.pi * np.arange(4096) / 4096)) ** 0.5))
        ex = (f"in-line oscillation, A/d = {A_REF:g} (κ = {k_in:.3f}): Sh̄_t = {mean_in:.3f}, enhancement "
              f"{mean_in / Sh0 - 1:+.2%} (quasi-steady mean of |1 − κ cos|^½: {qs_in - 1:+.2%}); amplitude at f "
              f"{a1_in:.3f}, at 2f {a2_in:.3f} (transverse: {ref['mean'] / Sh0 - 1:+.2%}, at f {ref['a1']:.1e})")
        print("exercise: " + ex)
        (args.out / "lesson5_exercise.txt").write_text(ex + "\n")

    # ======================================================================= the checks
    say()
    dev0 = abs(Sh0 / (BOUSSINESQ * math.sqrt(PE)) - 1)
    say(f"check: static Sh̄0 within 5 % of the thin-layer theory (its first correction is O(Pe^-1/2) = "
        f"{PE ** -0.5:.0%}): {dev0:.2%}; local Sh on the front half within 10 %: {dev_front:.1%}")
    assert dev0 < 0.05 and dev_front < 0.10, (dev0, dev_front)
    if pe_exp is not None:
        say(f"check: Sh̄0 ∝ Pe^{pe_exp:.3f} (1/2 ± 0.05)")
        assert abs(pe_exp - 0.5) < 0.05, pe_exp
    for A, r in runs.items():
        assert r["a2"] > 10 * r["a1"], (A, r["a1"], r["a2"])  # mirror symmetry: period T/2
        assert r["mean"] > Sh0, (A, r["mean"], Sh0)
        assert abs(r["mean"] / r["prev_mean"] - 1) < 0.01, (A, r["mean"], r["prev_mean"])  # periodic
        assert r["facs"][1] <= 1 and all(f == 0 for f in r["facs"][2:]), (A, r["facs"])  # phases kept
    means = [runs[A]["mean"] for A in amps]
    assert all(b > a for a, b in zip(means, means[1:])), means
    say("check: every amplitude raises Sh̄_t, more with a larger amplitude; Sh̄(t)'s 2f component is more "
        "than 10 times its f component (the motion's mirror symmetry); the last two periods' means agree "
        "to 1 %; no factorisation after the second period (each phase's kept)")
    say(f"(script run in {clock()})")
    (args.out / "lesson5_moving.txt").write_text("\n".join(lines[:-1]) + "\n")
    print(f"OK: figures in {args.out}")


if __name__ == "__main__":
    main()
