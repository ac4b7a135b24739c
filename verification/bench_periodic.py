"""Benchmark: the replay's periodic substrate state marched against shot (issue 29).

On a preset of the stage 4b streamer case (:data:`verification.stage4b.PRESETS`, default
"quick"): the FSI recorded once (the sweep's case cache, reused), then the transport replayed to
``--end`` twice from the same recording — marched from the static state
(``numerics.replay.periodic = "march"``) and shot (``"shooting"``: Newton–Krylov on the period
map, then the last two periods marched). Writes JSON: wall times, periods marched against
Newton iterations / Krylov products / period evaluations, the periodicity residual each reached,
the relaxation time fitted to the march, and the differences of Sh̄, Sh̄_tail, Sh̄_head (means over
the last period) and of the local Sh(s, t) over it.

    python verification/bench_periodic.py --out /tmp/bench_periodic [--preset quick] [--end 1.0]

Each replay's folder is reused when its summary exists (``--fresh`` reruns them).
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def _replay(src: Path, folder: Path, sets: list[str], end: float, method: str, fresh: bool) -> dict:
    from streamer.cli import main

    if fresh and folder.exists():
        shutil.rmtree(folder)
    if not (folder / "summary.json").exists():
        args = ["run", "standard", "--quiet", "--out", str(folder), "--set", "physics.transport=replay",
                "--set", f"numerics.replay.source={src}", "--set", f"numerics.time.end={end!r}",
                "--set", f"numerics.replay.periodic={method}"]
        for kv in sets:
            args += ["--set", kv]
        code = main(args)
        if code != 0:
            raise RuntimeError(f"the {method} replay failed (exit {code}); see {folder}")
    return json.loads((folder / "summary.json").read_text())


def run(out: Path, preset: str, end: float, fresh: bool = False) -> dict:
    from verification.stage4b import PRESETS, _sets, streamer_case
    from streamer.sweep import case_folder, run_case

    case = streamer_case(preset)
    rec = run_case(case, str(out / "cases"), quiet=True)
    if not rec.get("oscillating"):
        raise RuntimeError(f"no cycle to replay: {rec.get('reason')}")
    src = case_folder(out / "cases", case) / "fsi"
    sets = list(case.sets) + list(case.replay_sets)
    runs = {m: _replay(src, out / m, sets, end, m, fresh) for m in ("march", "shooting")}
    res = {m: s["results"] for m, s in runs.items()}
    per = {m: r["replay"]["periodic"] for m, r in res.items()}
    n, T = res["march"]["replay"]["phases"], res["march"]["replay"]["period_s"]
    out_rec = {"preset": preset, "end_s": end, "period_s": T, "phases": n,
               "transport_unknowns": runs["march"].get("unknowns"),
               "march": {"wall_s": res["march"]["timings_s"]["solve_s"],
                         "periods": per["march"]["periods_marched"],
                         "state_periodicity_residual": per["march"]["state_residual"],
                         "relaxation": per["march"]["relaxation"]},
               "shooting": {"wall_s": res["shooting"]["timings_s"]["solve_s"],
                            "shooting_wall_s": per["shooting"]["wall_s"],
                            **{k: per["shooting"].get(k) for k in (
                                "converged", "jvp", "preconditioner", "newton_iterations",
                                "krylov_products", "period_evaluations", "krylov_per_newton",
                                "residual", "residual_history", "linearised", "final_periods")},
                            "state_periodicity_residual": per["shooting"]["state_residual_history"][-1]},
               "sherwood": {}}
    for key in ("Sh_mean", "Sh_tail", "Sh_head"):
        a, b = per["march"].get(f"{key}_last_period"), per["shooting"].get(f"{key}_last_period")
        if a is None or b is None:
            continue
        rho = per["march"]["relaxation"].get("contraction_per_period", float("nan"))
        change = per["march"].get(f"{key}_period_change", float("nan"))
        out_rec["sherwood"][key] = {
            "march": a, "shooting": b, "relative_difference": abs(a - b) / abs(b),
            "march_period_change": change,
            "march_remaining_estimate": change * rho / (1 - rho) if rho < 1 else float("inf")}
    surf = {m: np.load(out / m / "surface.npz") for m in runs}
    sm, ss = (surf[m]["Sh"][-n:].astype(float) for m in ("march", "shooting"))
    out_rec["local_Sh_relative_l2"] = float(np.linalg.norm(sm - ss) / np.linalg.norm(ss))
    out_rec["speedup_wall"] = out_rec["march"]["wall_s"] / out_rec["shooting"]["wall_s"]
    (out / "bench_periodic.json").write_text(json.dumps(out_rec, indent=2))
    return out_rec


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--preset", default="quick")
    ap.add_argument("--end", type=float, default=1.0, help="replay end time [s] (both methods)")
    ap.add_argument("--fresh", action="store_true", help="rerun the replays")
    a = ap.parse_args(argv)
    a.out.mkdir(parents=True, exist_ok=True)
    rec = run(a.out, a.preset, a.end, a.fresh)
    print(json.dumps({k: rec[k] for k in ("march", "shooting", "sherwood", "local_Sh_relative_l2",
                                          "speedup_wall")}, indent=2, default=str))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
