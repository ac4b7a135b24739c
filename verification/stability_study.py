"""Linear stability of the steady flow and the steady FSI state (issue 25, item 2).

    python -m verification.stability_study [--quick] [--h 4e-5] [--out lessons/verification/generated/stability]

The leading eigenvalues σ = γ + i 2π f of M dx/dt = L x linearised about a steady state
(:mod:`streamer.stability`: shift-invert Arnoldi on the problem's own Jacobian and the mass matrix
of its time terms), for

1. **the confined cylinder** (blockage D/H = 0.2, Poiseuille inflow, no-slip walls, do-nothing
   outlet; lengths in D, U_mean = 1, Re = U_max D/ν): the Hopf point Re_c against Sahin & Owens
   (2004) on three meshes, and one time run from a small kick against the eigenvalue;
2. **the streamer** (the ``standard`` scene's geometry and materials, u0 = 0.4 m/s, on the quick
   FSI mesh: 40 µm on the surface unless ``--h``): the head alone (``geometry.tail.shape =
   none``), the streamer held rigid (``rigid-unsteady``), and the coupled FSI problem linearised
   about its steady (static) equilibrium — at u0 = 0.4 m/s and at small u0 (the tail's wet modes).
   For each mode: f, γ, the growth time 1/γ, and the share of its kinetic energy in the solid; a
   mode is called "tail" when the solid holds more of its kinetic energy than it holds of the
   fluid+solid area near the body... in practice the share is reported and the label is only a
   reading of it (see the table).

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
#: the confined cylinder at blockage 0.2 (their linear stability analysis)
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
