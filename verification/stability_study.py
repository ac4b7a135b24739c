"""Linear stability of the steady flow and the steady FSI state (issue 25, item 2).

    python -m verification.stability_study [--quick] [--h 4e-5] [--out lessons/verification/generated/stability]

The leading eigenvalues σ = γ + i 2π f of M dx/dt = L x linearised about a steady state
(:mod:`streamer.stability`: shift-invert Arnoldi on the problem's own Jacobian and the mass matrix
of its time terms), for

1. **the confined cylinder** (blockage D/H = 0.2, Poiseuille inflow, no-slip walls, do-nothing
   outlet; lengths in D, U_mean = 1, Re = U_max D/ν): the Hopf point Re_c against Sahin & Owens
   (2004) on four meshes and domains (two with ``--quick``), and one BDF2 run from a small kick
   against the eigenvalue (Re = 90);
2. **the streamer** (the ``standard`` scene's geometry and materials, u0 = 0.4 m/s, on the quick
   FSI mesh: 40 µm on the surface unless ``--h``): the head alone (``geometry.tail.shape =
   none``), the streamer held rigid (``rigid-unsteady``), and the coupled FSI problem linearised
   about its steady (static) equilibrium — at u0 = 0.4 m/s and at small u0 (the tail's wet modes).
   For each mode: f, γ, the growth time 1/γ and the share of its kinetic energy in the solid.
   The unstable coupled mode is then followed in small steps to a slow flow (u0 → 0.05 m/s,
   where the tail's wet modes live) and to a stiffer tail (E → 10 E): a mode of the tail keeps
   a frequency that grows as √E; a wake mode's frequency is set by the flow.

The measured frequencies these are set against (``lessons/reproduction.md``): the head alone sheds
at 225.5 Hz, the elastic tail flutters at 195 Hz, held rigid it suppresses the shedding; the
paper's tail started to oscillate after ≈ 0.08 s.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from streamer import stability as st

DEFAULT_OUT = Path("lessons/verification/generated/stability")
#: Sahin & Owens (2004), Phys. Fluids 16, 1305: first (Hopf) critical Reynolds number U_max D/ν of
#: the confined cylinder at blockage 0.2 (their linear stability analysis). The value as recalled
#: from the paper: the stored copy the project's search could reach shows its abstract only, so
#: it is to be checked against the paper's table
SAHIN_OWENS_RE_C = 69.4
#: the measured frequencies and onset this study is compared with (lessons/reproduction.md; paper)
HEAD_ALONE_HZ, TAIL_FLUTTER_HZ, PAPER_ONSET_S = 225.5, 195.0, 0.08


# ---------------------------------------------------------------------- confined cylinder
def cylinder_mesh(h: float = 0.5, upstream: float = 6.0, downstream: float = 20.0,
                  blockage: float = 0.2):
    """The mesh of :func:`confined_cylinder`."""
    from streamer.geometry import StreamerGeometry, build_mesh

    H = 1.0 / blockage
    g = StreamerGeometry(channel_length=upstream + downstream, channel_height=H,
                         head_center=(upstream, H / 2), head_diameter=1.0, tail_shape="none",
                         tail_length=0.0, tip_radius=0.0)
    return build_mesh(g, interface_size=h / 4, biofilm_size=h / 4, far_size=h, wake_size=h / 2,
                      wake_length=min(10.0, downstream - 1.0), order=2)


def confined_cylinder(re_max: float, h: float = 0.5, upstream: float = 6.0, downstream: float = 20.0,
                      blockage: float = 0.2, mesh=None):
    """The FSIProblem (fixed mesh) of a cylinder of diameter 1 centred in a channel of height
    1/``blockage``, ``upstream`` diameters from the inlet and ``downstream`` from the outlet;
    parabolic inflow of mean 1 (maximum 1.5), ρ = 1, ν = 1.5/re_max. ``h``: far element size
    (h/4 on the cylinder, h/2 in the near wake); ``mesh``: that mesh, made already."""
    from streamer.physics.fsi import FluidModel, FSIProblem, InletProfile

    mesh = cylinder_mesh(h, upstream, downstream, blockage) if mesh is None else mesh
    return FSIProblem(mesh, FluidModel(1.0, 1.5 / re_max), None, InletProfile("parabolic", 1.0),
                      walls="no-slip", outlet="do-nothing")


def steady_state(pr, x0: np.ndarray | None = None, tol: float = 1e-11) -> np.ndarray:
    """The steady solution of an FSIProblem by Newton's method (from ``x0`` or rest)."""
    from streamer.solvers.newton import NewtonSolver

    pr.static = True
    try:
        fun = lambda x, j: pr.residual_and_jacobian(x, None, None, jacobian=j)  # noqa: E731
        start = pr.apply_dirichlet(np.zeros(pr.ndofs) if x0 is None else x0, None)
        x, rep = NewtonSolver("scipy", tol=tol, maxit=40, reuse=False).solve(fun, start, pr.free, pr.step_norm)
    finally:
        pr.static = False
    if not rep.converged:
        raise RuntimeError(f"steady state did not converge: {rep.reason}")
    return x


def leading_mode(pr, x: np.ndarray, shift: complex, k: int = 6) -> st.Eigenpairs:
    """The ``k`` eigenpairs of the problem linearised about ``x`` nearest ``shift``."""
    L, M = st.fsi_operators(pr, x)
    return st.leading_eigenpairs(L, M, shift=shift, k=k)


def kick_run(pr, x: np.ndarray, sigma: complex, steps_per_period: int = 50, periods: float = 12,
             amplitude: float = 1e-6, fit_window: float = 0.4) -> dict:
    """A BDF2 run from x plus a transverse-velocity kick (a Gaussian one diameter behind the body's
    centre, ``amplitude`` times the mean inflow speed), Δt = T/steps_per_period with T = 2π/Im σ,
    for ``periods`` periods; the transverse velocity 3 D behind the body is fitted (Prony, order
    6, over the last ``fit_window`` of the run) and the fitted eigenvalue with the largest
    contribution to the signal is returned (``fitted``) with Δt and the samples."""
    from streamer.solvers.newton import NewtonSolver
    from streamer.solvers.stepping import State, time_steps

    T = 2 * np.pi / abs(sigma.imag)
    dt = T / steps_per_period
    X, Y = pr.doflocs
    bnd = pr.mesh.boundaries["head_surface"]
    pts = pr.mesh.p[:, pr.mesh.facets[:, bnd].ravel()]
    xc, yc = pts.mean(axis=1)
    D = float(np.ptp(pts[1]))
    kick = np.zeros(pr.ndofs)
    kick[pr.index(1, np.arange(pr.N2))] = amplitude * pr.inlet.mean_velocity * np.exp(
        -((X - xc - D) ** 2 + (Y - yc) ** 2) / D**2)
    x0 = pr.apply_dirichlet(x + kick, 0.0)
    probe = int(pr.index(1, np.array([pr.nearest_dof((xc + 3 * D, yc))]))[0])
    ys = [x0[probe] - x[probe]]
    for s in time_steps(pr, State(0.0, x0, dt), periods * T, dt, newton=NewtonSolver("scipy", tol=1e-11)):
        ys.append(s.x[probe] - x[probe])
    ys = np.array(ys)
    w = ys[int(len(ys) * (1 - fit_window)):]
    modes = st.fit_modes(w, dt, order=6)
    # each fitted mode's contribution to the window (least-squares amplitudes)
    n = np.arange(w.size)
    V = np.exp(np.outer(n * dt, modes))
    c, *_ = np.linalg.lstsq(V, w.astype(complex), rcond=None)
    weight = np.linalg.norm(V * c, axis=0)
    osc = modes.imag > 0
    best = modes[osc][np.argmax(weight[osc])]
    return {"fitted": complex(best), "dt": dt, "modes": modes, "samples": ys,
            "amplitude_end": float(np.max(np.abs(ys[-steps_per_period:])))}


def hopf_confined_cylinder(h: float = 0.5, upstream: float = 6.0, downstream: float = 20.0,
                           re0: float = 60.0, re1: float = 80.0) -> dict:
    """The Hopf point of the confined cylinder: secant on the leading growth rate in Re
    (the steady state continued from the previous Re). Returns Re_c, St_c = f D/U_max, unknowns."""
    state = {"x": None}
    n = {}
    mesh = cylinder_mesh(h, upstream, downstream)

    def growth(re):
        pr = confined_cylinder(re, mesh=mesh)
        state["x"] = steady_state(pr, state["x"])
        ep = leading_mode(pr, state["x"], shift=1j * 2 * np.pi * 0.16, k=4)
        n["unknowns"] = int(pr.free.size)
        return ep.values[ep.leading()]

    re_c, hist = st.neutral_point(growth, re0, re1, rtol=1e-4)
    sigma = hist[-1][1]
    return {"re_c": re_c, "strouhal_max": float(sigma.imag / (2 * np.pi) / 1.5),
            "history": [(p, s.real, s.imag) for p, s in hist], **n,
            "h": h, "upstream": upstream, "downstream": downstream}


# ---------------------------------------------------------------------- the streamer
def streamer_case(case: str, h: float, u0: float = 0.4, extra: list[str] | None = None):
    """(model, steady state) of one streamer case on the quick FSI mesh of surface size ``h``:
    "head" (the head alone, rigid), "rigid" (the streamer held rigid), "fsi" (the elastic tail,
    linearised about its static equilibrium in the steady flow)."""
    from streamer.fsi_model import build_fsi_model
    from streamer.scene import load_scene

    sets = [f"numerics.mesh.interface_size={h!r}", f"numerics.mesh.biofilm_size={h!r}",
            f"numerics.mesh.wake_size={2 * h!r}", f"numerics.mesh.far_size={6.25 * h!r}",
            f"boundaries.inlet.velocity={u0!r}"] + list(extra or [])
    if case == "head":
        scene = load_scene("rigid-unsteady", sets + ["geometry.tail.shape=none"])
    elif case == "rigid":
        scene = load_scene("rigid-unsteady", sets)
    elif case == "fsi":
        scene = load_scene("standard", sets)
    else:
        raise ValueError(f"streamer_case: case {case!r} is not 'head', 'rigid' or 'fsi'")
    model = build_fsi_model(scene)
    x = model.steady_rigid_flow()
    if model.problem.moving:
        x = steady_state(model.problem, x, tol=1e-10)
    return model, x


def describe(model, ep: st.Eigenpairs) -> list[dict]:
    """Rows of the eigenpairs: growth rate, frequency, residual, the solid's share of the mode's
    kinetic energy and the tip's transverse displacement per unit of the mode's largest entry."""
    pr = model.problem
    rows = []
    for i, r in enumerate(ep.table()):
        v = st.full_vector(pr, ep.vectors[:, i])
        sh = st.kinetic_energy_shares(pr, v)
        r = dict(r, solid_energy_share=float(sh.get("solid", 0.0)))
        if pr.moving:
            r["tip_uy_per_max"] = float(abs(v[pr.index(3, np.array([model.tip_dof]))[0]]) / np.abs(v).max())
        rows.append(r)
    return rows


def spectrum(model, x, shifts_hz, k: int = 8) -> list[dict]:
    """The eigenpairs near each shift i 2π f (duplicates merged), by growth rate."""
    L, M = st.fsi_operators(model.problem, x)
    rows = []
    for f in shifts_hz:
        for r in describe(model, st.leading_eigenpairs(L, M, shift=1j * 2 * np.pi * f, k=k)):
            if r["frequency"] < 0 or any(abs(r["growth_rate"] - q["growth_rate"]) < 1e-6 * abs(q["growth_rate"]) + 1e-9
                                          and abs(r["frequency"] - q["frequency"]) < 1e-6 * abs(q["frequency"]) + 1e-9
                                          for q in rows):
                continue
            rows.append(r)
    return sorted(rows, key=lambda r: -r["growth_rate"])


def follow_mode(h: float, values: list[float], sets_of, sigma0: complex, k: int = 4) -> list[dict]:
    """An eigenvalue of the coupled streamer followed through a parameter in small steps:
    ``sets_of(value)`` gives the scene overrides at that value (u0 or E; the mesh, the same at
    every value, is made once and the steady state continued from the previous value). At each
    value the eigenvalue nearest the linear extrapolation of the last two (``sigma0`` at the first
    value) is taken; ``confidence`` = (distance to the second nearest) / (distance to the taken
    one): well above 1 when the pick is unambiguous."""
    from streamer.fsi_model import build_fsi_model, fsi_problem_of
    from streamer.scene import load_scene

    def scene_at(val):
        return load_scene("standard", [f"numerics.mesh.interface_size={h!r}", f"numerics.mesh.biofilm_size={h!r}",
                                       f"numerics.mesh.wake_size={2 * h!r}", f"numerics.mesh.far_size={6.25 * h!r}"]
                          + sets_of(val))

    model = build_fsi_model(scene_at(values[0]))
    x = model.steady_rigid_flow()
    out, sig = [], []
    for val in values:
        pr = fsi_problem_of(scene_at(val), model.mesh)
        model.problem = pr
        x = steady_state(pr, x, tol=1e-10)
        L, M = st.fsi_operators(pr, x)
        if not sig:
            pred = sigma0
        elif len(sig) == 1:
            pred = sig[-1]
        else:
            pred = sig[-1] + (sig[-1] - sig[-2]) * ((val - out[-1]["value"]) / (out[-1]["value"] - out[-2]["value"]))
        ep = st.leading_eigenpairs(L, M, shift=pred, k=k)
        d = np.abs(ep.values - pred)
        order = np.argsort(d)
        i = int(order[0])
        conf = float(d[order[1]] / max(d[i], 1e-300)) if d.size > 1 else float("inf")
        one = st.Eigenpairs(ep.values[i:i + 1], ep.vectors[:, i:i + 1], ep.residuals[i:i + 1],
                            ep.relative_residuals[i:i + 1], ep.shift)
        row = describe(model, one)[0]
        sig.append(ep.values[i])
        out.append({"value": float(val), "confidence": conf, **row})
        print(f"  {val:g}: f = {row['frequency']:.2f} Hz, γ = {row['growth_rate']:.2f} 1/s, "
              f"solid share {row['solid_energy_share']:.2e}, confidence {conf:.1f}", flush=True)
    return out


# ---------------------------------------------------------------------- study
def run(quick: bool, h: float) -> dict:
    t0 = time.perf_counter()
    res: dict = {"h": h}
    levels = [(0.5, 4.0, 12.0), (0.5, 6.0, 20.0)] + ([] if quick else [(0.35, 6.0, 20.0), (0.5, 8.0, 30.0)])
    res["hopf"] = []
    for hh, up, down in levels:
        r = hopf_confined_cylinder(hh, up, down)
        r.pop("history")
        res["hopf"].append(r)
        print(f"Hopf: h = {hh}, {up:g} D / {down:g} D: Re_c = {r['re_c']:.3f}, St = {r['strouhal_max']:.4f}", flush=True)
    pr = confined_cylinder(90.0, 0.5, 4.0, 12.0)
    x = steady_state(pr)
    ep = leading_mode(pr, x, 1j * 2 * np.pi * 0.16)
    sigma = ep.values[ep.leading()]
    kr = kick_run(pr, x, sigma, steps_per_period=50, periods=12)
    pred = st.discrete_eigenvalue(sigma, kr["dt"])
    res["kick"] = {"re_max": 90.0, "sigma": [sigma.real, sigma.imag], "fitted": [kr["fitted"].real, kr["fitted"].imag],
                   "bdf2_predicted": [pred.real, pred.imag], "dt": kr["dt"]}
    print(f"kick run: σ = {sigma:.5f}, fitted {kr['fitted']:.5f}, BDF2-predicted {pred:.5f}", flush=True)
    cases = {}
    for case, shifts in (("head", (170.0, 230.0)), ("rigid", (150.0, 250.0)), ("fsi", (100.0, 200.0))):
        model, x = streamer_case(case, h, 0.4)
        rows = spectrum(model, x, shifts)
        cases[case] = {"unknowns": int(model.problem.free.size), "modes": rows[:8]}
        lead = rows[0]
        print(f"{case}: leading f = {lead['frequency']:.1f} Hz, γ = {lead['growth_rate']:.1f} 1/s", flush=True)
    res["streamer"] = cases
    # the coupled eigenvalue against a BDF2 run of the nonlinear FSI problem from a small kick
    model, x = streamer_case("fsi", h, 0.4)
    lead = cases["fsi"]["modes"][0]
    sigma = complex(lead["growth_rate"], 2 * np.pi * lead["frequency"])
    kr = kick_run(model.problem, x, sigma, steps_per_period=50, periods=12)
    pred = st.discrete_eigenvalue(sigma, kr["dt"])
    res["fsi_kick"] = {"u0": 0.4, "sigma": [sigma.real, sigma.imag], "fitted": [kr["fitted"].real, kr["fitted"].imag],
                       "bdf2_predicted": [pred.real, pred.imag], "dt": kr["dt"]}
    print(f"coupled kick run: σ = {sigma:.4f}, fitted {kr['fitted']:.4f}, BDF2-predicted {pred:.4f}", flush=True)
    # the unstable coupled mode followed to a slower flow (u0 → 0.05 m/s: the tail's wet modes)
    # and to a stiffer tail (E → 10 E: a tail mode's frequency grows as √E, a wake mode's tends
    # to one of the rigid streamer's)
    lead = cases["fsi"]["modes"][0]
    sigma0 = complex(lead["growth_rate"], 2 * np.pi * lead["frequency"])
    n_u = 15 if quick else 29
    speeds = [float(v) for v in np.round(np.linspace(0.4, 0.05, n_u), 6)]
    print("the unstable mode followed in u0 [m/s]:", flush=True)
    res["speed_branch"] = follow_mode(h, speeds, lambda u: [f"boundaries.inlet.velocity={u!r}"], sigma0)
    n_e = 13 if quick else 25
    stiff = [float(v) for v in np.round(4000.0 * np.geomspace(1.0, 10.0, n_e), 3)]
    print("the unstable mode followed in E [Pa]:", flush=True)
    res["stiffness_branch"] = follow_mode(h, stiff, lambda E: [f"materials.biofilm.youngs_modulus={E!r}"], sigma0)
    res["seconds"] = time.perf_counter() - t0
    return res


def _growth_time(g: float) -> str:
    """1/γ in ms for a growing mode, a dash for a decaying one."""
    return f"{1e3 / g:.2f}" if g > 0 else "—"


def markdown(res: dict, command: str) -> str:
    L = [f"Made by `{command}`.", "",
         "**The Hopf point of the confined cylinder** (blockage 0.2, Poiseuille inflow, Re = U_max D/ν; "
         f"Sahin & Owens 2004: Re_c = {SAHIN_OWENS_RE_C})", "",
         "| far h / D | upstream / downstream [D] | unknowns | Re_c | St_c = f D/U_max | Re_c / reference − 1 |",
         "|---|---|---|---|---|---|"]
    for r in res["hopf"]:
        L.append(f"| {r['h']:g} | {r['upstream']:g} / {r['downstream']:g} | {r['unknowns']} | {r['re_c']:.3f} | "
                 f"{r['strouhal_max']:.4f} | {100 * (r['re_c'] / SAHIN_OWENS_RE_C - 1):+.2f} % |")
    k = res["kick"]
    s, fi, pb = complex(*k["sigma"]), complex(*k["fitted"]), complex(*k["bdf2_predicted"])
    L += ["", f"**Eigenvalue against a kicked time run** (Re = {k['re_max']:g}, BDF2, Δt = {k['dt']:.4g}): "
          f"σ = {s.real:.5f} + {s.imag:.5f} i; the run's fit {fi.real:.5f} + {fi.imag:.5f} i "
          f"(growth {100 * (fi.real / s.real - 1):+.2f} %, frequency {100 * (fi.imag / s.imag - 1):+.3f} %); "
          f"σ through the BDF2 map: {pb.real:.5f} + {pb.imag:.5f} i.", "",
          ]
    if "fsi_kick" in res:
        k = res["fsi_kick"]
        s, fi, pb = complex(*k["sigma"]), complex(*k["fitted"]), complex(*k["bdf2_predicted"])
        L += [f"**The coupled eigenvalue against a kicked FSI run** (the streamer at u0 = 0.4 m/s, BDF2, "
              f"Δt = {k['dt']:.4g} s, a kick of 1e-6 u0): σ = {s.real:.3f} + {s.imag:.3f} i; the run's fit {fi.real:.3f} + "
              f"{fi.imag:.3f} i (growth {100 * (fi.real / s.real - 1):+.2f} %, frequency {100 * (fi.imag / s.imag - 1):+.3f} %); "
              f"σ through the BDF2 map: {pb.real:.3f} + {pb.imag:.3f} i (the scheme's damping).", ""]
    L += [f"**The streamer at u0 = 0.4 m/s** (quick FSI mesh, {res['h']:g} m on the surface; measured: head alone "
          f"{HEAD_ALONE_HZ} Hz, elastic tail {TAIL_FLUTTER_HZ} Hz, paper's onset ≈ {PAPER_ONSET_S} s)", "",
          "| case | unknowns | f [Hz] | γ [1/s] | 1/γ [ms] | solid share of kinetic energy | rel. residual |",
          "|---|---|---|---|---|---|---|"]
    for case, label in (("head", "head alone"), ("rigid", "streamer held rigid"), ("fsi", "elastic tail (coupled)")):
        c = res["streamer"][case]
        for j, r in enumerate(c["modes"][:3]):
            L.append(f"| {label if j == 0 else ''} | {c['unknowns'] if j == 0 else ''} | {r['frequency']:.1f} | "
                     f"{r['growth_rate']:.1f} | {_growth_time(r['growth_rate'])} | "
                     f"{r['solid_energy_share']:.2e} | "
                     f"{r['relative_residual']:.0e} |")
    L += ["", "The head alone's leading eigenvalue is that of its steady (unstable) base flow: its frequency "
          "is known to fall below the saturated shedding's well above the onset (Barkley 2006, EPL 75, 750: the "
          "time-mean flow, not the base flow, carries the shedding frequency), so 166.6 Hz is not expected to "
          f"equal the measured {HEAD_ALONE_HZ} Hz. The coupled mode grows slowly (γ ≪ |σ|), near its own "
          "threshold, where a limit cycle's frequency is close to the linear one (the Hopf normal form).", ""]
    L += ["", f"**Onset from a seed.** A mode of growth rate γ grows from a seed ε (of its saturated amplitude) to "
          f"saturation in t = ln(1/ε)/γ. The paper's onset of ≈ {PAPER_ONSET_S} s asks for ε = exp(−γ · {PAPER_ONSET_S} s):", "",
          "| leading mode | γ [1/s] | t for ε = 1e-3 / 1e-6 / 1e-9 [s] | ε for the paper's 0.08 s |", "|---|---|---|---|"]
    for case, label in (("head", "head alone"), ("fsi", "elastic tail (coupled)")):
        g = res["streamer"][case]["modes"][0]["growth_rate"]
        if g > 0:
            ts = " / ".join(f"{np.log(10.0 ** e) / g:.3f}" for e in (3, 6, 9))
            L.append(f"| {label} ({res['streamer'][case]['modes'][0]['frequency']:.1f} Hz) | {g:.1f} | {ts} | "
                     f"{np.exp(-g * PAPER_ONSET_S):.1e} |")
    for key, title, unit in (("speed_branch", "The unstable mode followed to a slower flow (E = 4000 Pa)", "u0 [m/s]"),
                             ("stiffness_branch", "The unstable mode followed to a stiffer tail (u0 = 0.4 m/s; a tail "
                              "mode's f grows as √E, a wake mode's does not)", "E [Pa]")):
        L += ["", f"**{title}**", "",
              f"| {unit} | f [Hz] | γ [1/s] | solid share | tip u_y / max entry | pick confidence |",
              "|---|---|---|---|---|---|"]
        for r in res.get(key, []):
            L.append(f"| {r['value']:g} | {r['frequency']:.2f} | {r['growth_rate']:.2f} | {r['solid_energy_share']:.2e} | "
                     f"{r.get('tip_uy_per_max', float('nan')):.2e} | {r['confidence']:.1f} |")
    L += _reading(res)
    return "\n".join(L) + "\n"


def _crossing(rows: list[dict]) -> float | None:
    """The parameter where γ changes sign along a branch (linear interpolation), or None."""
    for a, b in zip(rows, rows[1:]):
        if a["growth_rate"] * b["growth_rate"] < 0:
            w = a["growth_rate"] / (a["growth_rate"] - b["growth_rate"])
            return a["value"] + w * (b["value"] - a["value"])
    return None


def _reading(res: dict) -> list[str]:
    """What the branches say of the unstable coupled mode (numbers from the tables above)."""
    sb, eb = res.get("speed_branch", []), res.get("stiffness_branch", [])
    if not sb or not eb:
        return []
    low, hi = sb[-1], eb[-1]
    uc, ec = _crossing(sb), _crossing(eb)
    conf = min(r["confidence"] for r in sb[1:] + eb[1:])
    ratio = hi["frequency"] / eb[-2]["frequency"]
    root = np.sqrt(hi["value"] / eb[-2]["value"])
    tail = low["solid_energy_share"] > 0.05 and abs(ratio / root - 1) < 0.1
    out = ["", "**Reading.** Followed to u0 = {:g} m/s the unstable mode becomes a mode with {:.0f} % of its kinetic "
           "energy in the solid at {:.1f} Hz; followed to E = {:g} Pa its frequency grows by {:.3f} over the last step "
           "where √E grows by {:.3f}. The smallest pick confidence along both branches is {:.1f}.".format(
               low["value"], 100 * low["solid_energy_share"], low["frequency"], hi["value"], ratio, root, conf)]
    if uc is not None:
        out[-1] += f" The mode is neutral at u0 ≈ {uc:.3f} m/s (E = 4000 Pa)"
        out[-1] += f" and at E ≈ {ec:.0f} Pa (u0 = 0.4 m/s)." if ec is not None else "."
    out[-1] += (" So it is the tail's own (wet bending) mode that the flow destabilises: flutter, not the wake mode "
                "of the head (which the rigid tail keeps stable)." if tail else
                " The branches do not identify it as a mode of the tail.")
    return out


def main(argv: list[str] | None = None) -> int:
    from verification.outputs import command_line

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="two Hopf meshes, 15 speeds and 13 stiffnesses")
    ap.add_argument("--h", type=float, default=4e-5, help="streamer FSI mesh size on the surface [m]")
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT)
    ap.add_argument("--render", type=Path, help="rewrite the table from DIR/stability.json")
    a = ap.parse_args(argv)
    command = command_line("verification.stability_study", argv)
    if a.render:
        res = json.loads((a.render / "stability.json").read_text())
        (a.render / "stability.md").write_text(markdown(res, res["command"]))
        print(markdown(res, res["command"]))
        return 0
    res = run(a.quick, a.h)
    res["command"] = command
    a.out.mkdir(parents=True, exist_ok=True)
    (a.out / "stability.json").write_text(json.dumps(res, indent=1, default=float))
    (a.out / "stability.md").write_text(markdown(res, command))
    print(markdown(res, command))
    return 0


if __name__ == "__main__":
    sys.exit(main())
