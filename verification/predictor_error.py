"""How far Newton's initial guess is from each converged FSI step, field by field (JSON).

    python -m verification.predictor_error --from RUN [--level quick|documented] [--steps 8]
        [--scheme generalized-alpha] [--rho 0.5] [--dt 4e-4] [--mesh-motion-radius R] [--newton-tol TOL]
        [--out lessons/verification/generated/bench]

Steps the standard streamer from the checkpoint of ``RUN`` (a ``streamer run standard`` at the
level's mesh, as for ``verification.bench_fsi --from``) with a tight Newton tolerance and, for each
step, compares the converged state with the guesses a step could start from: the solver's own
(:func:`streamer.solvers.stepping.predict`: the quadratic through x_{n−1} and x_n with slope
∂_t x_n), x_n itself, the linear extrapolation through x_{n−1} and x_n, x_n + Δt ∂_t x_n and,
once two periods of the tip's motion have been stepped, the previous cycle's step
(:class:`streamer.solvers.stepping.CyclePredictor`, ``numerics.fsi.predictor = "cycle"``; row
``predict_where_cycle``: the solver's own guess over the same steps).
Each error is max|guess − x_{n+1}| / max|x_{n+1}| for the velocity v, the displacement u and the
pressure p. Writes ``predictor_error_<level>_<scheme>_dt<Δt>.json``. A large error here is why a long step needs many
Newton iterations (the time scheme page).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from streamer.io import write_json

GUESSES = ("predict", "x_n", "linear", "taylor", "cycle")


def guesses(state, dt: float, cycle=None) -> dict[str, np.ndarray]:
    """The candidate initial guesses for x(t_n + dt) from ``state`` (``cycle``: a
    :class:`~streamer.solvers.stepping.CyclePredictor` that has seen the run up to ``state``)."""
    from streamer.solvers.stepping import predict, time_derivative

    out = {"predict": predict(state, dt), "x_n": state.x}
    if state.previous is not None:
        t_prev, x_prev = state.previous
        out["linear"] = state.x + (state.x - x_prev) * (dt / (state.t - t_prev))
    xdot = time_derivative(state)
    if xdot is not None:
        out["taylor"] = state.x + dt * xdot
    guess = cycle.cycle_guess(state, dt) if cycle is not None else None
    if guess is not None:
        out["cycle"] = guess
    return out


def run(start_from: Path, level: str = "quick", steps: int = 8, scheme: str = "generalized-alpha",
        rho_inf: float = 0.5, dt: float = 4e-4, radius: float | None = None,
        newton_tol: float | None = None) -> dict:
    from streamer.fsi_model import build_fsi_model
    from streamer.scene import load_scene
    from streamer.solvers.newton import NewtonSolver
    from streamer.solvers.stepping import CyclePredictor, time_steps

    from .bench_fsi import LEVELS, _time_sets, checkpoint_state

    level_sets = dict(LEVELS["standard"][level])
    if radius is not None:  # the run's own keys, so that its checkpoint is recognised
        level_sets["numerics.fsi.mesh_motion_radius"] = radius
    if newton_tol is not None:
        level_sets["numerics.fsi.newton_tol"] = newton_tol
    sets = level_sets | _time_sets(scheme, rho_inf if scheme == "generalized-alpha" else None, dt)
    sc = load_scene("standard", [f"{k}={v}" for k, v in sets.items()])
    state = checkpoint_state(start_from, "standard", level, sc, level_sets)
    model = build_fsi_model(sc)
    pr = model.problem
    newton = NewtonSolver(sc.numerics.linear_solver, tol=1e-9, maxit=30)
    rows, prev = [], state
    cycle = CyclePredictor(model.cycle_signal())
    cycle.observe(state)
    for new in time_steps(pr, state, state.t + steps * dt, dt, newton=newton, scheme=scheme,
                          rho_inf=rho_inf):
        cur = pr.split(new.x)
        row = {"t": new.t, "newton_iterations": new.info.get("newton_iterations")}
        for name, g in guesses(prev, new.t - prev.t, cycle).items():
            err = pr.split(g - new.x)
            row[name] = {f: float(np.max(np.abs(err[f])) / max(np.max(np.abs(cur[f])), 1e-300))
                         for f in ("v", "u", "p") if f in err and err[f].size}
        rows.append(row)
        cycle.observe(new)
        row["period_s"] = cycle.period
        prev = new
    summary = {name: {f: [min(r[name][f] for r in rows if name in r), max(r[name][f] for r in rows if name in r)]
                      for f in rows[-1][name]} for name in GUESSES if name in rows[-1]}
    if "cycle" in summary:  # the polynomial guess over the same steps, for comparison
        summary["predict_where_cycle"] = {
            f: [min(r["predict"][f] for r in rows if "cycle" in r), max(r["predict"][f] for r in rows if "cycle" in r)]
            for f in rows[-1]["predict"]}
    return {"level": level, "scheme": scheme, "rho_inf": rho_inf if scheme == "generalized-alpha" else None,
            "dt_s": dt, "steps": len(rows), "start": f"checkpoint at t = {state.t:g} s of {start_from}",
            "unknowns": int(pr.free.size), "error_range": summary, "rows": rows}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--from", dest="start_from", required=True, metavar="RUN")
    ap.add_argument("--level", choices=("quick", "documented"), default="quick")
    ap.add_argument("--steps", type=int, default=8)
    ap.add_argument("--scheme", choices=("bdf2", "generalized-alpha"), default="generalized-alpha")
    ap.add_argument("--rho", type=float, default=0.5)
    ap.add_argument("--dt", type=float, default=4e-4)
    ap.add_argument("--mesh-motion-radius", type=float, default=None, metavar="R",
                    help="the run's numerics.fsi.mesh_motion_radius [m] (default: the scene's)")
    ap.add_argument("--newton-tol", type=float, default=None, metavar="TOL",
                    help="the run's numerics.fsi.newton_tol (this script's own steps converge to 1e-9)")
    ap.add_argument("--out", default="lessons/verification/generated/bench")
    a = ap.parse_args(argv)
    if a.steps < 1 or not a.dt > 0 or not 0 <= a.rho <= 1:
        ap.error(f"--steps {a.steps}, --dt {a.dt:g}, --rho {a.rho:g}: expected steps >= 1, dt > 0, "
                 "rho in [0, 1]")
    res = run(Path(a.start_from), a.level, a.steps, a.scheme, a.rho, a.dt, a.mesh_motion_radius,
              a.newton_tol)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    write_json(out / f"predictor_error_{a.level}_{a.scheme}_dt{a.dt:g}.json", res)
    for name, fields in res["error_range"].items():
        print(f"{name:8s} " + "  ".join(f"{f}: {100 * lo:.2g}-{100 * hi:.2g} %" for f, (lo, hi) in fields.items()))


if __name__ == "__main__":
    main()
