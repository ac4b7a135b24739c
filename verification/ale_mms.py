"""Stage 4b verification: transport on a moving mesh against manufactured solutions.

The mesh of the unit square moves with the prescribed motion

    d(X, t) = A sin(πX) sin(πY) sin(2πt/T_m) (1, 0.6)      (zero on the boundary)

applied to its geometry nodes (vertices for straight P1 geometry; vertices and edge nodes for
curved P2 geometry, whose elements then really curve). A manufactured field c(x, t) of the
*physical* coordinates solves ∂c/∂t + b·∇c − D Δc + R(c) = f; on the moving mesh the solver sees
∂c/∂t|_χ + (b − w)·∇c − D Δc + R(c) = f, so the source does not depend on the motion and any error
the motion introduces shows. Three checks:

* **space**: a smooth convection–diffusion–Monod field, Δt small, h halved → L² order p + 1;
* **time**: a field quadratic in space, which P2 on straight elements represents exactly, so the
  error is the time integrator's alone: Δt halved → order 2 (BDF2);
* **constants** (the geometric conservation law of the non-conservative form): c ≡ 1 stays 1 to
  round-off under the motion.

``python -m verification.ale_mms`` prints the tables and writes
``lessons/verification/generated/stage4b_mms.{md,json}``.
"""

from __future__ import annotations

import json
import logging
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from skfem import MeshTri

from streamer.physics.ale_transport import ALETransport
from streamer.physics.kinetics import Kinetics

from . import mms
from .convergence import observed_order

log = logging.getLogger(__name__)

#: the smooth field of the space study (convection–diffusion–Monod, every term active)
SPACE_FIELD = "0.5 + 0.3*sin(pi*x)*cos(pi*y)*exp(-t) + 0.1*x*y*sin(2*pi*t)"
#: quadratic in space, not polynomial in time: P2 is exact in space, BDF2 is not in time
TIME_FIELD = "(1 + 0.5*sin(2*t) + 0.3*t) * (0.5 + x**2 + x*y - 0.3*y**2)"


@dataclass(frozen=True)
class Motion:
    """The prescribed mesh motion: amplitude A [length] and period T_m [time]."""

    amplitude: float = 0.06
    period: float = 1.0

    def displacement(self, X: np.ndarray, t: float) -> np.ndarray:
        s = self.amplitude * np.sin(np.pi * X[0]) * np.sin(np.pi * X[1]) * math.sin(2 * math.pi * t / self.period)
        return np.array([s, 0.6 * s])


def square_mesh(n: int, curved: bool):
    """The unit square, n × n cells split in two, boundary "boundary" (P2 geometry if curved)."""
    from skfem.mesh import MeshTri2

    m = MeshTri.init_tensor(np.linspace(0, 1, n + 1), np.linspace(0, 1, n + 1))
    if curved:
        m = MeshTri2.from_mesh(m)
    return m.with_boundaries({"boundary": lambda x: np.ones(x.shape[1], dtype=bool)})


def manufactured(field: str, D: float = 0.05, velocity=(1.0, 0.5), k: float = 1.0, K: float = 0.3):
    return mms.manufacture(field, 2, D=D, velocity=velocity, reaction=("monod", {"k": k, "K": K}),
                           transient=True, name="ale", check_positive=True)


def run(ms, n: int, order: int, dt: float, t_end: float, motion: Motion | None, curved: bool,
        supg: bool = True, form: str = "convective") -> dict:
    """Solve on the moving n × n mesh to ``t_end``; L² and max errors at t_end (deformed mesh)."""
    mesh = square_mesh(n, curved)
    kin = Kinetics("monod", ms.reaction_params["k"], ms.reaction_params["K"])
    tr = ALETransport(mesh, order=order, diffusivity=ms.D, kinetics=kin,
                      dirichlet={"boundary": lambda x, t: ms.c(x, t)}, time_dependent_dirichlet=True,
                      source=lambda x, t: ms.source(x, t), supg=supg, tol=1e-12, form=form)
    X = tr.nodes0
    dof0 = tr.reference.basis.doflocs
    state = tr.initial_state(ms.c(dof0, 0.0), dt=dt)
    steps = int(round(t_end / dt))
    t0 = time.perf_counter()
    pr = tr.reference
    for _ in range(steps):
        t_new = state.t + dt
        d = motion.displacement(X, t_new) if motion else np.zeros_like(X)
        state, pr, _ = tr.step(state, dt, d, lambda x, t: ms.velocity(x, t))
    c = tr.split(state.x)[0]
    b = pr.basis
    err = b.interpolate(c) - ms.c(np.asarray(b.global_coordinates()), state.t)
    l2 = float(np.sqrt(np.sum(err**2 * b.dx)))
    ref = float(np.sqrt(np.sum(ms.c(np.asarray(b.global_coordinates()), state.t) ** 2 * b.dx)))
    return {"n": n, "h": 1.0 / n, "order": order, "dt": dt, "steps": steps, "curved": curved, "form": form,
            "l2": l2, "l2_relative": l2 / ref, "wall_s": time.perf_counter() - t0}


def space_study(order: int, ns=(8, 16, 32), dt: float = 2.5e-3, t_end: float = 0.1,
                curved: bool = True, motion: Motion = Motion(), form: str = "convective") -> dict:
    ms = manufactured(SPACE_FIELD)
    rows = [run(ms, n, order, dt, t_end, motion, curved, form=form) for n in ns]
    h = [r["h"] for r in rows]
    e = [r["l2"] for r in rows]
    return {"kind": "space", "element_order": order, "curved": curved, "form": form, "rows": rows,
            "observed_order": observed_order(h, e), "expected_order": order + 1}


def time_study(dts=(0.04, 0.02, 0.01), n: int = 4, t_end: float = 0.4, motion: Motion = Motion(),
               form: str = "convective") -> dict:
    ms = manufactured(TIME_FIELD)
    rows = [run(ms, n, 2, dt, t_end, motion, curved=False, form=form) for dt in dts]
    return {"kind": "time", "element_order": 2, "curved": False, "form": form, "rows": rows,
            "observed_order": observed_order([r["dt"] for r in rows], [r["l2"] for r in rows]),
            "expected_order": 2}


def constant_check(n: int = 8, dt: float = 0.05, steps: int = 10, curved: bool = True,
                   motion: Motion = Motion(amplitude=0.1), form: str = "convective") -> float:
    """max |c − 1| after ``steps`` steps of c ≡ 1 on the moving mesh (convection, no reaction)."""
    mesh = square_mesh(n, curved)
    tr = ALETransport(mesh, order=2, diffusivity=0.01, dirichlet={"boundary": 1.0}, tol=1e-13,
                      shock_capturing=True, form=form)
    state = tr.initial_state(np.ones(tr.ndofs), dt=dt)
    for _ in range(steps):
        d = motion.displacement(tr.nodes0, state.t + dt)
        state, _, _ = tr.step(state, dt, d, lambda x, t: np.array([1.0 + 0 * x[0], 0.5 + 0 * x[1]]))
    return float(np.max(np.abs(tr.split(state.x)[0] - 1.0)))


def table(studies: list[dict]) -> str:
    """The studies as one Markdown table (levels, L² errors, observed and expected order)."""
    lines = ["| study | element | geometry | levels | errors (L²) | observed order | expected |",
             "|---|---|---|---|---|---|---|"]
    for s in studies:
        lev = ", ".join(f"h = 1/{r['n']}" if s["kind"] == "space" else f"Δt = {r['dt']:g}" for r in s["rows"])
        errs = ", ".join(f"{r['l2']:.2e}" for r in s["rows"])
        lines.append(f"| {s['kind']} | P{s['element_order']} | {'curved P2' if s['curved'] else 'straight'} "
                     f"| {lev} | {errs} | {s['observed_order']:.2f} | {s['expected_order']} |")
    return "\n".join(lines)


def main() -> None:
    logging.basicConfig(level=logging.WARNING)
    out = {"motion": {"amplitude": Motion().amplitude, "period": Motion().period},
           "studies": [space_study(1), space_study(2), time_study()],
           "constant_max_error": constant_check()}
    table_md = table(out["studies"])
    print(table_md)
    print(f"c ≡ 1 under the motion: max |c − 1| = {out['constant_max_error']:.1e}")
    d = Path("lessons/verification/generated")
    d.mkdir(parents=True, exist_ok=True)
    (d / "stage4b_mms.json").write_text(json.dumps(out, indent=1))
    (d / "stage4b_mms.md").write_text(
        "<!-- generated by python -m verification.ale_mms -->\n\n" + table_md
        + f"\n\nA uniform field c ≡ 1 under the same motion (P2, curved, shock capturing on): "
        f"max |c − 1| = {out['constant_max_error']:.1e} after 10 steps.\n")


if __name__ == "__main__":
    main()
