"""Stage 4b benchmark: where a coupled and a replayed transport step spend their time (JSON).

    python -m verification.bench_coupled --fsi RUN_DIR [--steps 30] [--set KEY=VALUE ...]

``RUN_DIR`` is an FSI run of the ``standard`` scene that recorded its last period (its
``cycle.npz`` and ``checkpoint.npz``). ``--set`` adds transport keys (the transport mesh). Both
models start from the same state (the FSI checkpoint, the static field carried onto it), step
``--steps`` times and are timed part by part:

* **coupled**: FSI step, transport assembly (the problem on the new configuration), transport
  Newton, diagnostics (Sh̄, balance, surface profile);
* **replay**: the same without the FSI, over two periods: the second shows the kept phases
  (assembly and factorisations gone). Its "fsi" part is the replay's own bookkeeping.

Writes ``bench_coupled.json`` (seconds per step by part, unknowns, peak resident memory) into
``--out`` (default ``results/bench``). No test asserts these times.
"""

from __future__ import annotations

import argparse
import json
import resource
import time
from pathlib import Path

from streamer.solvers.stepping import State

from .stage4b_replay import _scene


def _peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _timed(model, state, steps: int) -> dict:
    tr = model.transport
    tr.timings.update(assembly_s=0.0, solve_s=0.0, steps=0)
    t_sample = 0.0
    t0 = time.perf_counter()
    n = 0
    s = state
    for s in model.steps(state):
        t1 = time.perf_counter()
        model.sample(s)
        t_sample += time.perf_counter() - t1
        n += 1
        if n >= steps:
            break
    total = time.perf_counter() - t0
    fsi = total - t_sample - tr.timings["assembly_s"] - tr.timings["solve_s"]
    return {"steps": n, "total_s_per_step": total / n, "fsi_s_per_step": fsi / n,
            "transport_assembly_s_per_step": tr.timings["assembly_s"] / n,
            "transport_newton_s_per_step": tr.timings["solve_s"] / n,
            "diagnostics_s_per_step": t_sample / n}, s


def run(fsi_dir: Path, steps: int, extra: list[str]) -> dict:
    from streamer.coupled_model import build_coupled_model
    from streamer.observers import load_checkpoint
    from streamer.replay import build_replay_model, load_cycle

    cyc = load_cycle(fsi_dir)
    ck, _, _ = load_checkpoint(fsi_dir)
    out: dict = {"fsi_run": str(fsi_dir), "period_s": cyc.period, "phases": cyc.phases}
    # coupled
    cm = build_coupled_model(_scene(fsi_dir, "coupled", ck.t + 1.0, extra))
    static = cm.initial_state()
    tr = cm.transport
    c = tr.split(static.aux["transport"].x)[0]
    ck.aux = {"transport": State(ck.t, tr.join(c, cm.displacement_of(ck.x)), ck.dt, 0,
                                 (ck.previous[0], tr.join(c, cm.displacement_of(ck.previous[1]))))}
    out["unknowns"] = cm.unknowns
    out["coupled"], _ = _timed(cm, ck, steps)
    # replay: the first period (every phase assembled) and the second (all kept)
    rm = build_replay_model(_scene(fsi_dir, "replay", 1.0, extra))
    st = rm.initial_state()
    out["replay_first_period"], last = _timed(rm, st, cyc.phases)
    out["replay_second_period"], _ = _timed(rm, last, cyc.phases)
    out["peak_resident_mb"] = _peak_mb()
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fsi", required=True)
    ap.add_argument("--steps", type=int, default=30)
    ap.add_argument("--set", action="append", default=[])
    ap.add_argument("--out", default="results/bench")
    a = ap.parse_args(argv)
    res = run(Path(a.fsi), a.steps, a.set)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "bench_coupled.json").write_text(json.dumps(res, indent=1, default=float))
    print(json.dumps(res, indent=1, default=float))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
