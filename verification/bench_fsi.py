"""Benchmark: where the time of an FSI time step goes (Turek–Hron FSI3 and the standard streamer).

    python -m verification.bench_fsi [--case fsi3|standard] [--level quick|documented]
                                      [--steps 40] [--from RUN_DIR] [--newton cost|ratio|fresh]
                                      [--scheme bdf2|generalized-alpha] [--rho 0.5] [--dt DT]
                                      [--mesh-motion-radius R] [--newton-tol TOL]
                                      [--predictor polynomial|cycle] [--warmup N]
                                      [--out lessons/verification/generated/bench]

Starts from the steady flow past the rigid body at full inflow (no ramp), so that every step is
a developed-flow step, and times ``--steps`` BDF2 steps: residual and Jacobian assembly,
factorisations, back-solves, Newton iterations, observers' diagnostics (forces, det F), and the
seconds of wall time per simulated second. Writes ``bench_fsi_<case>_<level>.json``. The mesh
motion is part of the monolithic system: it has no separate cost. Timings are measurements of
this machine (with whatever else runs on it: the JSON records the load average), not assertions.

``--from RUN_DIR`` starts instead from the checkpoint of a ``streamer run`` of the same case and
level (for example a saturated limit cycle, whose steps take more Newton iterations than the
first steps after the steady start) and writes ``bench_fsi_<case>_<level>_from_checkpoint.json``.
``--newton`` picks the factorisation-reuse rule of the Newton solver: ``cost`` (the default of
every run: chord steps while they are measured to be cheaper), ``ratio`` (a fresh Jacobian after
any step that contracts by less than 10×) or ``fresh`` (a fresh Jacobian at every iteration);
a rule other than ``cost`` is added to the file name. ``--scheme`` and ``--dt`` step with another
time scheme (``numerics.time.scheme``, ρ∞ ``--rho``) or step than the scene's — from a checkpoint
too, which may have been written by either scheme: the state is the same (x_n, x_{n−1}, ∂_t x_n) —
and add ``_<scheme>_dt<Δt>`` to the file name. ``--mesh-motion-radius R`` moves the mesh only
within R [m] of the tail (``numerics.fsi.mesh_motion_radius``; fewer unknowns) and adds ``_R<R>``;
``--newton-tol`` sets ``numerics.fsi.newton_tol`` and adds ``_tol<TOL>``. ``--predictor cycle``
starts each Newton solve from the previous cycle's step (``numerics.fsi.predictor``; adds
``_cycle``), which needs two to three periods of history: ``--warmup N`` steps N times before the
clock starts (adds ``_warm<N>``; the JSON counts how many timed steps each guess started).
"""


from __future__ import annotations

import argparse
import os
import platform
import resource
import time
from pathlib import Path

from streamer.fsi_model import build_fsi_model
from streamer.io import write_json
from streamer.scene import load_scene
from streamer.solvers.newton import NewtonSolver
from streamer.solvers.stepping import time_steps

LEVELS = {
    "fsi3": {"scene": "turek-hron-fsi3",
             "quick": {"numerics.mesh.interface_size": 0.01, "numerics.mesh.biofilm_size": 0.01,
                       "numerics.mesh.wake_size": 0.02, "numerics.mesh.far_size": 0.05,
                       "numerics.time.dt": 0.002},
             "documented": {}},
    "standard": {"scene": "standard",
                 "quick": {"numerics.mesh.interface_size": 4e-5, "numerics.mesh.biofilm_size": 4e-5,
                           "numerics.mesh.wake_size": 8e-5, "numerics.mesh.far_size": 2.5e-4},
                 "documented": {}},
}


#: the Newton solver's reuse rules compared by ``--newton``
NEWTON_RULES = {"cost": {}, "ratio": {"policy": "ratio", "reuse_ratio": 0.1}, "fresh": {"reuse": False}}

def _time_sets(scheme: str | None, rho_inf: float | None, dt: float | None) -> dict:
    out = {}
    if scheme is not None:
        out["numerics.time.scheme"] = f'"{scheme}"'
    if rho_inf is not None:
        out["numerics.time.rho_inf"] = rho_inf
    if dt is not None:
        out["numerics.time.dt"] = dt
    return out


def checkpoint_state(start_from, case: str, level: str, sc, level_sets: dict):
    """The state in the checkpoint of ``start_from``, after checking that the run was made with
    the scene ``sc`` of this case and level (its mesh and physics; the checkpoint's own time
    scheme, read from its ``summary.json``: the state does not depend on which scheme steps
    next). ``level_sets``: the level's settings without the time scheme. SystemExit otherwise."""
    import json

    from streamer.fsi_model import scene_fingerprint
    from streamer.observers import load_checkpoint
    from streamer.scene import scene_from_dict

    spec = LEVELS[case]
    if not (Path(start_from) / "checkpoint.npz").exists():
        raise SystemExit(f"--from {str(start_from)!r} holds no checkpoint.npz; expected the "
                         f"folder of a `streamer run {spec['scene']}` at the {level} level")
    saved, fingerprint, _ = load_checkpoint(start_from)
    summary = Path(start_from) / "summary.json"
    ref = sc
    if summary.exists():
        recorded = json.loads(summary.read_text())["scene"]
        t_rec = recorded["numerics"]["time"]
        ref = load_scene(spec["scene"], [f"{k}={v}" for k, v in (level_sets | _time_sets(
            t_rec.get("scheme", "bdf2"), t_rec.get("rho_inf"), None)).items()])
        if fingerprint != scene_fingerprint(ref):
            # a checkpoint of an older version of the code: its folder's scene, fingerprinted now
            fingerprint = scene_fingerprint(scene_from_dict(recorded))
    if fingerprint != scene_fingerprint(ref):
        raise SystemExit(f"--from {str(start_from)!r} was written by another scene, mesh or "
                         f"physics than {spec['scene']!r} at the {level} level ({spec[level]})")
    return saved


def run(case: str = "fsi3", level: str = "quick", steps: int = 40, start_from: str | None = None,
        newton_rule: str = "cost", scheme: str | None = None, rho_inf: float | None = None,
        dt: float | None = None, radius: float | None = None, newton_tol: float | None = None,
        predictor: str | None = None, warmup: int = 0) -> dict:
    spec = LEVELS[case]
    sets = dict(spec[level])
    if start_from is None:
        sets |= {"boundaries.inlet.ramp": 0.0, "numerics.fsi.start": "steady"}
    if radius is not None:
        sets["numerics.fsi.mesh_motion_radius"] = radius
    if newton_tol is not None:
        sets["numerics.fsi.newton_tol"] = newton_tol
    if predictor is not None:
        sets["numerics.fsi.predictor"] = predictor
    level_sets = dict(sets)
    sets |= _time_sets(scheme, rho_inf, dt)
    sc = load_scene(spec["scene"], [f"{k}={v}" for k, v in sets.items()])
    saved = checkpoint_state(start_from, case, level, sc, level_sets) if start_from is not None else None
    t0 = time.perf_counter()
    model = build_fsi_model(sc)
    t_build = time.perf_counter() - t0
    t0 = time.perf_counter()
    state = model.initial_state() if start_from is None else saved
    t_init = time.perf_counter() - t0
    pr = model.problem
    for k in ("residual", "jacobian", "residual_calls", "jacobian_calls"):
        pr.timings[k] = 0
    nw = NewtonSolver(sc.numerics.linear_solver, tol=sc.numerics.newton_tol, **NEWTON_RULES[newton_rule])
    dt = sc.numerics.dt
    t_diag = 0.0
    t0 = time.perf_counter()
    n = 0
    t_start = t_timed = state.t
    guesses = {"cycle": 0, "polynomial": 0}
    for k, state in enumerate(time_steps(pr, state, t_start + (warmup + steps) * dt, dt, newton=nw,
                                         scheme=sc.numerics.time_scheme, rho_inf=sc.numerics.rho_inf,
                                         predictor=model.predictor())):
        if k < warmup:  # untimed steps (a cycle predictor's history fills)
            if k == warmup - 1:
                for key in pr.timings:
                    pr.timings[key] = 0
                nw.stats = {key: 0 * v for key, v in nw.stats.items()}
                t_timed, t0 = state.t, time.perf_counter()
            continue
        guesses[state.info.get("guess", "polynomial")] += 1
        t1 = time.perf_counter()
        r0 = pr.timings["residual"]
        model.sample(state)
        t_diag += time.perf_counter() - t1
        pr.timings["residual"] = r0  # the forces' residual belongs to the diagnostics here
        n += 1
    wall = time.perf_counter() - t0
    st = nw.stats
    per_step = wall / n
    return {
        "case": case, "level": level, "scene": sc.name, "dt_s": dt, "steps": n,
        "time_scheme": sc.numerics.time_scheme,
        **({"rho_inf": sc.numerics.rho_inf} if sc.numerics.time_scheme == "generalized-alpha" else {}),
        "newton_rule": newton_rule,
        "start": "steady flow, full inflow" if start_from is None else f"checkpoint at t = {t_start:g} s of {start_from}",
        "warmup_steps": warmup, "timed_from_s": t_timed, "predictor": sc.numerics.predictor,
        "steps_from_guess": guesses,
        "unknowns": int(pr.free.size), "elements": int(model.mesh.nelements),
        "wall_s": {"build": t_build, "initial_steady_flow": t_init, "steps_total": wall,
                   "per_step": per_step,
                   "residual_assembly": pr.timings["residual"], "jacobian_assembly": pr.timings["jacobian"],
                   "factorization": st["factorization_s"], "back_solve": st["backsolve_s"],
                   "diagnostics": t_diag,
                   "other": wall - pr.timings["residual"] - pr.timings["jacobian"]
                   - st["factorization_s"] - st["backsolve_s"] - t_diag},
        "counts": {"newton_iterations": st["iterations"], "factorizations": st["factorizations"],
                   "residual_assemblies": pr.timings["residual_calls"],
                   "jacobian_assemblies": pr.timings["jacobian_calls"]},
        "minutes_per_simulated_second": per_step / dt / 60.0,
        "peak_rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
        "machine": {"cpus": os.cpu_count(), "python": platform.python_version(),
                    "load_average_1min": os.getloadavg()[0],
                    "threads": {k: os.environ.get(k) for k in ("OMP_NUM_THREADS", "MKL_NUM_THREADS",
                                                                 "OPENBLAS_NUM_THREADS", "KMP_BLOCKTIME")}},
        "mesh_motion": "inside the monolithic Newton system (no separate solve)",
        "mesh_motion_radius_m": sc.numerics.mesh_motion_radius,
        "newton_tol": sc.numerics.newton_tol,
    }


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", choices=sorted(LEVELS), default="fsi3")
    ap.add_argument("--level", choices=("quick", "documented"), default="quick")
    ap.add_argument("--steps", type=int, default=40)
    ap.add_argument("--from", dest="start_from", default=None, metavar="RUN_DIR",
                    help="start from this run folder's checkpoint (same case and level)")
    ap.add_argument("--newton", choices=sorted(NEWTON_RULES), default="cost",
                    help="the Newton solver's factorisation-reuse rule")
    ap.add_argument("--scheme", choices=("bdf2", "generalized-alpha"), default=None,
                    help="time scheme (default: the scene's)")
    ap.add_argument("--rho", type=float, default=None, help="generalized-alpha: rho_inf")
    ap.add_argument("--dt", type=float, default=None, help="time step [s] (default: the scene's)")
    ap.add_argument("--mesh-motion-radius", type=float, default=None, metavar="R",
                    help="move the mesh only within R [m] of the tail (default: the scene's)")
    ap.add_argument("--newton-tol", type=float, default=None, metavar="TOL",
                    help="relative Newton step tolerance (default: the scene's)")
    ap.add_argument("--predictor", choices=("polynomial", "cycle"), default=None,
                    help="Newton's initial guess (numerics.fsi.predictor; default: the scene's)")
    ap.add_argument("--warmup", type=int, default=0, metavar="N",
                    help="step N times before timing (a cycle predictor needs 2-3 periods)")
    ap.add_argument("--out", default="lessons/verification/generated/bench")
    a = ap.parse_args(argv)
    if a.steps < 1:
        ap.error(f"--steps {a.steps}: must be at least 1")
    if a.warmup < 0:
        ap.error(f"--warmup {a.warmup}: must be at least 0")
    if a.dt is not None and not a.dt > 0:
        ap.error(f"--dt {a.dt}: must be positive")
    if a.rho is not None and not 0.0 <= a.rho <= 1.0:
        ap.error(f"--rho {a.rho}: rho_inf lies in [0, 1]")
    if a.mesh_motion_radius is not None and not a.mesh_motion_radius >= 0:
        ap.error(f"--mesh-motion-radius {a.mesh_motion_radius}: must be a length >= 0 [m]")
    if a.newton_tol is not None and not 0 < a.newton_tol <= 1e-2:
        ap.error(f"--newton-tol {a.newton_tol}: must lie in (0, 1e-2]")
    res = run(a.case, a.level, a.steps, a.start_from, a.newton, a.scheme, a.rho, a.dt,
              a.mesh_motion_radius, a.newton_tol, a.predictor, a.warmup)
    suffix = ("" if a.start_from is None else "_from_checkpoint") + ("" if a.newton == "cost" else f"_{a.newton}")
    if a.scheme is not None or a.dt is not None:
        suffix += f"_{res['time_scheme']}_dt{res['dt_s']:g}"
    if a.mesh_motion_radius is not None:
        suffix += f"_R{a.mesh_motion_radius:g}"
    if a.newton_tol is not None:
        suffix += f"_tol{a.newton_tol:g}"
    if a.predictor is not None:
        suffix += f"_{a.predictor}"
    if a.warmup:
        suffix += f"_warm{a.warmup}"
    path = Path(a.out) / f"bench_fsi_{a.case}_{a.level}{suffix}.json"
    write_json(path, res)
    w = res["wall_s"]
    print(f"{res['scene']} ({a.level}): {res['unknowns']} unknowns, {w['per_step']:.3f} s per step, "
          f"{res['minutes_per_simulated_second']:.1f} min per simulated second -> {path}")


if __name__ == "__main__":
    main()
