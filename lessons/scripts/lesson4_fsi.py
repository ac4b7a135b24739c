"""Lesson 4: ALE and fluid–structure interaction — the Turek–Hron flag, and why naive schemes fail.

Everything runs on the Turek & Hron (2006) geometry (a cylinder of d = 0.1 m with an elastic flag
0.35 m × 0.02 m in a 2.5 m × 0.41 m channel) with the project's monolithic ALE solver
(``streamer.physics.fsi.FSIProblem``, P2/P2/P1 on a curved mesh) on coarse meshes:

1. the benchmark: CSM1 (the flag bent by gravity, static) and FSI1 (steady flow past the flag)
   on a coarse mesh against Turek–Hron's values;
2. added mass: the flag's in-vacuo bending modes (the solver's own linearisation), the added-mass
   matrix of the liquid around them (potential flow, P2 on the fluid mesh; checked against the
   exact added mass of a wall over a liquid layer), and what it does to a partitioned
   Dirichlet–Neumann coupling in a model of the first three modes: the sub-iterations diverge,
   and the explicit (one pass per step) coupling blows up at every Δt, when the added-mass ratio
   exceeds 1 — the monolithic step does not care (Causin, Gerbeau & Nobile 2005);
3. mesh tangling: the flag bent by gravity (CSM solves with growing g), the fluid mesh moved by
   the solver's own mesh-motion rows, min det F of the mesh map for the plain harmonic extension
   (χ = 0) and the Jacobian-stiffened one (χ = 1, 2);
4. time stepping: a two-mode oscillator (one resolved, one unresolved mode) and the flag's
   free swing (CSM3, gravity switched on at once) with BDF2 (the project's ``time_steps``) and
   plain Crank–Nicolson (a θ-scheme on the same residual): energy and high-frequency noise;
5. an animation: the CSM3 swing with the fluid mesh it would carry (χ = 1), coloured by det F.

Run:   python lessons/scripts/lesson4_fsi.py [--quick] [--out DIR]
Writes DIR/lesson4_added_mass.png, DIR/lesson4_mesh.png, DIR/lesson4_time.png,
DIR/lesson4_csm3.gif, DIR/lesson4_fsi.txt and (not with --quick) the exercise's answers,
DIR/lesson4_exercise.txt. ``--quick``: two meshes in the mesh study, a shorter and coarser CSM3
run (the tests); the full run adds a third mesh, χ = 2, ten CSM3 periods and FSI1 on a second mesh.
Ends with checks: CSM1 and FSI1 within 5 % of Turek–Hron, the added mass of a wall over a layer
against its exact value, the flag's lowest frequency against beam theory, the partitioned
iterations' measured rates against their spectral radii, BDF2's order 2, Crank–Nicolson's exact
energy conservation and BDF2's damping against its amplification factor.
"""

from __future__ import annotations

import argparse
import io
import itertools
import math
import os
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import scipy.sparse as sp  # noqa: E402
import skfem  # noqa: E402
from matplotlib.colors import ListedColormap  # noqa: E402
from matplotlib.tri import Triangulation  # noqa: E402
from PIL import Image  # noqa: E402
from scipy.sparse.linalg import eigsh, splu  # noqa: E402
from skfem import BilinearForm, ElementTriP2, Functional, LinearForm  # noqa: E402
from skfem.helpers import dot, grad  # noqa: E402

from streamer.geometry import StreamerGeometry, build_mesh  # noqa: E402
from streamer.physics.fsi import FluidModel, FSIProblem, InletProfile, SolidModel  # noqa: E402
from streamer.signals import periodic_stats  # noqa: E402
from streamer.solvers.newton import NewtonSolver  # noqa: E402
from streamer.solvers.stepping import State, time_steps  # noqa: E402
from verification.turek_hron import reference as turek_hron_reference  # noqa: E402

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parents[1] / "figures")
ap.add_argument("--quick", action="store_true", help="fewer meshes, a short CSM3 run (also STREAMER_QUICK=1)")
args = ap.parse_args()
quick = args.quick or os.environ.get("STREAMER_QUICK") == "1"
args.out.mkdir(parents=True, exist_ok=True)
lines: list[str] = []
T_START = time.perf_counter()


def say(text: str = "") -> None:
    print(text, flush=True)
    lines.append(text)


# Turek & Hron (2006), Featflow's finest values where they give them (verification/data/turek_hron.toml)
_TH = turek_hron_reference()
REF = {"CSM1": _TH["CSM1"]["values"], "FSI1": _TH["FSI1"]["values"]}
for _case in ("CSM3", "FSI2", "FSI3"):
    REF[f"{_case}_uy"] = dict(zip(("mean", "amplitude", "frequency"), _TH[_case]["values"]["uy"]))
RHO_F, MU_F = 1000.0, 1.0  # the benchmark's liquid [kg/m³], [Pa s]
NU_S = 0.4
CASES = {"FSI2": (10000.0, 0.5e6), "FSI3": (1000.0, 2.0e6), "CSM": (1000.0, 0.5e6)}  # (ρ_s, μ_s)
TH = StreamerGeometry.turek_hron()
POINT_A = TH.tip_point  # (0.6, 0.2)
FLAG_L, FLAG_H = TH.tail_length, TH.tail_thickness


def th_mesh(h: float):
    """Coarse Turek–Hron mesh: size h on and inside the flag, 0.05 m far away, curved P2."""
    return build_mesh(TH, interface_size=h, biofilm_size=h, far_size=0.05, order=2)


def solid(case: str, gravity: float = 0.0) -> SolidModel:
    rho_s, mu_s = CASES[case]
    return SolidModel.from_shear(rho_s, mu_s, NU_S, gravity=(0.0, -gravity))


def static_solve(pr: FSIProblem, x0: np.ndarray | None = None) -> tuple[np.ndarray, int]:
    """Newton (exact Jacobian) on the steady residual, from x0 (default: rest)."""
    pr.static = True
    nw = NewtonSolver(tol=1e-10, maxit=30, reuse=False)
    x0 = np.zeros(pr.ndofs) if x0 is None else x0
    x, rep = nw.solve(lambda y, j: pr.residual_and_jacobian(y, None, None, jacobian=j),
                      pr.apply_dirichlet(x0, None), pr.free, pr.step_norm)
    pr.static = False
    assert rep.converged, rep
    return x, rep.iterations


def tip(pr: FSIProblem, x: np.ndarray, field: str = "u") -> np.ndarray:
    return pr.split(x)[field][:, pr.nearest_dof(POINT_A)]


meshes = {h: th_mesh(h) for h in ((0.02, 0.01) if quick else (0.02, 0.01, 0.005))}
H0 = 0.02  # the coarse mesh of parts 1, 2, 4 and 5
mesh0 = meshes[H0]
say("Turek–Hron geometry, coarse meshes (flag and interface size h, 0.05 m far away): "
    + ", ".join(f"h = {h:g} m: {m.nelements} triangles ({len(m.subdomains['tail'])} in the flag)"
                for h, m in meshes.items()))

# =========================================================================== 1. the benchmark
say()
say("1. Turek–Hron on the coarse mesh")
pr_csm = FSIProblem(mesh0, None, solid("CSM", 2.0))
x_csm1, its = static_solve(pr_csm)
uA = tip(pr_csm, x_csm1)
err_csm1 = [abs(uA[0] / REF["CSM1"]["ux"] - 1), abs(uA[1] / REF["CSM1"]["uy"] - 1)]
say(f"CSM1 (h = {H0:g}, {pr_csm.free.size} unknowns, Newton {its} its): point A ux = {uA[0] * 1e3:.3f} mm, "
    f"uy = {uA[1] * 1e3:.2f} mm; Turek–Hron {REF['CSM1']['ux'] * 1e3:.3f}, {REF['CSM1']['uy'] * 1e3:.2f} mm; "
    f"errors {err_csm1[0] * 100:.1f} %, {err_csm1[1] * 100:.1f} %")
fsi1 = {}
for h in ((H0,) if quick else (H0, 0.01)):
    t0 = time.perf_counter()
    pr = FSIProblem(meshes[h], FluidModel(RHO_F, MU_F), solid("CSM"), InletProfile("parabolic", 0.2))
    x, its = static_solve(pr)
    u = tip(pr, x)
    drag, lift = pr.forces(x)
    r = REF["FSI1"]
    errs = {"ux": u[0] / r["ux"] - 1, "uy": u[1] / r["uy"] - 1, "drag": drag / r["drag"] - 1,
            "lift": lift / r["lift"] - 1}
    fsi1[h] = errs
    say(f"FSI1 (h = {h:g}, {pr.free.size} unknowns, monolithic Newton {its} its, "
        f"{time.perf_counter() - t0:.1f} s): ux = {u[0] * 1e3:.4f} mm, uy = {u[1] * 1e3:.4f} mm, "
        f"drag = {drag:.3f}, lift = {lift:.4f} N/m; errors " + ", ".join(f"{k} {v * 100:+.2f} %"
                                                                            for k, v in errs.items())
        + f"; min det F of the mesh map {pr.min_det(x)['fluid']:.4f}")

# =========================================================================== 2. added mass


@BilinearForm
def _laplace(u, v, w):
    return dot(grad(u), grad(v))


@LinearForm
def _wall_flux(v, w):
    # ∫_Ω div(Φ v) dx = ∫_∂Ω (Φ·n) v ds for a field Φ that vanishes away from the moving wall
    return (w["px"].grad[0] + w["py"].grad[1]) * v + w["px"] * grad(v)[0] + w["py"] * grad(v)[1]


def added_mass_matrix(mesh, elements, modes: list[np.ndarray], zero_dofs: np.ndarray, rho_f: float):
    """M_A[i, j] = ρ_f ∫_Γ ψ_j (φ_i·n) ds, ψ_j the potential-flow pressure of a unit acceleration
    of the wall in mode φ_j: −Δψ = 0 in the liquid, ∂ψ/∂n = φ·n on the wall, 0 on fixed walls,
    ψ = 0 at ``zero_dofs`` (the outlet). ``modes``: P2 vector fields (2, N) that vanish at the
    liquid's nodes off the wall. Symmetric positive: M_A[i, i] = ρ_f ∫|∇ψ_i|²."""
    b = skfem.Basis(mesh, ElementTriP2(), elements=elements, intorder=6)
    A = _laplace.assemble(b)
    inner = np.setdiff1d(np.unique(b.element_dofs), zero_dofs)
    lu = splu(A[inner][:, inner].tocsc())
    f = np.array([_wall_flux.assemble(b, px=b.interpolate(m[0]), py=b.interpolate(m[1])) for m in modes])
    psi = np.zeros_like(f)
    for j in range(len(modes)):
        psi[j, inner] = lu.solve(f[j, inner])
    return rho_f * f @ psi.T


say()
say("2. added mass")
# the exact case: a wall y = H over a liquid layer (0, L) x (0, H), moving in sin(πx/L), ψ = 0 at x = 0, L
L_w, H_w = 1.0, 0.5
errs_wall = []
for n in (5, 10):
    mw = skfem.MeshTri.init_tensor(np.linspace(0, L_w, 2 * n + 1), np.linspace(0, H_w, n + 1))
    bw = skfem.Basis(mw, ElementTriP2())
    top = bw.get_dofs(lambda x: np.isclose(x[1], H_w)).all()
    mode = np.zeros((2, bw.N))
    mode[1, top] = np.sin(np.pi * bw.doflocs[0, top] / L_w)
    ends = bw.get_dofs(lambda x: np.isclose(x[0], 0) | np.isclose(x[0], L_w)).all()
    ma = added_mass_matrix(mw, np.arange(mw.nelements), [mode], ends, RHO_F)[0, 0]
    k = np.pi / L_w
    exact = RHO_F * L_w / (2 * k * np.tanh(k * H_w))  # ψ = sin(kx) cosh(ky) / (k sinh(kH))
    errs_wall.append(abs(ma / exact - 1))
    say(f"wall over a layer, {2 * n}x{n} squares (P2): M_A = {ma:.6f} kg/m, exact ρ_f L coth(πH/L)/(2π/L) = "
        f"{exact:.6f}: relative error {errs_wall[-1]:.1e}")

# the flag's in-vacuo modes from the solver's own linearisation at rest: K φ = ω² M φ
pr_m = FSIProblem(mesh0, None, SolidModel.from_shear(1.0, 1.0, NU_S))  # unit ρ_s and μ_s: scale later
x0 = np.zeros(pr_m.ndofs)
pr_m.static = True
J_static = pr_m.residual_and_jacobian(x0, None, None)[1]
pr_m.static = False
J_dyn = pr_m.residual_and_jacobian(x0, 0.0, {"c0": 1.0, "xh": np.zeros(pr_m.ndofs)})[1]
fr = pr_m.free
rows_v = np.flatnonzero(fr < 2 * pr_m.N2)
cols_u = np.flatnonzero((fr >= 2 * pr_m.N2) & (fr < 4 * pr_m.N2))
assert np.array_equal(fr[rows_v] + 2 * pr_m.N2, fr[cols_u])  # same nodes for v and u
K_hat = J_static[rows_v][:, cols_u].tocsc()  # ∂(elastic force)/∂u at rest, μ_s = 1
M_hat = J_dyn[rows_v][:, rows_v].tocsc()  # ρ_s M at ρ_s = 1
sym = abs(K_hat - K_hat.T).max() / abs(K_hat).max()
NMODES = 12  # enough for the largest added-mass eigenvalue to 1-2 % (6 modes: 3.5 % below)
w2_hat, V = eigsh(K_hat, k=NMODES, M=M_hat, sigma=0)
order = np.argsort(w2_hat)
w2_hat, V = w2_hat[order], V[:, order]
modes = []
for j in range(NMODES):
    full = np.zeros(2 * pr_m.N2)
    full[fr[rows_v]] = V[:, j]  # mass-normalised at ρ_s = 1
    modes.append(np.vstack([full[0::2], full[1::2]]))
outlet = skfem.Basis(mesh0, ElementTriP2()).get_dofs(mesh0.boundaries["outlet"]).all()
MA_hat = added_mass_matrix(mesh0, mesh0.subdomains["fluid"], modes, outlet, RHO_F)  # at ρ_s = 1
say(f"the flag's linearised elasticity (h = {H0:g}, {len(rows_v)} nodes x 2): K symmetric to {sym:.0e}")
beam = {}
model = {}
for case in ("FSI2", "FSI3"):
    rho_s, mu_s = CASES[case]
    E = 2 * mu_s * (1 + NU_S)
    omega = np.sqrt(w2_hat * mu_s / rho_s)
    # Euler–Bernoulli cantilever in plane strain: ω1 = 1.8751² sqrt(E' h² / (12 ρ_s L⁴)), E' = E/(1 − ν²)
    f_beam = 1.875104**2 / (2 * np.pi) * math.sqrt(E / (1 - NU_S**2) * FLAG_H**2 / (12 * rho_s * FLAG_L**4))
    beam[case] = (omega[0] / (2 * np.pi), f_beam)
    MA = MA_hat / rho_s  # modes mass-normalised for this ρ_s
    mu_eig = np.linalg.eigvalsh(MA)
    model[case] = {"omega": omega, "MA": MA}
    say(f"{case} (ρ_s = {rho_s:g}, μ_s = {mu_s:g}): in-vacuo frequencies "
        + ", ".join(f"{w / (2 * np.pi):.4f}" for w in omega[:3]) + f" ... Hz (Euler–Bernoulli f1 = {f_beam:.4f} Hz); "
        f"added-mass ratios M_A[j, j] / m_s = " + ", ".join(f"{MA[j, j]:.3f}" for j in range(3))
        + f" ...; eigenvalues of M_A / m_s ({NMODES} modes) from {mu_eig[-1]:.3f} down to {mu_eig[0]:.3f}")
mu_fsi3 = model["FSI3"]["MA"][0, 0]


def modal_step_matrices(omega, MA, dt, c0):
    """For a step with BDF weight c0: the structure's operator in terms of its acceleration a,
    S = I + K/c0², and the monolithic one, S + M_A (mass-normalised modes, M_s = I)."""
    K = np.diag(omega**2)
    S = np.eye(len(omega)) + K / c0**2
    return K, S, S + MA


def dn_iterations(omega, MA, dt, iters=30, relax=1.0):
    """One BDF2 step (after a BDF1 start from q = e1) solved by Dirichlet–Neumann sub-iterations:
    the liquid gets the structure's acceleration a_k and returns −M_A a_k, the structure solves
    with that load; relaxation a_{k+1} = ω ã + (1 − ω) a_k. Returns |a_k − a*| / |a*|."""
    n = len(omega)
    q_prev, w_prev = np.eye(n)[0], np.zeros(n)
    # BDF1 monolithic first step, then one BDF2 step
    K, S, Smono = modal_step_matrices(omega, MA, dt, 1 / dt)
    qh, wh = -q_prev / dt, -w_prev / dt
    a = np.linalg.solve(Smono, K @ wh * dt**2 + K @ qh * dt)
    w = (a - wh) * dt
    q = (w - qh) * dt
    c0 = 1.5 / dt
    qh = (-2 * q + 0.5 * q_prev) / dt
    wh = (-2 * w + 0.5 * w_prev) / dt
    K, S, Smono = modal_step_matrices(omega, MA, dt, c0)
    rhs = K @ wh / c0**2 + K @ qh / c0
    a_star = np.linalg.solve(Smono, rhs)  # the monolithic step: one solve
    ak = np.zeros(n)  # the usual predictor-free start: the liquid sees no acceleration
    err = [np.linalg.norm(ak - a_star) / np.linalg.norm(a_star)]
    for _ in range(iters):
        a_new = np.linalg.solve(S, rhs - MA @ ak)
        ak = relax * a_new + (1 - relax) * ak
        err.append(np.linalg.norm(ak - a_star) / np.linalg.norm(a_star))
        if err[-1] > 1e12:
            break
    G = -np.linalg.solve(S, MA)
    rho_G = max(abs(np.linalg.eigvals(relax * G + (1 - relax) * np.eye(n))))
    return np.array(err), rho_G


def explicit_staggered(omega, MA, dt, nsteps, monolithic=False):
    """BDF2 in time for (I + M_A) q'' + K q = 0 from q = e1 at rest; the liquid's load is
    −M_A a^n, the acceleration of the previous step (explicit, one pass per step), or −M_A a^{n+1}
    (``monolithic``). Returns q1 per step and the growth factor per step (spectral radius of the
    step map, built column by column)."""
    n = len(omega)

    def step(q, w, qp, wp, a_old, first):
        c0 = 1 / dt if first else 1.5 / dt
        qh = -q / dt if first else (-2 * q + 0.5 * qp) / dt
        wh = -w / dt if first else (-2 * w + 0.5 * wp) / dt
        K, S, Smono = modal_step_matrices(omega, MA, dt, c0)
        rhs = K @ wh / c0**2 + K @ qh / c0
        a = np.linalg.solve(Smono, rhs) if monolithic else np.linalg.solve(S, rhs - MA @ a_old)
        w_new = (a - wh) / c0
        q_new = (w_new - qh) / c0
        return q_new, w_new, q, w, a

    q, w, qp, wp, a = np.eye(n)[0], np.zeros(n), np.eye(n)[0], np.zeros(n), np.zeros(n)
    out = [q[0]]
    for k in range(nsteps):
        q, w, qp, wp, a = step(q, w, qp, wp, a, k == 0)
        out.append(q[0])
    # the BDF2 step map of the state (q, w, q_prev, w_prev, a) is linear: its spectral radius
    T = np.zeros((5 * n, 5 * n))
    for i in range(5 * n):
        e = np.zeros(5 * n)
        e[i] = 1.0
        T[:, i] = np.concatenate(step(*np.split(e, 5), False))
    return np.array(out), max(abs(np.linalg.eigvals(T)))


DT_FSI = 0.002  # the Δt of our FSI2 scene (turek-hron-fsi2.toml)
dn = {}
heavy = {"omega": model["FSI2"]["omega"], "MA": model["FSI2"]["MA"] / 10}  # ρ_s = 10^5: a "steel" flag
for label, mdl in (("FSI3", model["FSI3"]), ("FSI2", model["FSI2"]), ("ρ_s = 100 ρ_f", heavy)):
    err, rho_G = dn_iterations(mdl["omega"], mdl["MA"], DT_FSI)
    k = min(len(err) - 1, 8)
    measured = (err[k] / err[k - 4]) ** 0.25
    dn[label] = (err, rho_G, measured)
    say(f"Dirichlet–Neumann sub-iterations, {label}, Δt = {DT_FSI:g} s: error factor per iteration "
        f"{measured:.4f} (spectral radius of (I + K/c0²)⁻¹ M_A: {rho_G:.4f}) -> "
        + ("diverges" if rho_G > 1 else f"converges, 1e-8 after {int(np.argmax(err < 1e-8))} iterations"))
lam = np.linalg.eigvals(-np.linalg.solve(modal_step_matrices(model["FSI3"]["omega"], model["FSI3"]["MA"],
                                                               DT_FSI, 1.5 / DT_FSI)[1], model["FSI3"]["MA"]))
lam = np.sort(-lam.real)  # eigenvalues of (I + K/c0²)⁻¹ M_A
w_opt = 2 / (2 + lam[-1] + lam[0])
err_relax, rho_relax = dn_iterations(model["FSI3"]["omega"], model["FSI3"]["MA"], DT_FSI, iters=400, relax=w_opt)
it_relax = int(np.argmax(err_relax < 1e-8)) if (err_relax < 1e-8).any() else -1
say(f"FSI3 with the best fixed relaxation ω = 2/(2 + λ_max + λ_min) = {w_opt:.4f}: factor {rho_relax:.4f} "
    f"per iteration, 1e-8 after {it_relax} iterations ({NMODES} modes; λ_min falls as modes are added)")
dts = np.logspace(-4, 0, 17)
growth = {c: np.array([explicit_staggered(model[c]["omega"], model[c]["MA"], dt, 1)[1] for dt in dts])
          for c in ("FSI2", "FSI3")}
NSTEP_EXPL = 40
mono_radius = {}
expl = {}
for c in ("FSI2", "FSI3"):
    q_e, g_e = explicit_staggered(model[c]["omega"], model[c]["MA"], DT_FSI, NSTEP_EXPL)
    q_m, g_m = explicit_staggered(model[c]["omega"], model[c]["MA"], DT_FSI, NSTEP_EXPL, monolithic=True)
    mono_radius[c] = max(explicit_staggered(model[c]["omega"], model[c]["MA"], dt, 1, monolithic=True)[1]
                         for dt in dts)
    measured = (abs(q_e[-1]) / abs(q_e[-11])) ** 0.1
    expl[c] = (q_e, q_m, g_e, measured)
    say(f"explicit coupling, {c}, Δt = {DT_FSI:g} s: growth per step {measured:.4f} measured over steps "
        f"{NSTEP_EXPL - 10}-{NSTEP_EXPL} (spectral radius {g_e:.4f}); |q1| after {NSTEP_EXPL} steps "
        f"{abs(q_e[-1]):.3e} (monolithic {abs(q_m[-1]):.6f}; its growth factor at every Δt ≤ {mono_radius[c]:.6f})")
say("explicit coupling: growth factor per step at Δt = " + ", ".join(
    f"{dt:.0e} s: FSI2 {g2:.3f} / FSI3 {g3:.3f}" for dt, g2, g3 in zip(dts[::4], growth["FSI2"][::4],
                                                                      growth["FSI3"][::4])))

# --------------------------------------------------------------------------- figure: added mass
fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.2), layout="constrained")
for (label, (err, rho_G, _)), c in zip(dn.items(), ("C3", "C1", "C2")):
    a1.semilogy(err, "o-", ms=3, color=c, label=f"{label}: factor {rho_G:.2f}")
a1.semilogy(err_relax, "s-", ms=3, color="C0", label=f"FSI3, relaxed ω = {w_opt:.3f}: {rho_relax:.2f}")
a1.axhline(1, color="0.5", lw=0.7)
a1.set_ylim(1e-10, 1e12)
a1.set_xlim(0, 250)
a1.set_xlabel("Dirichlet–Neumann sub-iteration k")
a1.set_ylabel("|a_k − a_monolithic| / |a_monolithic|")
a1.set_title(f"one time step (Δt = {DT_FSI:g} s) of the flag's {NMODES}-mode model", fontsize=10)
a1.legend(fontsize=8)
for c, col in (("FSI2", "C1"), ("FSI3", "C3")):
    a2.loglog(dts, growth[c], "-", color=col, label=f"{c}: M_A[1,1]/m_s = {model[c]['MA'][0, 0]:.2f}")
    a2.plot([DT_FSI], [expl[c][3]], "o", color=col, ms=6)
a2.axhline(1, color="k", lw=0.8, ls="--")
a2.set_xlabel("Δt [s]")
a2.set_ylabel("growth factor per step")
a2.set_title("explicit coupling (one pass per step): unstable from Δt = 0.1 ms to 1 s\n"
             f"(dots: measured over {NSTEP_EXPL} steps; the monolithic step: ≤ 1)", fontsize=10)
a2.legend(fontsize=8)
a2.grid(alpha=0.3, which="both")
fig.savefig(args.out / "lesson4_added_mass.png", dpi=90)
plt.close(fig)

# =========================================================================== 3. mesh tangling


class MeshMotion:
    """The solver's mesh-motion rows alone: given the solid's displacement, the fluid nodes'
    displacement from −div(α_K ∇u) = 0 (α_K = (|K|_min/|K|)^χ), u = 0 on the outer boundary.
    These rows are linear in u and do not involve v or p: one factorisation, one solve per shape."""

    def __init__(self, mesh, chi: float):
        self.pr = pr = FSIProblem(mesh, FluidModel(RHO_F, MU_F), solid("CSM"), InletProfile("parabolic", 1.0),
                                  mesh_stiffening=chi)
        fluid_only = np.setdiff1d(np.arange(pr.N2), pr.solid_dofs)
        idx = np.sort(np.concatenate([pr.index(2, fluid_only), pr.index(3, fluid_only)]))
        self.rows = idx[np.isin(idx, pr.free)]
        pos = np.searchsorted(pr.free, self.rows)
        pr.static = True
        J = pr.residual_and_jacobian(np.zeros(pr.ndofs), None, None)[1]
        self.lu = splu(J[pos][:, pos].tocsc())
        self.sd = pr.solid_dofs
        assert np.allclose(mesh.p, pr.doflocs)  # the plots move mesh.p by the P2 displacement
        b = skfem.Basis(mesh, ElementTriP2(), intorder=4, elements=mesh.subdomains["fluid"])
        self.fluid_basis = b

    def extend(self, u: np.ndarray) -> np.ndarray:
        """Block vector with u (2, N2) on the solid's nodes and the extension on the fluid's."""
        pr = self.pr
        x = np.zeros(pr.ndofs)
        x[pr.index(2, self.sd)] = u[0, self.sd]
        x[pr.index(3, self.sd)] = u[1, self.sd]
        R = pr.residual_and_jacobian(x, None, None, jacobian=False)[0]
        x[self.rows] = -self.lu.solve(R[self.rows])
        return x

    def element_min_det(self, x: np.ndarray) -> np.ndarray:
        """min over each fluid element's quadrature points of det(I + ∇u)."""
        u = self.pr.split(x)["u"]
        gx, gy = (self.fluid_basis.interpolate(u[i]).grad for i in (0, 1))
        J = (1 + gx[0]) * (1 + gy[1]) - gx[1] * gy[0]
        return J.min(axis=1)


_MM: dict = {}


def mesh_motion(h: float, chi: float) -> MeshMotion:
    if (h, chi) not in _MM:
        _MM[(h, chi)] = MeshMotion(meshes[h], chi)
    return _MM[(h, chi)]


say()
say("3. mesh tangling: the flag bent by gravity (CSM solves), the fluid mesh moved by the mesh-motion rows")
G_LIST = (1.0, 2.0, 3.0, 4.0) if quick else tuple(np.arange(0.5, 5.01, 0.5))
CHIS = (0.0, 1.0) if quick else (0.0, 1.0, 2.0)
tangle = {}
shapes = {}
for h, mesh in meshes.items():
    xs = None
    shapes[h] = []
    for g in G_LIST:
        prg = FSIProblem(mesh, None, solid("CSM", g))
        xs, _ = static_solve(prg, xs)  # continuation in g
        shapes[h].append((g, prg.split(xs)["u"].copy(), abs(tip(prg, xs)[1])))
    for chi in CHIS:
        mm = mesh_motion(h, chi)
        dets, where = [], []
        for g, u, d in shapes[h]:
            x = mm.extend(u)
            md = mm.pr.min_det(x)
            el_min = mm.element_min_det(x)
            assert abs(el_min.min() - md["fluid"]) < 1e-10, (el_min.min(), md["fluid"])
            dets.append(md["fluid"])
            where.append(mesh.p[:, mesh.t[:3, md["fluid_element"]]].mean(axis=1))
        defl = np.array([s[2] for s in shapes[h]])
        dets = np.array(dets)
        tangle[(h, chi)] = (defl, dets, where)
        if dets[0] <= 0:
            at = f"inverted already at {defl[0]:.3f} m"
        elif (dets > 0).all():
            at = f"valid up to {defl[-1]:.3f} m"
        else:
            i = int(np.argmax(dets <= 0))
            at = f"inverts at a tip deflection of {np.interp(0, dets[i::-1], defl[i::-1]):.3f} m"
        xw, yw = where[-1]
        say(f"h = {h:g}, χ = {chi:g}: min det F " + ", ".join(f"{d:.3f}" for d in dets)
            + " at tip deflections " + ", ".join(f"{d:.3f}" for d in defl) + f" m: {at}; "
            f"worst element at the largest at (x, y) = ({xw:.3f}, {yw:.3f}) m")
say(f"reference peak tip deflections: FSI3 {REF['FSI3_uy']['mean'] + REF['FSI3_uy']['amplitude']:.4f} m, "
    f"CSM1 {-REF['CSM1']['uy']:.4f} m, FSI2 {REF['FSI2_uy']['mean'] + REF['FSI2_uy']['amplitude']:.4f} m, "
    f"CSM3 {-(REF['CSM3_uy']['mean'] - REF['CSM3_uy']['amplitude']):.4f} m")

# --------------------------------------------------------------------------- figure: the mesh
RED_UNDER = plt.get_cmap("viridis").copy()
RED_UNDER.set_under("red")


def draw_mesh(ax, mm: MeshMotion, x: np.ndarray, window, title: str):
    """Deformed straight-sided triangles (vertices moved by u), fluid coloured by min det F."""
    mesh = mm.pr.mesh
    p = mesh.p + mm.pr.split(x)["u"]  # CurvedMeshTri2: p holds every P2 node, in dof order
    fl = mesh.subdomains["fluid"]
    dets = mm.element_min_det(x)
    tri = Triangulation(p[0], p[1], mesh.t[:3, fl].T)
    im = ax.tripcolor(tri, facecolors=dets, cmap=RED_UNDER, vmin=0.0, vmax=1.0, edgecolors="w", linewidth=0.2)
    bio = np.setdiff1d(np.arange(mesh.nelements), fl)
    ax.triplot(Triangulation(p[0], p[1], mesh.t[:3, bio].T), color="0.3", lw=0.4)
    ax.set_xlim(*window[0])
    ax.set_ylim(*window[1])
    ax.set_aspect("equal")
    ax.set_title(title, fontsize=9)
    return im


fig = plt.figure(figsize=(12, 6.4), layout="constrained")
gs = fig.add_gridspec(2, 2, width_ratios=[1.0, 1.25])
a1 = fig.add_subplot(gs[:, 0])
styles = {0.0: "-", 1.0: "--", 2.0: ":"}
for (h, chi), (defl, dets, _) in tangle.items():
    a1.plot(defl, dets, styles[chi], marker="o", ms=3, color={0.02: "C0", 0.01: "C1", 0.005: "C2"}[h],
            label=f"h = {h:g} m, χ = {chi:g}")
a1.axhline(0, color="k", lw=0.8)
for name, d, c in (("FSI3", REF["FSI3_uy"]["mean"] + REF["FSI3_uy"]["amplitude"], "C4"),
                   ("CSM1", -REF["CSM1"]["uy"], "0.4"),
                   ("FSI2", REF["FSI2_uy"]["mean"] + REF["FSI2_uy"]["amplitude"], "C3")):
    a1.axvline(d, color=c, lw=0.8, ls="-.")
    a1.text(d, 0.97, f" {name}", color=c, fontsize=8, va="top", transform=a1.get_xaxis_transform())
a1.set_xlabel("tip deflection |u_y(A)| [m]")
a1.set_ylabel("min det F of the mesh map")
a1.set_title("plain harmonic (χ = 0) vs Jacobian-stiffened extension", fontsize=10)
a1.legend(fontsize=7.5, loc="lower left")
a1.grid(alpha=0.3)
H_SHOW = 0.01
g_show, u_show, d_show = next(sh for sh in shapes[H_SHOW] if sh[0] == 2.0)  # g = 2 m/s²: CSM1
window = ((0.50, 0.68), (0.08, 0.22))
for row, chi in enumerate((0.0, 1.0)):
    mm = mesh_motion(H_SHOW, chi)
    x = mm.extend(u_show)
    ax = fig.add_subplot(gs[row, 1])
    im = draw_mesh(ax, mm, x, window, f"CSM1's deflection ({d_show * 100:.1f} cm), h = {H_SHOW:g} m, χ = {chi:g}:\n"
                   f"min det F = {mm.pr.min_det(x)['fluid']:.2f} (red: inverted)")
fig.colorbar(im, ax=fig.axes[1:], label="min det F per element", extend="min", shrink=0.8)
buf = io.BytesIO()
fig.savefig(buf, format="png", dpi=90)
plt.close(fig)
Image.open(buf).convert("RGB").quantize(256).save(args.out / "lesson4_mesh.png", optimize=True)

# =========================================================================== 4. time stepping


class Oscillators:
    """Uncoupled oscillators q_j'' + ω_j² q_j = f_j as a first-order system x = (q, w), in the
    interface the project's ``time_steps`` and Newton expect (∂_t x ≈ c0 x + xh)."""

    def __init__(self, omega, force):
        self.omega, self.force = np.asarray(omega, float), np.asarray(force, float)
        n = len(self.omega)
        self.n = n
        self.ndofs = 2 * n
        self.free = np.arange(2 * n)
        self.A = sp.bmat([[None, sp.eye(n)], [sp.diags(-self.omega**2), None]]).tocsr()
        self.b = np.concatenate([np.zeros(n), self.force])

    def residual_and_jacobian(self, x, t, hist, jacobian=True):
        R = hist["c0"] * x + hist["xh"] - (self.A @ x + self.b)
        J = (hist["c0"] * sp.eye(self.ndofs) - self.A).tocsr() if jacobian else None
        return R, J

    def apply_dirichlet(self, x, t):
        return np.array(x, dtype=float)

    def step_norm(self, dx, x):
        return float(np.max(np.abs(dx)) / max(np.max(np.abs(x)), 1e-12))

    def energies(self, x):
        """Energy of each oscillator's motion about its equilibrium f/ω²."""
        q, w = x[: self.n], x[self.n:]
        return 0.5 * (w**2 + self.omega**2 * (q - self.force / self.omega**2) ** 2)


def theta_steps(problem, x0, dt, nsteps, theta=0.5, t0=0.0):
    """The θ-scheme on the residual form: M (x_{n+1} − x_n)/Δt = θ f_{n+1} + (1 − θ) f_n, written as
    ∂_t x_{n+1} ≈ c0 x_{n+1} + xh with c0 = 1/(θΔt), xh = −(x_n/Δt + (1 − θ) ẋ_n)/θ, ẋ_{n+1} =
    c0 x_{n+1} + xh. θ = ½: plain Crank–Nicolson (trapezoidal rule). Starts from the consistent
    ẋ_0 = −M⁻¹ R(x_0; ẋ = 0) (M from two Jacobians). Yields (t, x)."""
    free = problem.free
    z = np.zeros(problem.ndofs)
    R0 = problem.residual_and_jacobian(x0, t0, {"c0": 0.0, "xh": z}, jacobian=False)[0]
    J1 = problem.residual_and_jacobian(x0, t0, {"c0": 1.0, "xh": -x0})[1]
    J2 = problem.residual_and_jacobian(x0, t0, {"c0": 2.0, "xh": -2.0 * x0})[1]
    xdot = np.zeros(problem.ndofs)
    xdot[free] = -splu((J2 - J1).tocsc()).solve(R0[free])
    x = np.array(x0, float)
    nw = NewtonSolver(tol=1e-11)
    for k in range(1, nsteps + 1):
        t = t0 + k * dt
        hist = {"c0": 1.0 / (theta * dt), "xh": -(x / dt + (1.0 - theta) * xdot) / theta}
        xn, rep = nw.solve(lambda y, j: problem.residual_and_jacobian(y, t, hist, jacobian=j), x, free,
                           problem.step_norm)
        assert rep.converged, rep
        xdot = hist["c0"] * xn + hist["xh"]
        x = xn
        yield t, x


def bdf2_run(problem, x0, dt, t_end):
    st = State(0.0, np.array(x0, float), dt)
    yield 0.0, st.x
    for st in time_steps(problem, st, t_end, dt, newton=NewtonSolver(tol=1e-11)):
        yield st.t, st.x


say()
say("4. time stepping: BDF2 (time_steps) against plain Crank–Nicolson")
# (a) BDF2's order on one resolved oscillator: q'' = −(2π)² q, q(0) = 1, error at t = 1
err_b = []
dts_o = (1 / 100, 1 / 200, 1 / 400)
for dt in dts_o:
    osc1 = Oscillators([2 * np.pi], [0.0])
    *_, (t_last, x_last) = bdf2_run(osc1, [1.0, 0.0], dt, 1.0)
    err_b.append(abs(x_last[0] - math.cos(2 * np.pi * t_last)))
p_bdf2 = np.polyfit(np.log(dts_o), np.log(err_b), 1)[0]
say("BDF2 on q'' = −(2π)² q, error at t = 1: " + ", ".join(f"Δt = 1/{round(1 / d)}: {e:.3e}"
                                                          for d, e in zip(dts_o, err_b))
    + f"; observed order {p_bdf2:.3f}")
# (b) two oscillators, gravity-like load switched on at once: one resolved, one unresolved
OM = np.array([2 * np.pi, 2 * np.pi * 25])
DT_O, PERIODS = 0.02, 50
osc = Oscillators(OM, OM**2)  # equilibrium q = 1 for both: each starts with energy ω²/2
E0 = osc.energies(np.zeros(4))
runs_o = {"BDF2": list(bdf2_run(osc, np.zeros(4), DT_O, float(PERIODS))),
          "CN": [(0.0, np.zeros(4))] + list(theta_steps(osc, np.zeros(4), DT_O, round(PERIODS / DT_O)))}
E_o = {k: np.array([osc.energies(x) / E0 for _, x in v]) for k, v in runs_o.items()}
t_o = np.array([t for t, _ in runs_o["CN"]])
# BDF2's amplification: principal root of (3/2 − z) r² − 2 r + 1/2 = 0, z = iωΔt
z_roots = [np.roots([1.5 - 1j * w * DT_O, -2.0, 0.5]) for w in OM]
r1 = [max(abs(r)) for r in z_roots]
n10 = round(10 / DT_O)
decay_meas = E_o["BDF2"][-1, 0] / E_o["BDF2"][-1 - n10, 0]
decay_theory = r1[0] ** (2 * n10)
say(f"two oscillators, ωΔt = {OM[0] * DT_O:.4f} (resolved, {1 / DT_O:.0f} steps per period) and "
    f"{OM[1] * DT_O:.4f} (unresolved), load on at t = 0, {PERIODS} periods:")
for k in ("BDF2", "CN"):
    say(f"  {k}: energy / exact after {PERIODS} periods: resolved {E_o[k][-1, 0]:.6f}, unresolved "
        f"{E_o[k][-1, 1]:.3e} (after 5 steps {E_o[k][5, 1]:.3e})")
say(f"  BDF2's |r(iωΔt)| = {r1[0]:.8f} (resolved: 1 − |r| = {1 - r1[0]:.2e}, (ωΔt)⁴/4 = "
    f"{(OM[0] * DT_O) ** 4 / 4:.2e}), {r1[1]:.4f} (unresolved); resolved energy over the "
    f"last 10 periods x {decay_meas:.8f}, |r|^(2·{n10}) = {decay_theory:.8f}; after the first (BDF1) step "
    f"{E_o['BDF2'][1, 0]:.4f}")

# (c) the flag's free swing: CSM3 (gravity on at once), BDF2 against Crank–Nicolson
DT_F, T_F = (0.02, 2.0) if quick else (0.01, 10.0)
pr3 = FSIProblem(mesh0, None, solid("CSM", 2.0))
lam_s, mu_s = pr3.solid.lame_lambda, pr3.solid.shear_modulus
basis_t = skfem.Basis(mesh0, ElementTriP2(), intorder=6, elements=mesh0.subdomains["tail"])


rho_flag = pr3.solid.rho


@Functional
def _kinetic(w):
    return 0.5 * rho_flag * (w["vx"] ** 2 + w["vy"] ** 2)


@Functional
def _potential(w):
    gu = (w["ux"].grad, w["uy"].grad)
    F = np.array([[1 + gu[0][0], gu[0][1]], [gu[1][0], 1 + gu[1][1]]])
    E = 0.5 * (np.einsum("ki...,kj...->ij...", F, F) - np.eye(2)[:, :, None, None])
    trE = E[0, 0] + E[1, 1]
    W = 0.5 * lam_s * trE**2 + mu_s * np.einsum("ij...,ij...->...", E, E)  # St. Venant–Kirchhoff
    return W + rho_flag * 2.0 * w["uy"]  # strain energy − ρ g·u, g = (0, −2) m/s²


def flag_energy(x) -> tuple[float, float]:
    """(total, kinetic) energy of the flag [J/m]; the total is exactly conserved."""
    s = pr3.split(x)
    f = {f"{k}{c}": basis_t.interpolate(s[k][i]) for k in ("u", "v") for i, c in enumerate("xy")}
    kin = _kinetic.assemble(basis_t, **f)
    return kin + _potential.assemble(basis_t, **f), kin


tipd = pr3.nearest_dof(POINT_A)
flag = {}
frames_u = []
for name in ("BDF2", "CN"):
    t0 = time.perf_counter()
    gen = (bdf2_run(pr3, np.zeros(pr3.ndofs), DT_F, T_F) if name == "BDF2"
           else itertools.chain([(0.0, np.zeros(pr3.ndofs))],
                                theta_steps(pr3, np.zeros(pr3.ndofs), DT_F, round(T_F / DT_F))))
    rows = []
    for t, x in gen:
        s = pr3.split(x)
        rows.append((t, s["u"][1, tipd], s["v"][1, tipd], *flag_energy(x)))
        if name == "BDF2" and t < 1.5:
            frames_u.append((t, s["u"].copy()))
    flag[name] = np.array(rows)
    st = periodic_stats(flag[name][:, 0], flag[name][:, 1])
    v = flag[name][:, 2]
    noise = np.abs(v[2:] - 2 * v[1:-1] + v[:-2])  # second difference: the step-to-step zigzag
    k_last = flag[name][:, 0][2:] > T_F - 1.0
    e_scale = flag[name][:, 4].max()
    flag[name + "_stats"] = st
    say(f"CSM3 (h = {H0:g}, Δt = {DT_F:g} s, {T_F:g} s) {name}: tip uy mean {st['mean'] * 1e3:.3f} mm, "
        f"amplitude {st['amplitude'] * 1e3:.3f} mm, frequency {st['frequency']:.4f} Hz "
        f"(Turek–Hron {REF['CSM3_uy']['mean'] * 1e3:.3f}, {REF['CSM3_uy']['amplitude'] * 1e3:.3f}, "
        f"{REF['CSM3_uy']['frequency']:.4f}); energy change at the end {flag[name][-1, 3]:.3e} J/m "
        f"({flag[name][-1, 3] / e_scale * 100:+.3f} % of the largest kinetic energy, "
        f"{e_scale:.4f} J/m), after 0.1 s {flag[name][np.searchsorted(flag[name][:, 0], 0.1 - 1e-9), 3]:.3e} J/m, "
        f"largest |change| {np.abs(flag[name][:, 3]).max():.2e} J/m; tip-velocity zigzag |v_(n+1) − 2 v_n + v_(n−1)| over the last second "
        f"{noise[k_last].max():.2e} m/s ({time.perf_counter() - t0:.1f} s)")

# --------------------------------------------------------------------------- figure: time stepping
fig, axs = plt.subplots(2, 2, figsize=(12, 7), layout="constrained")
ax = axs[0, 0]
for k, c in (("BDF2", "C0"), ("CN", "C1")):
    ax.semilogx(t_o[1:], E_o[k][1:, 0], "-", color=c, label=f"{k}, resolved (ωΔt = {OM[0] * DT_O:.3f})")
    ax.semilogx(t_o[1:], E_o[k][1:, 1], "--", color=c, marker="x" if k == "CN" else None, markevery=0.1,
                label=f"{k}, unresolved (ωΔt = {OM[1] * DT_O:.2f})")
ax.set_ylim(-0.03, 1.08)
ax.grid(alpha=0.3)
ax.set_xlabel("t / period of the resolved mode (log scale: the first step is at 0.02)")
ax.set_ylabel("energy / exact")
ax.set_title("two oscillators, load switched on at t = 0", fontsize=10)
ax.legend(fontsize=7.5, loc="lower left")
ax = axs[0, 1]
wz = np.linspace(1e-3, 20, 400)
ax.plot(wz, [max(abs(np.roots([1.5 - 1j * w, -2.0, 0.5]))) for w in wz], label="BDF2 (L-stable: → 0)")
ax.plot(wz, np.ones_like(wz), label="Crank–Nicolson (|r| = 1: no damping)")
ax.set_xlabel("ωΔt")
ax.set_ylabel("|amplification factor| per step")
ax.set_title("damping of a mode of frequency ω per step", fontsize=10)
ax.legend(fontsize=8)
ax.grid(alpha=0.3)
ax = axs[1, 0]
for k, c in (("BDF2", "C0"), ("CN", "C1")):
    ax.plot(flag[k][:, 0], flag[k][:, 3], color=c, label=k)
ax.set_xlabel("t [s]")
ax.set_ylabel("energy − initial [J/m]")
ax.set_title(f"CSM3 flag (h = {H0:g} m, Δt = {DT_F:g} s): total energy (exactly conserved)", fontsize=10)
ax.legend(fontsize=8)
ax.grid(alpha=0.3)
ax = axs[1, 1]
t_zoom = max(0.0, T_F - 1.2)
for k, c in (("BDF2", "C0"), ("CN", "C1")):
    sel = flag[k][:, 0] >= t_zoom
    ax.plot(flag[k][sel, 0], flag[k][sel, 2], ".-", ms=2, lw=0.8, color=c, label=k)
ax.set_xlabel("t [s]")
ax.set_ylabel("tip velocity v_y(A) [m/s]")
ax.set_title("the tip's velocity, last 1.2 s: Crank–Nicolson keeps the noise of the start", fontsize=10)
ax.legend(fontsize=8)
ax.grid(alpha=0.3)
fig.savefig(args.out / "lesson4_time.png", dpi=85)
plt.close(fig)

# =========================================================================== 5. the animation
say()
mm_anim = mesh_motion(H0, 1.0)
period = 1.0 / flag["BDF2_stats"]["frequency"] if np.isfinite(flag["BDF2_stats"]["frequency"]) else 0.9
every = max(1, round(period / 12 / DT_F))
sel = [fu for fu in frames_u if fu[0] <= period + 1e-9][::every]
cmap8 = ListedColormap(plt.get_cmap("viridis")(np.linspace(0, 1, 8)))
cmap8.set_under("red")
images = []
anim_dets = []
for t, u in sel:
    x = mm_anim.extend(u)
    anim_dets.append(mm_anim.pr.min_det(x)["fluid"])
    fig, ax = plt.subplots(figsize=(5.6, 2.9), layout="constrained")
    mesh = mesh0
    p = mesh.p + mm_anim.pr.split(x)["u"]
    fl = mesh.subdomains["fluid"]
    dets = mm_anim.element_min_det(x)
    ax.tripcolor(Triangulation(p[0], p[1], mesh.t[:3, fl].T), facecolors=dets, cmap=cmap8, vmin=0, vmax=1,
                 edgecolors="w", linewidth=0.25, antialiased=False)
    bio = np.setdiff1d(np.arange(mesh.nelements), fl)
    ax.tripcolor(Triangulation(p[0], p[1], mesh.t[:3, bio].T), facecolors=np.full(bio.size, 0.55), cmap="gray",
                 vmin=0, vmax=1, antialiased=False)
    ax.set_xlim(0.1, 0.8)
    ax.set_ylim(0, 0.3)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    ax.set_title(f"CSM3 (BDF2) and the fluid mesh it would carry (χ = 1, h = {H0:g} m)\n"
                 f"t = {t:.2f} s, min det F = {anim_dets[-1]:.2f} (red: inverted)", fontsize=8)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=80)
    plt.close(fig)
    images.append(Image.open(buf).convert("RGB"))
pal = images[len(images) // 2].quantize(colors=12)
frames_p = [im.quantize(palette=pal, dither=Image.Dither.NONE) for im in images]
frames_p[0].save(args.out / "lesson4_csm3.gif", save_all=True, append_images=frames_p[1:],
                 duration=150, loop=0, optimize=True)
gif_kb = (args.out / "lesson4_csm3.gif").stat().st_size / 1e3
say(f"animation: {len(frames_p)} frames over one period ({period:.3f} s), {gif_kb:.0f} kB; min det F of the "
    f"χ = 1 mesh over the swing {min(anim_dets):.3f}")

# =========================================================================== the exercise (full)
if not quick:
    ex: list[str] = []

    def say_ex(text: str = "") -> None:
        print("exercise: " + text)
        ex.append(text)

    # 1. the critical solid density for explicit coupling of the FSI3 flag (μ ∝ 1/ρ_s)
    rho_crit = CASES["FSI3"][0] * max(np.linalg.eigvalsh(model["FSI3"]["MA"]))
    say_ex(f"1. explicit coupling is stable at small Δt when the largest eigenvalue of M_A / m_s is below 1: "
           f"ρ_s > {rho_crit:.0f} kg/m³ (the FSI3 flag's value at ρ_s = 1000 is "
           f"{max(np.linalg.eigvalsh(model['FSI3']['MA'])):.3f}, and M_A does not depend on ρ_s)")
    for f in (0.9, 1.1):
        rho = f * rho_crit
        om = model["FSI3"]["omega"] * math.sqrt(CASES["FSI3"][0] / rho)
        MA = model["FSI3"]["MA"] * CASES["FSI3"][0] / rho
        gs_ = [explicit_staggered(om, MA, dt, 1)[1] for dt in (1e-2, 1e-3, 1e-4)]
        say_ex(f"   ρ_s = {rho:.0f} kg/m³: growth per step at Δt = 1e-2, 1e-3, 1e-4 s: "
               + ", ".join(f"{g:.6f} (1 − factor = {1 - g:.1e})" for g in gs_))
    # 2. a smaller Δt for the explicit coupling
    g_small = [explicit_staggered(model["FSI2"]["omega"], model["FSI2"]["MA"], dt, 1)[1]
               for dt in (2e-3, 5e-4)]
    say_ex(f"2. FSI2 explicit coupling: growth per step {g_small[0]:.4f} at Δt = 2e-3 s, {g_small[1]:.4f} at "
           f"5e-4 s; over 0.1 s: x {g_small[0] ** 50:.3e} and x {g_small[1] ** 200:.3e}")
    # 3. shifted Crank–Nicolson θ = ½ + Δt on the two oscillators
    theta_s = 0.5 + DT_O
    run_s = [osc.energies(x) / E0 for _, x in theta_steps(osc, np.zeros(4), DT_O, round(PERIODS / DT_O),
                                                          theta=theta_s)]
    amp = [abs((1 + (1 - theta_s) * 1j * w * DT_O) / (1 - theta_s * 1j * w * DT_O)) for w in OM]
    say_ex(f"3. shifted Crank–Nicolson, θ = ½ + Δt = {theta_s:g}: |amplification| per step {amp[0]:.8f} "
           f"(resolved), {amp[1]:.4f} (unresolved; BDF2 {r1[0]:.8f}, {r1[1]:.4f}); energy / exact after "
           f"{PERIODS} periods: resolved {run_s[-1][0]:.6f}, unresolved {run_s[-1][1]:.3e} "
           f"(BDF2 {E_o['BDF2'][-1, 0]:.6f}, {E_o['BDF2'][-1, 1]:.3e})")
    # 5. FSI1 with the mesh held fixed beyond R = 0.1 m of the flag
    pr_w = FSIProblem(mesh0, FluidModel(RHO_F, MU_F), solid("CSM"), InletProfile("parabolic", 0.2))
    pr_r = FSIProblem(mesh0, FluidModel(RHO_F, MU_F), solid("CSM"), InletProfile("parabolic", 0.2),
                      mesh_motion_radius=0.1)
    out5 = {}
    for name, p_ in (("whole", pr_w), ("R", pr_r)):
        x5, _ = static_solve(p_)
        out5[name] = (p_.free.size, tip(p_, x5), p_.forces(x5), p_.min_det(x5)["fluid"])
    (nw_, uw, fw, dw), (nr_, ur, fr, dr) = out5["whole"], out5["R"]
    say_ex(f"5. FSI1 (h = {H0:g}): {nw_} unknowns with the whole mesh moving, {nr_} with R = 0.1 m "
           f"({100 * (1 - nr_ / nw_):.0f} % fewer); changes: ux {100 * (ur[0] / uw[0] - 1):+.3f} %, "
           f"uy {100 * (ur[1] / uw[1] - 1):+.3f} %, drag {100 * (fr[0] / fw[0] - 1):+.4f} %, "
           f"lift {100 * (fr[1] / fw[1] - 1):+.3f} %; min det F of the mesh map {dw:.5f} -> {dr:.5f}")
    (args.out / "lesson4_exercise.txt").write_text("\n".join(ex) + "\n")

# =========================================================================== the checks
say()
say(f"check: CSM1 on the coarse mesh within 5 % of Turek–Hron: errors {err_csm1[0] * 100:.2f} %, "
    f"{err_csm1[1] * 100:.2f} %")
assert max(err_csm1) < 0.05, err_csm1
e = fsi1[H0]
say(f"check: FSI1 on the coarse mesh within 5 %: max error {max(abs(v) for v in e.values()) * 100:.2f} %")
assert all(abs(v) < 0.05 for v in e.values()), e
say(f"check: added mass of a wall over a layer against the exact value: {errs_wall[-1]:.1e} "
    f"(tolerance 1e-5; P2 converges at h^4: {errs_wall[0] / errs_wall[1]:.1f}x per halving)")
assert errs_wall[-1] < 1e-5 and errs_wall[0] / errs_wall[1] > 8, errs_wall
dev = {c: abs(f / fb - 1) for c, (f, fb) in beam.items()}
say("check: the flag's lowest frequency against Euler–Bernoulli beam theory: "
    + ", ".join(f"{c} {v * 100:.2f} %" for c, v in dev.items())
    + " (tolerance 1 %: shear and rotary inertia are O((h/L)²) = 0.3 %)")
assert all(v < 0.01 for v in dev.values()), dev
for label, (err, rho_G, measured) in dn.items():
    assert abs(measured / rho_G - 1) < 1e-3, (label, measured, rho_G)
assert dn["FSI3"][1] > 1 and dn["FSI2"][1] > 1 and dn["ρ_s = 100 ρ_f"][1] < 1
assert rho_relax < 1 and it_relax > 0
for c, (q_e, q_m, g_e, measured) in expl.items():
    assert abs(measured / g_e - 1) < 1e-3 and g_e > 1, (c, measured, g_e)
    assert mono_radius[c] <= 1.0 + 1e-12, c  # the monolithic BDF2 step never amplifies (A-stable)
say("check: Dirichlet–Neumann and explicit coupling: measured factors = spectral radii to 1e-3; they exceed 1 "
    "for FSI2 and FSI3 (diverge) and not for ρ_s = 100 ρ_f; the monolithic step stays bounded")
say(f"check: BDF2 (time_steps) order {p_bdf2:.3f} (2 ± 0.1)")
assert abs(p_bdf2 - 2) < 0.1, p_bdf2
cn_drift = np.abs(E_o["CN"] - 1).max()
say(f"check: Crank–Nicolson conserves the oscillators' energy: max |E/E_exact − 1| = {cn_drift:.1e} (1e-9); "
    f"BDF2's measured decay / |r|^(2n) − 1 = {decay_meas / decay_theory - 1:.1e} (1e-6)")
assert cn_drift < 1e-9, cn_drift
assert abs(decay_meas / decay_theory - 1) < 1e-6, (decay_meas, decay_theory)
for chi in CHIS[1:]:
    for h in meshes:
        assert np.all(tangle[(h, chi)][1] > tangle[(h, 0.0)][1]), (h, chi)
say("check: at every deflection and on every mesh the stiffened extension's min det F is above the plain one's")
say(f"(script run in {time.perf_counter() - T_START:.0f} s)")
(args.out / "lesson4_fsi.txt").write_text("\n".join(lines[:-1]) + "\n")
print(f"OK: figures in {args.out}")
