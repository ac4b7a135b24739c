"""Stage 4b: time-step refinement of the moving streamer's Sherwood numbers, with the GCI.

    python -m verification.stage4b_refinement REPLAY_RUN REPLAY_RUN REPLAY_RUN [...]
        [--out lessons/verification/generated/stage4b_dt] [--working-dt 2e-4]

Each ``REPLAY_RUN`` is the folder of a ``physics.transport = "replay"`` run of the ``standard``
scene (its ``summary.json`` and ``series.csv``), driven by the ``cycle.npz`` of an FSI run at
the same Δt (``numerics.replay.source``); the levels differ only in ``numerics.time.dt``. The
study is of the *whole chain*: the FSI itself changes with Δt (the limit cycle's amplitude and
frequency, stage 4a's refinement study), the recorded cycle with it, and the replayed transport
steps at Δt_replay = T/round(T/Δt) — within 1/(2n) of the nominal Δt for n phases. The
refinement parameter is the nominal Δt (``numerics.time.dt``, exactly halved between levels);
the replay's own step is listed beside it.

Per level (:func:`analyse_level`, on :func:`verification.stage4b_figures.numbers` — the same
last-tip-period window as the paper table): Sh̄ and Sh̄_tail averaged over the last tip period,
their enhancements Sh̄/Sh̄₀ − 1 in percentage points, the tip's frequency and amplitude, the
periodicity defect of the recording (``cycle.npz``: max |x(t) − x(t − T)| / max |x| for the
displacement and the velocity), and the wall times of the FSI run and of the replay
(:func:`verification.stage4a_runs.wall_clock`, a resumed run counted whole).

Across the levels (:func:`assess`): :func:`verification.convergence.mesh_band` of each quantity
with the formal order 2 (BDF2, as stage 4a's Δt study) — Celik's GCI when the levels are in the
asymptotic range, Roache's conservative band when they are not, "not converged" above 10 %; and
the uncertainty at ``--working-dt`` (the Δt of the 1 s replay) by stage 4a's rule
(:func:`verification.stage4a_refinement.through_finest`: the distance to the finest level plus
that level's band) as a :class:`~verification.uncertainty.Uncertainty` time component.

Writes ``stage4b_dt.json``, ``stage4b_dt.md`` (the tables the site page includes) and
``stage4b_dt.png`` (each quantity against Δt) into ``--out``.
"""

from __future__ import annotations

import argparse
import json
import math
import shlex
import sys
from pathlib import Path

import numpy as np

from .convergence import gci_table, mesh_band
from .stage4a_refinement import FORMAL_ORDER as _ORDERS
from .stage4a_refinement import QUICK_DT, _series, through_finest
from .stage4a_runs import wall_clock
from .stage4b_figures import numbers
from .uncertainty import Uncertainty

#: BDF2 in time, for the FSI and the transport alike
FORMAL_ORDER = _ORDERS["dt"]
#: quantity → (label, unit, display factor)
QUANTITIES = {
    "Sh_mean": ("Sh̄", "", 1.0),
    "Sh_tail": ("Sh̄_tail", "", 1.0),
    "enh_mean": ("ΔSh̄/Sh̄₀", "pp", 1.0),
    "enh_tail": ("ΔSh̄_tail/Sh̄_tail,0", "pp", 1.0),
    "tip_frequency": ("tip frequency", "Hz", 1.0),
    "tip_amplitude": ("tip amplitude", "µm", 1e6),
}
DEFAULT_OUT = Path("lessons/verification/generated/stage4b_dt")


class StudyError(ValueError):
    """A run folder that cannot be a level of the study (the message says why)."""


def _summary(folder: Path) -> dict:
    p = Path(folder) / "summary.json"
    if not p.exists() or not (Path(folder) / "series.csv").exists():
        raise StudyError(f"run folder {str(folder)!r} is not allowed: it has no summary.json and "
                         "series.csv; expected the folder of a finished streamer run")
    return json.loads(p.read_text())


def analyse_level(folder: Path) -> dict:
    """The numbers of one replay (or coupled) run folder (module docstring)."""
    folder = Path(folder)
    summary = _summary(folder)
    scene = summary["scene"]
    transport = scene["physics"].get("transport", "off")
    if transport not in ("replay", "coupled"):
        raise StudyError(f"run folder {str(folder)!r} is not allowed: physics.transport = "
                         f"{transport!r}; expected a 'replay' or 'coupled' run")
    res = summary.get("results", {})
    nb = numbers(folder)
    s = _series(folder)
    rep = res.get("replay", {})
    row = {"folder": str(folder), "level": float(scene["numerics"]["time"]["dt"]),
           "transport": transport, "t_end": nb["t_end"], "window_s": nb["window_s"],
           "replay_dt": rep.get("dt_s"), "phases": rep.get("phases"), "period_s": rep.get("period_s"),
           "defect": {k: rep.get("periodicity_defect", {}).get(k) for k in ("u", "v")},
           "Sh_mean_0": nb["Sh_mean_0"], "Sh_tail_0": nb["Sh_tail_0"],
           "Sh_mean": nb["Sh_mean"]["last_period_mean"], "Sh_tail": nb["Sh_tail"]["last_period_mean"],
           "enh_mean": 100 * nb["Sh_mean"]["enhancement_of_mean"],
           "enh_tail": 100 * nb["Sh_tail"]["enhancement_of_mean"],
           "tip_frequency": nb["tip"]["frequency"], "tip_amplitude": nb["tip"]["amplitude"],
           "tip_periodic": nb["tip"]["periodic"],
           "wall_s": wall_clock(s["wall_s"])[0], "steps": int(s["t"].size - 1),
           "command": res.get("command")}
    src = scene["numerics"].get("replay", {}).get("source") if transport == "replay" else None
    row["fsi"] = None
    if src and (Path(src) / "summary.json").exists() and (Path(src) / "series.csv").exists():
        fs = json.loads((Path(src) / "summary.json").read_text())
        fw = _series(Path(src))
        row["fsi"] = {"folder": str(src), "wall_s": wall_clock(fw["wall_s"])[0],
                      "steps": int(fw["t"].size - 1), "t_end": float(fw["t"][-1]),
                      "command": fs.get("results", {}).get("command")}
    return row


def assess(rows: list[dict]) -> dict:
    """:func:`mesh_band` of each quantity over the levels, fine → coarse ({} below three levels)."""
    ok = sorted(rows, key=lambda r: r["level"])
    if len(ok) < 3:
        return {}
    h = [r["level"] for r in ok]
    out = {}
    for q in QUANTITIES:
        vals = [r[q] for r in ok]
        if all(v is not None and math.isfinite(v) for v in vals):
            out[q] = mesh_band(h, vals, FORMAL_ORDER)
    return out


def working_uncertainty(rows: list[dict], bands: dict, working_dt: float) -> dict[str, Uncertainty]:
    """Each quantity at ``working_dt`` with its time-step half-width (module docstring)."""
    out = {}
    for q, b in bands.items():
        bd = b if isinstance(b, dict) else b.as_dict()
        found = through_finest(rows, q, bd, working_dt)
        if found is not None:
            value, half = found
            out[q] = Uncertainty(value, time=half, status=f"time: {bd['status']}",
                                 notes=tuple(bd["reasons"]))
    return out


def study(folders: list[Path], working_dt: float = QUICK_DT) -> dict:
    """Every level, every band and the uncertainty at ``working_dt`` (JSON-friendly)."""
    rows = sorted((analyse_level(f) for f in folders), key=lambda r: -r["level"])
    levels = [r["level"] for r in rows]
    if len(set(levels)) != len(levels):
        raise StudyError(f"run folders are not allowed: two have the same numerics.time.dt ({levels}); "
                         "expected one run per time-step level")
    bands = assess(rows)
    u = working_uncertainty(rows, bands, working_dt)
    return {"formal_order": FORMAL_ORDER, "working_dt": working_dt, "levels": rows,
            "bands": {q: b.as_dict() for q, b in bands.items()},
            "gci_table": gci_table({QUANTITIES[q][0]: b.finest for q, b in bands.items()}) if bands else "",
            "working_uncertainty": {q: x.as_dict() for q, x in u.items()}}


def _g(v, fmt: str, f: float = 1.0) -> str:
    return "—" if v is None or not math.isfinite(v) else format(f * v, fmt)


def markdown(res: dict, command: str = "") -> str:
    rows = res["levels"]
    lines = [f"<!-- generated by {command or 'python -m verification.stage4b_refinement'} -->", "",
             "**The moving streamer under time-step refinement** (the whole chain at each Δt: FSI from "
             "the static state with the kick, its last period recorded, then the transport replayed "
             "for the run's time; Sh̄ and Sh̄_tail averaged over the last tip period; enhancements "
             "in percentage points of the static values; periodicity defect of the recording: "
             "largest |x(t) − x(t − T)| / largest |x| for the displacement u and the velocity v; wall "
             "times on a shared 2-core machine; FSI end: where the recording ends)", "",
             "| Δt [s] | replay Δt [µs] (phases) | T [ms] | defect u / v | tip f [Hz] | tip A [µm] | "
             "Sh̄ | Sh̄_tail | ΔSh̄ [pp] | ΔSh̄_tail [pp] | FSI end [s] | FSI wall [s] | replay wall [s] |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        d = r["defect"]
        defect = (f"{_g(d.get('u'), '.2g', 100)} % / {_g(d.get('v'), '.2g', 100)} %"
                  if d.get("u") is not None else "—")
        rdt = (f"{_g(r['replay_dt'], '.4g', 1e6)} ({r['phases']})" if r["replay_dt"] else "—")
        fsi_wall = _g(r["fsi"]["wall_s"], ".0f") if r["fsi"] else "—"
        fsi_end = _g(r["fsi"]["t_end"], ".4g") if r["fsi"] else "—"
        lines.append(f"| {r['level']:g} | {rdt} | {_g(r['period_s'], '.4g', 1e3)} | {defect} | "
                     f"{_g(r['tip_frequency'], '.5g')} | {_g(r['tip_amplitude'], '.4g', 1e6)} | "
                     f"{_g(r['Sh_mean'], '.5g')} | {_g(r['Sh_tail'], '.5g')} | {_g(r['enh_mean'], '.3f')} | "
                     f"{_g(r['enh_tail'], '.3f')} | {fsi_end} | {fsi_wall} | {_g(r['wall_s'], '.0f')} |")
    s0 = sorted({round(r["Sh_mean_0"], 6) for r in rows})
    t0 = sorted({round(r["Sh_tail_0"], 6) for r in rows})
    lines += ["", f"Static values (t = 0 of each replay, no Δt in them): Sh̄₀ = "
              f"{', '.join(f'{v:.5g}' for v in s0)}, Sh̄_tail,0 = {', '.join(f'{v:.5g}' for v in t0)}."]
    if res["bands"]:
        lines += ["", f"GCI of the three finest levels (formal order {res['formal_order']:g}, BDF2; "
                  "`verification.convergence.gci_table`; for the enhancements φ is in pp):", "",
                  res["gci_table"], ""]
        for q, b in res["bands"].items():
            label, unit, f = QUANTITIES[q]
            why = f" ({'; '.join(b['reasons'])})" if b["reasons"] else ""
            band = (f"band ± {100 * b['band']:.3g} % = ± {_g(b['absolute'], '.3g', f)} {unit} of the finest "
                    f"level's {_g(b['value'], '.5g', f)}" if math.isfinite(b["band"])
                    else f"no band (the finest level's value {_g(b['value'], '.5g', f)} {unit})")
            lines.append(f"- {label}: **{b['status']}**{why}; {band}")
    else:
        lines += ["", "No GCI: fewer than three levels."]
    if res["working_uncertainty"]:
        lines += ["", f"**At the working Δt = {res['working_dt']:g} s** (the 1 s replay's): each quantity "
                  "with its time-step half-width, the distance to the finest level plus that level's "
                  "band (`verification.stage4a_refinement.through_finest`, stage 4a's rule)", "",
                  "| quantity | value | ± time | relative | study |", "|---|---|---|---|---|"]
        for q, x in res["working_uncertainty"].items():
            label, unit, f = QUANTITIES[q]
            rel = "—" if not math.isfinite(x["relative"]) else f"{100 * x['relative']:.3g} %"
            lines.append(f"| {label}{f' [{unit}]' if unit else ''} | {_g(x['value'], '.5g', f)} | "
                         f"{_g(x['combined'], '.3g', f)} | {rel} | {x['status']} |")
    lines += ["", "Commands (per level, the FSI run, then the replay):", ""]
    for r in rows:
        if r["fsi"]:
            lines.append(f"- {r['level']:g} s, FSI: `{r['fsi']['command']}`")
        lines.append(f"- {r['level']:g} s, transport: `{r['command']}`")
    return "\n".join(lines) + "\n"


def figure(res: dict, path: Path) -> Path:
    """Each quantity against Δt; the finest level's band as an error bar and, where the
    convergence is monotonic, the Richardson value of the finest pair at Δt → 0 (dashed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = sorted(res["levels"], key=lambda r: r["level"])
    dt = np.array([r["level"] for r in rows])
    fig, axes = plt.subplots(2, 3, figsize=(10, 5.6), constrained_layout=True)
    for ax, (q, (label, unit, f)) in zip(axes.flat, QUANTITIES.items()):
        y = np.array([np.nan if r[q] is None else f * r[q] for r in rows], dtype=float)
        ax.plot(1e3 * dt, y, "o-", color="C0")
        b = res["bands"].get(q)
        if b and math.isfinite(b["band"]):
            ax.errorbar(1e3 * dt[0], y[0], yerr=f * b["absolute"], color="C3", capsize=4,
                        label=f"{b['status']}: ± {100 * b['band']:.2g} %")
            ext = b["finest"]["phi_ext21"]
            if b["finest"]["convergence"] == "monotonic" and math.isfinite(ext):
                ax.axhline(f * ext, color="C2", ls="--", lw=1, label="Richardson (finest pair)")
        elif b:
            ax.plot([], [], " ", label=b["status"])
        ax.set_xscale("log")
        ax.set_xticks(1e3 * dt, [f"{1e3 * v:.3g}" for v in dt])
        ax.minorticks_off()
        ax.set_xlabel("Δt [ms]")
        ax.set_title(label + (f" [{unit}]" if unit else ""), fontsize=10)
        if ax.get_legend_handles_labels()[1]:
            ax.legend(fontsize=7)
    fig.suptitle("stage 4b: the moving streamer against the time step (FSI + replayed transport)", fontsize=10)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write(res: dict, out: Path, command: str = "") -> list[Path]:
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / "stage4b_dt.json", out / "stage4b_dt.md"]
    paths[0].write_text(json.dumps(res, indent=1, default=float))
    paths[1].write_text(markdown(res, command))
    paths.append(figure(res, out / "stage4b_dt.png"))
    return paths


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", type=Path, help="replay run folders, one per Δt level")
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT)
    ap.add_argument("--working-dt", type=float, default=QUICK_DT,
                    help="the Δt whose uncertainty is reported (default: the 1 s replay's)")
    a = ap.parse_args(argv)
    if not (a.working_dt > 0 and math.isfinite(a.working_dt)):
        ap.error(f"--working-dt = {a.working_dt!r} is not allowed: it must be a positive time step [s]")
    try:
        res = study(a.runs, a.working_dt)
    except StudyError as exc:
        ap.error(str(exc))
    args = sys.argv[1:] if argv is None else list(argv)
    command = "python -m verification.stage4b_refinement " + " ".join(shlex.quote(str(x)) for x in args)
    for p in write(res, a.out, command):
        print("wrote", p)
    print(markdown(res, command))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
