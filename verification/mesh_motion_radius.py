"""Stage 4a: how far the mesh must move — the streamer's FSI with the mesh held fixed beyond R.

    python -m verification.mesh_motion_radius [--radii 0,3e-4,5e-4,5e-4@1e-5,5e-4@1e-5+cycle] [--fsi-h 0]
        [--end 0.25] [--dt 2e-4] [--jobs 2] [--bench-steps 50] [--bench-warmup 70] [--replay-end 1.0] [--runs runs/radius]
        [--out lessons/verification/generated/mesh_motion_radius]
    python -m verification.mesh_motion_radius --render DIR   # rewrite the table and figure

The monolithic ALE system carries a mesh displacement at every fluid node, although the tail's
deflection (about 70 µm) fades within a few head diameters: on the scene's own mesh 47 474 of the
100 881 unknowns are mesh displacements, and half of those lie more than 0.5 mm downstream of
the tip. ``numerics.fsi.mesh_motion_radius = R`` holds the mesh fixed beyond R of the tail (those
unknowns leave the system, and the fluid there is assembled in its fixed-mesh form). The mesh
motion is a numerical device: any extension that keeps the elements valid converges to the same
solution, so R changes the answer only by a discretisation error, which this study measures.

Each radius (``--radii``: lengths in metres, or in head diameters with a ``d`` suffix: ``1.5d``;
0: the whole mesh moves; ``R@TOL``: with the relative Newton tolerance ``numerics.fsi.newton_tol``
= TOL instead of the scene's 1e-6, the solver's other cost knob; ``+cycle`` after either: each
Newton solve starts from the step one period earlier, ``numerics.fsi.predictor = "cycle"``) runs the ``standard`` scene as the tail study's ``shipped`` variant does
(:func:`verification.tail_study.fsi_sets`: generalized-α ρ∞ = 0.5 from the kicked static state
to ``--end``, the quick FSI mesh, or with ``--fsi-h 0`` the scene's own 20 µm mesh), through
:func:`verification.stage4a_refinement.ensure_level` (single-threaded; finished folders reused,
interrupted ones resumed). Per radius: the unknowns, the tip's frequency and amplitude over the
last period before ``--end``, their differences from R = 0, the smallest det F of the mesh map,
and the wall time per step of the run (two runs sharing the two cores with ``--jobs 2``).

``--bench-steps N`` then times N steps from each run's checkpoint, one at a time (nothing else
running, ``verification.bench_fsi`` in a process with ``OPENBLAS_NUM_THREADS=1 KMP_BLOCKTIME=0``,
Pardiso on both cores): the split of a step in the limit cycle into factorisations, back-solves
and assembly, and minutes per simulated second. ``--bench-warmup W`` steps W times before each
benchmark's clock starts (the cycle guess needs two to three periods of history; every setting
gets the same W, so all time the same window).

``--replay-end T`` also replays the substrate from the static state to T seconds through each
setting's recording, on the quick transport mesh (the tail study's replay,
:func:`verification.tail_study.replay_sets`, with the setting's keys: a recording is replayed
only by a scene of its own motion), and gives Sh̄₀ and the enhancements of Sh̄ and Sh̄_tail over
the last tip period (:func:`verification.stage4b_compare.analyse`): does the enhancement, which
is what the FSI is for, notice R and the tolerance? Writes ``mesh_motion_radius.{json,md,png}``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from streamer.scene import SceneError, load_scene

from .outputs import StudyError, command_line, write_study
from .stage4a_refinement import _series, analyse_level, ensure_level
from .tail_study import DEFAULT_DT, RECORD_WINDOW, RHO_INF, SCENE, fsi_sets, replay_sets

DEFAULT_OUT = Path("lessons/verification/generated/mesh_motion_radius")
#: the figure's window of the tip's limit cycle [s]
LAST_WINDOW = 0.012
BENCH_ENV = {"OPENBLAS_NUM_THREADS": "1", "KMP_BLOCKTIME": "0"}


def parse_radius(text: str, d: float) -> float:
    """A radius [m] from ``text``: metres (``5e-4``) or head diameters (``1.5d``); StudyError if not
    a length >= 0."""
    t = text.strip()
    try:
        value = float(t[:-1]) * d if t.endswith("d") else float(t)
    except ValueError:
        value = float("nan")
    if not (math.isfinite(value) and value >= 0):
        raise StudyError(f"--radii item {text!r} is not allowed: expected a length >= 0 in metres "
                         "(5e-4) or in head diameters (1.5d); 0: the whole mesh moves")
    return value


def parse_setting(text: str, d: float) -> tuple[float, float | None, str | None]:
    """``R``, ``R@TOL`` (:func:`parse_radius`; TOL a Newton tolerance in (0, 1e-2]), either with
    ``+cycle`` (Newton's guess from the previous period, ``numerics.fsi.predictor``) -> (R, TOL or
    None, "cycle" or None)."""
    text, plus, guess = text.strip().partition("+")
    if plus and guess.strip() != "cycle":
        raise StudyError(f"--radii item {text + plus + guess!r} is not allowed: after '+' expected "
                         "'cycle' (Newton's initial guess from the previous period)")
    predictor = "cycle" if plus else None
    radius, at, tol = text.partition("@")
    if not at:
        return parse_radius(radius, d), None, predictor
    try:
        value = float(tol)
    except ValueError:
        value = float("nan")
    if not 0 < value <= 1e-2:
        raise StudyError(f"--radii item {text!r} is not allowed: after '@' expected a Newton "
                         "tolerance in (0, 1e-2]")
    return parse_radius(radius, d), value, predictor


def radius_sets(radius: float, d: float, dt: float, end: float, h: float | None,
                tol: float | None = None, predictor: str | None = None) -> list[str]:
    """The run of one radius: the tail study's shipped FSI, with the mesh held beyond ``radius``
    (and the Newton tolerance ``tol``, None: the scene's; Newton's guess ``predictor``)."""
    return fsi_sets("shipped", d, dt, end, h) + setting_keys(radius, tol, predictor)


def _folder(runs: Path, radius: float, h: float | None, tol: float | None = None,
            predictor: str | None = None) -> Path:
    return Path(runs) / (("h20" if h == 0 else "q" if h is None else f"h{1e6 * h:g}um") + f"-R{1e3 * radius:g}mm"
                         + ("" if tol is None else f"-tol{tol:g}") + ("" if predictor is None else f"-{predictor}"))


def bench(folder: Path, radius: float, dt: float, h: float | None, steps: int,
          tol: float | None = None, predictor: str | None = None, warmup: int = 0) -> dict:
    """``verification.bench_fsi`` from the checkpoint in ``folder`` (its JSON, with the command)."""
    level = "documented" if h == 0 else "quick"
    out = folder / "bench"
    cmd = [sys.executable, "-m", "verification.bench_fsi", "--case", "standard", "--level", level,
           "--steps", str(steps), "--from", str(folder), "--scheme", "generalized-alpha",
           "--rho", f"{RHO_INF:g}", "--dt", f"{dt:g}", "--mesh-motion-radius", f"{radius:.6g}",
           "--out", str(out)] + ([] if tol is None else ["--newton-tol", f"{tol:g}"]) + (
        [] if predictor is None else ["--predictor", predictor]) + ([] if not warmup else ["--warmup", str(warmup)])
    for old in out.glob("bench_fsi_*.json"):  # one benchmark per folder: the one asked for now
        old.unlink()
    subprocess.run(cmd, check=True, env=dict(os.environ, **BENCH_ENV))
    path = next(out.glob("bench_fsi_*.json"))
    res = json.loads(path.read_text())
    res["command"] = " ".join(["python -m verification.bench_fsi", *cmd[3:]])
    return res


def setting_keys(radius: float, tol: float | None, predictor: str | None = None) -> list[str]:
    """The ``--set`` overrides that make a setting (none for the whole mesh at the scene's tolerance)."""
    return ([f"numerics.fsi.mesh_motion_radius={radius:.6g}"] if radius > 0 else []) + \
        ([f"numerics.fsi.newton_tol={tol:g}"] if tol is not None else []) + \
        ([f'numerics.fsi.predictor="{predictor}"'] if predictor is not None else [])


def _replay(folder: Path, radius: float, tol: float | None, d: float, dt: float, h: float | None,
            replay_end: float, runs: Path, predictor: str | None = None) -> dict:
    """The substrate replayed through the recording in ``folder`` (module docstring)."""
    from .stage4b_compare import analyse

    sets = replay_sets("shipped", d, dt, folder, replay_end, h) + setting_keys(radius, tol, predictor)
    out, how = ensure_level(Path(runs) / f"replay-{folder.name}", SCENE, sets, replay_end, [])
    res = analyse(out, folder.name)
    print(f"{folder.name}: replay {how} {out}: dSh = {res['enh_mean']:+.3f} %, "
          f"dSh_tail = {res['enh_tail']:+.3f} %", flush=True)
    return {"how": how, **res}


def _row(setting: tuple[float, float | None, str | None], d: float, dt: float, end: float, h: float | None,
         runs: Path, replay_end: float | None = None) -> dict:
    radius, tol, predictor = setting
    folder, how = ensure_level(_folder(runs, radius, h, tol, predictor), SCENE,
                               radius_sets(radius, d, dt, end, h, tol, predictor), end, [])
    tip = analyse_level(folder, end)
    sc = load_scene(SCENE, radius_sets(radius, d, dt, end, h, tol, predictor))
    summary = json.loads((folder / "summary.json").read_text())["results"]
    print(f"R = {radius:g} m, tol {sc.numerics.newton_tol:g}: {how} {folder}: f = {tip['frequency']:.6g} Hz, "
          f"A = {1e6 * tip['amplitude']:.5g} µm, {tip['unknowns']} unknowns", flush=True)
    row = {"radius": radius, "radius_d": radius / d, "newton_tol": sc.numerics.newton_tol,
           "tol_set": tol is not None, "predictor": predictor, "how": how,
           "newton_per_step": summary["newton_iterations_total"] / summary["time_steps"], **tip}
    if replay_end is not None:
        row["replay"] = _replay(folder, radius, tol, d, dt, h, replay_end, runs, predictor)
    return row


def run(radii: list, dt: float = DEFAULT_DT, end: float = 0.25, h: float | None = None,
        runs: Path = Path("runs/radius"), jobs: int = 2, bench_steps: int = 0,
        replay_end: float | None = None, bench_warmup: int = 0) -> dict:
    """The study (module docstring)."""
    if not radii:
        raise StudyError("--radii '' is not allowed: expected at least one radius")
    radii = [tuple(r) + (None,) * (3 - len(r)) if isinstance(r, tuple) else (float(r), None, None)
             for r in radii]
    if len(set(radii)) != len(radii):
        raise StudyError(f"--radii {radii} is not allowed: a radius is given twice")
    if not dt > 0:
        raise StudyError(f"--dt {dt!r} is not allowed: expected a time step > 0 s")
    if not end > 2 * RECORD_WINDOW:
        raise StudyError(f"--end {end!r} is not allowed: expected more than {2 * RECORD_WINDOW:g} s")
    if jobs < 1:
        raise StudyError(f"--jobs {jobs!r} is not allowed: expected at least 1")
    if replay_end is not None and not replay_end > dt:
        raise StudyError(f"--replay-end {replay_end!r} is not allowed: expected more than one step ({dt:g} s)")
    if bench_warmup < 0:
        raise StudyError(f"--bench-warmup {bench_warmup!r} is not allowed: expected a number of steps >= 0")
    if bench_steps < 0:
        raise StudyError(f"--bench-steps {bench_steps!r} is not allowed: expected a number of steps >= 0")
    if h is not None and not h >= 0:
        raise StudyError(f"--fsi-h {h!r} is not allowed: expected a mesh size > 0 m, or 0 for the scene's own mesh")
    if bench_steps and h not in (None, 0):
        raise StudyError(f"--bench-steps with --fsi-h {h!r} is not allowed: the benchmark knows the "
                         "quick mesh (default) and the scene's own (--fsi-h 0)")
    d = load_scene(SCENE).geometry.head_diameter
    try:
        for r, tol, predictor in radii:  # every scene is valid before the first run starts
            load_scene(SCENE, radius_sets(r, d, dt, end, h, tol, predictor))
    except SceneError as exc:
        raise StudyError(str(exc)) from exc
    Path(runs).mkdir(parents=True, exist_ok=True)
    with ThreadPoolExecutor(max_workers=jobs) as pool:
        rows = list(pool.map(lambda r: _row(r, d, dt, end, h, runs, replay_end), sorted(radii, key=lambda x: (x[0], x[1] or 0, x[2] or ""))))
    for r in rows:
        r["tip_window"] = _tip_window(Path(r["folder"]), end)
        if bench_steps:
            r["bench"] = bench(Path(r["folder"]), r["radius"], dt, h, bench_steps,
                               r["newton_tol"] if r.get("tol_set") else None, r.get("predictor"),
                               bench_warmup)
    return {"scene": SCENE, "head_diameter": d, "dt": dt, "end": end, "fsi_h": h,
            "scheme": "generalized-alpha", "rho_inf": RHO_INF, "bench_steps": bench_steps,
            "bench_warmup": bench_warmup, "jobs": jobs,
            "replay_end": replay_end, "rows": rows}


def _tip_window(folder: Path, end: float) -> dict:
    s = _series(folder)
    keep = (s["t"] >= end - LAST_WINDOW - 1e-12) & (s["t"] <= end + 1e-12)
    return {"t": s["t"][keep].tolist(), "tip_uy": s["tip_uy"][keep].tolist()}


def _mesh(res: dict) -> str:
    h = res.get("fsi_h")
    return ("the quick FSI mesh (40 µm on the surface)" if h is None
            else "the scene's own FSI mesh (20 µm on the surface)" if h == 0
            else f"an FSI mesh of {1e6 * h:g} µm on the surface")


def _reference(rows: list[dict]) -> dict | None:
    """The whole mesh at the scene's tolerance and guess; without it, the most accurate solve
    of the polynomial guess (the tightest tolerance, the largest radius); else the first row."""
    plain = [r for r in rows if r["radius"] == 0 and not r.get("tol_set") and not r.get("predictor")]
    if plain:
        return plain[0]
    if len(rows) < 2:
        return None
    polynomial = [r for r in rows if not r.get("predictor")]
    return min(polynomial, key=lambda r: (r.get("newton_tol", 1e-6), -r["radius"])) if polynomial else _order(rows)[0]


def _reference_text(ref: dict | None) -> str:
    if ref is None:
        return ""
    if ref["radius"] == 0 and not ref.get("tol_set") and not ref.get("predictor"):
        return "Δ: difference from the whole mesh moving, R = 0, at the scene's Newton tolerance; "
    return f"Δ: difference from {_label(ref)}; "


def _name(r: dict) -> str:
    return ("whole mesh" if r["radius"] == 0 else f"{1e3 * r['radius']:g}") + (
        f" + {r['predictor']} guess" if r.get("predictor") else "")


def _order(rows: list[dict]) -> list[dict]:
    """Whole mesh first, then radii from the largest; at one radius the tolerances from the
    loosest; the polynomial guess before the cycle guess."""
    return sorted(rows, key=lambda r: (r["radius"] != 0, -r["radius"], -r.get("newton_tol", 1e-6),
                                       r.get("predictor") or ""))


def markdown(res: dict, command: str) -> str:
    rows = _order(res["rows"])
    ref = _reference(rows)
    lines = [f"<!-- generated by {command} -->", "",
             f"**The mesh held fixed beyond R of the tail** (standard scene, {_mesh(res)}, "
             f"generalized-α ρ∞ = {res['rho_inf']:g}, Δt = {1e3 * res['dt']:g} ms, kicked static start, the "
             f"tip over the last period before {res['end']:g} s; {_reference_text(ref)}Newton tol: the relative step at which each time "
             "step's Newton iteration stops; "
             + ("cycle guess: each Newton solve starts from the step one period earlier "
                "(`numerics.fsi.predictor`); " if any(r.get("predictor") for r in rows) else "")
             + "s/step: the run's"
             + (", with two runs sharing the machine's two cores" if res.get("jobs", 2) > 1 else "") + ")", "",
             "| R [mm] | R / d | Newton tol | unknowns | f [Hz] | A [µm] | Δf | ΔA | min det F (mesh) "
             "| Newton its | s/step |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        df = "—" if ref is None or r is ref else f"{100 * (r['frequency'] / ref['frequency'] - 1):+.4f} %"
        dA = "—" if ref is None or r is ref else f"{100 * (r['amplitude'] / ref['amplitude'] - 1):+.3f} %"
        lines.append("| " + " | ".join([
            _name(r), "—" if r["radius"] == 0 else f"{r['radius_d']:.2f}", f"{r.get('newton_tol', 1e-6):g}",
            f"{r['unknowns']}", f"{r['frequency']:.3f}", f"{1e6 * r['amplitude']:.3f}", df, dA,
            f"{r['min_det_fluid']:.3f}", _num(r.get("newton_per_step"), ".2f"), f"{r['s_per_step']:.3f}"]) + " |")
    benched = [r for r in rows if r.get("bench")]
    if benched:
        b0 = benched[0]["bench"]
        warm = res.get("bench_warmup") or 0
        lines += ["", f"**A step in the limit cycle** ({b0['steps']} steps from each run's checkpoint at "
                  f"t = {res['end']:g} s" + (f", timed after {warm} untimed steps" if warm else "")
                  + ", one benchmark at a time, Pardiso on two threads, "
                  "`OPENBLAS_NUM_THREADS=1 KMP_BLOCKTIME=0`; seconds per step)", "",
                  "| R [mm] | Newton tol | unknowns | Newton its | factorisations | s/step | factorising "
                  "| back-solves | assembly | min per sim. s |",
                  "|---|---|---|---|---|---|---|---|---|---|"]
        for r in benched:
            b = r["bench"]
            n, w, c = b["steps"], b["wall_s"], b["counts"]
            lines.append("| " + " | ".join([
                _name(r), f"{r.get('newton_tol', 1e-6):g}", f"{b['unknowns']}",
                f"{c['newton_iterations'] / n:.2f}", f"{c['factorizations'] / n:.2f}", f"{w['per_step']:.3f}",
                f"{w['factorization'] / n:.3f}", f"{w['back_solve'] / n:.3f}",
                f"{(w['residual_assembly'] + w['jacobian_assembly']) / n:.3f}",
                f"{b['minutes_per_simulated_second']:.1f}"]) + " |")
        lines += ["", "Benchmark commands: " + "; ".join(f"`{r['bench']['command']}`" for r in benched) + "."]
    replayed = [r for r in rows if r.get("replay")]
    if replayed:
        lines += ["", f"**The enhancement** (the substrate replayed from the static state for "
                  f"{res['replay_end']:g} s through each recording, on the quick transport mesh; over the "
                  "last tip period, in per cent of the static values of the same meshes)", "",
                  "| R [mm] | Newton tol | Sh̄₀ | ΔSh̄ | Sh̄_tail,0 | ΔSh̄_tail | near the tip |",
                  "|---|---|---|---|---|---|---|"]
        for r in replayed:
            p = r["replay"]
            lines.append("| " + " | ".join([
                _name(r), f"{r.get('newton_tol', 1e-6):g}", f"{p['Sh_mean_0']:.3f}", f"{p['enh_mean']:+.3f} %",
                f"{p['Sh_tail_0']:.3f}", f"{p['enh_tail']:+.3f} %",
                "—" if p.get("near_tip") is None else f"{p['near_tip']:+.1f} %"]) + " |")
    lines += ["", "Run folders: " + ", ".join(f"`{Path(r['folder']).name}`" for r in rows)
              + " (each run's command is in its `summary.json`)."]
    return "\n".join(lines) + "\n"


def _num(v, fmt: str) -> str:
    return "—" if v is None else format(v, fmt)


def _label(r: dict) -> str:
    name = "whole mesh" if r["radius"] == 0 else f"R = {1e3 * r['radius']:g} mm"
    return name + (f", tol {r['newton_tol']:g}" if r.get("tol_set") else "") + (
        f", {r['predictor']} guess" if r.get("predictor") else "")


def figure(res: dict, path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = _order(res["rows"])
    benched = [r for r in rows if r.get("bench")]
    fig, axes = plt.subplots(1, 2 if benched else 1, figsize=(11 if benched else 6, 3.8),
                             constrained_layout=True, squeeze=False)
    ax = axes[0][0]
    for r in rows:
        w = r["tip_window"]
        label = _label(r) + ("" if r["radius"] == 0 else f" ({r['radius_d']:.2f} d)")
        ax.plot(1e3 * np.asarray(w["t"]), 1e6 * np.asarray(w["tip_uy"]), lw=1.2, label=label)
    ax.set_xlabel("t [ms]")
    ax.set_ylabel("tip $u_y$ [µm]")
    ax.set_title("the tip's limit cycle", fontsize=10)
    ax.legend(fontsize=8)
    if benched:
        ax = axes[0][1]
        names = [_label(r).replace(", ", "\n") for r in benched]
        parts = [("factorising", lambda w: w["factorization"]), ("back-solves", lambda w: w["back_solve"]),
                 ("assembly", lambda w: w["residual_assembly"] + w["jacobian_assembly"]),
                 ("the rest", lambda w: w["diagnostics"] + w["other"])]
        bottom = np.zeros(len(benched))
        for label, get in parts:
            vals = np.array([get(r["bench"]["wall_s"]) / r["bench"]["steps"] for r in benched])
            ax.bar(names, vals, bottom=bottom, label=label)
            bottom += vals
        for i, r in enumerate(benched):
            ax.text(i, bottom[i], f"{r['bench']['minutes_per_simulated_second']:.0f} min/s", ha="center",
                    va="bottom", fontsize=8)
        ax.set_ylabel("seconds per step")
        ax.set_title("a step in the limit cycle", fontsize=10)
        ax.legend(fontsize=8)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def render(folder: Path, command: str) -> None:
    p = Path(folder) / "mesh_motion_radius.json"
    try:
        res = json.loads(p.read_text())
    except (OSError, ValueError) as exc:
        raise StudyError(f"--render {str(folder)!r} is not allowed: {exc}; expected the folder of "
                         "an earlier mesh_motion_radius study") from None
    cmd = res.get("command", command)
    write_study(folder, "mesh_motion_radius", res, markdown(res, cmd), figure)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--radii", default="0,3e-4,5e-4",
                    help="comma-separated radii: metres, or head diameters with a d suffix (1.5d); 0: whole "
                    "mesh; R@TOL: with the Newton tolerance TOL")
    ap.add_argument("--dt", type=float, default=DEFAULT_DT, help="time step [s]")
    ap.add_argument("--end", type=float, default=0.25, help="end time [s]")
    ap.add_argument("--fsi-h", type=float, default=None,
                    help="FSI mesh size on the surface [m] (default: the quick 40 µm; 0: the scene's own mesh)")
    ap.add_argument("--jobs", type=int, default=2, help="runs at a time (each single-threaded)")
    ap.add_argument("--bench-steps", type=int, default=0,
                    help="time this many steps from each run's checkpoint (0: no benchmark)")
    ap.add_argument("--bench-warmup", type=int, default=0,
                    help="untimed steps before each benchmark's timed ones (a cycle guess needs 2-3 periods)")
    ap.add_argument("--replay-end", type=float, default=None,
                    help="also replay the substrate through each recording to this time [s] (default: no replay)")
    ap.add_argument("--runs", type=Path, default=Path("runs/radius"))
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT)
    ap.add_argument("--render", type=Path, help="rewrite the table and figure from DIR/mesh_motion_radius.json")
    a = ap.parse_args(argv)
    command = command_line("verification.mesh_motion_radius", argv)
    try:
        if a.render:
            render(a.render, command)
            return 0
        d = load_scene(SCENE).geometry.head_diameter
        radii = [parse_setting(x, d) for x in a.radii.split(",") if x.strip()]
        res = run(radii, a.dt, a.end, a.fsi_h, a.runs, a.jobs, a.bench_steps, a.replay_end,
                  a.bench_warmup)
    except StudyError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    res["command"] = command
    write_study(a.out, "mesh_motion_radius", res, markdown(res, command), figure)
    return 0


if __name__ == "__main__":
    sys.exit(main())
