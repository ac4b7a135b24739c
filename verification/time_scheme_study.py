"""Stage 4a: which time scheme the streamer's FSI needs — BDF2 against generalized-α.

    python -m verification.time_scheme_study [--levels 4e-4,2e-4,1e-4] [--rho 0.5] [--bdf2-levels ...]
        [--h 4e-5] [--end 0.25] [--runs results/time-scheme] [--reuse DIR,...] [--out DIR]
    python -m verification.time_scheme_study --render DIR     # rewrite the page from the JSON

The tail's flapping is a self-excited limit cycle: its amplitude is where the energy the wake
feeds in balances what is dissipated — and a time scheme's numerical damping is dissipation
too. BDF2 damps an oscillation resolved by N steps per period by about (2π/N)⁴/4 of its energy
per step; at the tip's ~190 Hz and Δt = 0.2 ms (26 steps per period) that is ~2 % per period,
enough to shift the cycle (stage 4b's Δt study: 57 µm at 0.2 ms, 63 µm at 0.1 ms). The
generalized-α method (Jansen, Whiting & Hulbert 2000; ``numerics.time.scheme =
"generalized-alpha"``) is also second order and A-stable, but damps the resolved frequencies far
less, and its high-frequency damping is chosen with ρ∞ (``numerics.time.rho_inf``).

Each scheme runs the standard scene (kicked steady start) on the quick FSI mesh (``--h`` on the
biofilm, :func:`verification.stage4a_refinement.level_sets`; ``--h 0``: the scene's own mesh) at each Δt to ``--end``, as a
``streamer run`` into ``RUNS/<scheme>-dt<Δt>`` (or a ``--reuse`` folder holding the same run).
The tip's frequency and amplitude over the last period before ``--end``, per scheme, go to
:func:`verification.convergence.mesh_band` (formal order 2); the table adds the cost (s per
step, Newton iterations per step, minutes per simulated second) and the distance of each run
from the finest generalized-α run. Writes ``time_scheme.json``, ``time_scheme.md`` and
``time_scheme.png`` (amplitude and frequency against Δt and against wall time).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from .convergence import gci_table, mesh_band
from .stage4a_refinement import QUICK_H, _series, analyse_level, ensure_level, level_sets

QUANTITIES = ("frequency", "amplitude")
FORMAL_ORDER = 2.0


def scheme_sets(scheme: str, rho_inf: float | None) -> list[str]:
    sets = [f"numerics.time.scheme={scheme!r}".replace("'", '"')]
    if scheme == "generalized-alpha":
        sets.append(f"numerics.time.rho_inf={rho_inf:g}")
    return sets


def label(scheme: str, rho_inf: float | None) -> str:
    return "BDF2" if scheme == "bdf2" else f"generalized-α, ρ∞ = {rho_inf:g}"


def amplification(scheme: str, rho_inf: float | None, omega_dt: float) -> complex:
    """The principal root of the scheme's step on dx/dt = iω x at ωΔt (modulus < 1: damping)."""
    z = 1j * omega_dt
    if scheme == "bdf2":
        return max(np.roots([1.5 - z, -2.0, 0.5]), key=abs)
    from streamer.solvers.stepping import generalized_alpha_parameters

    am, af, g = generalized_alpha_parameters(rho_inf)
    # (x_{n+1}, Δt ẋ_{n+1}) from (x_n, Δt ẋ_n): α_m ẋ_{n+1} + (1 − α_m) ẋ_n = iω (α_f x_{n+1} + (1 − α_f) x_n),
    # x_{n+1} = x_n + Δt ((1 − γ) ẋ_n + γ ẋ_{n+1})
    A = np.array([[-z * af, am], [1.0, -g]])
    B = np.array([[z * (1 - af), -(1 - am)], [1.0, 1 - g]])
    return max(np.linalg.eigvals(np.linalg.solve(A, B)), key=lambda r: abs(r) if abs(r - 1) < 0.9 else 0)


def loss_per_period(scheme: str, rho_inf: float | None, frequency: float, dt: float) -> float:
    """The share of an oscillation's amplitude the scheme's step removes per period at
    ``frequency`` [Hz] (linear theory: 1 − |r|^N, N = 1/(f Δt) steps per period)."""
    r = amplification(scheme, rho_inf, 2 * np.pi * frequency * dt)
    return float(1.0 - abs(r) ** (1.0 / (frequency * dt)))


#: how the runs shared the machine (the page's caption says so: wall times depend on it)
CONDITIONS = "one thread per run, two runs at a time"


def run(levels: list[float], schemes: list[tuple[str, float | None]], h: float = QUICK_H,
        end: float = 0.25, runs: Path = Path("results/time-scheme"), reuse: tuple[Path, ...] = (),
        bdf2_levels: list[float] | None = None, conditions: str = CONDITIONS) -> dict:
    out = {"scene": "standard", "h": h, "end": end, "levels": levels, "conditions": conditions,
           "series": []}
    for scheme, rho in schemes:
        rows = []
        for dt in (bdf2_levels or levels) if scheme == "bdf2" else levels:
            sets = level_sets("dt", dt, h if h > 0 else 1.0, dt, end)
            if h <= 0:  # the scene's own (shipped) mesh
                sets = [x for x in sets if not x.startswith("numerics.mesh.")]
            sets += scheme_sets(scheme, rho) + ["numerics.replay.record_window=0.025"]
            tag = "bdf2" if scheme == "bdf2" else f"ga{rho:g}"
            folder, how = ensure_level(Path(runs) / f"{tag}-dt{dt:g}", "standard", sets, end, list(reuse))
            row = {"dt": dt, "how": how, **analyse_level(folder, end)}
            s = _series(folder)
            keep = s["t"] <= end + 1e-9
            row["newton_per_step"] = float(np.mean(s["newton_iterations"][keep][1:]))
            row["min_per_sim_s"] = row["s_per_step"] / dt / 60.0
            row["steps_per_period"] = 1.0 / (row["frequency"] * dt) if np.isfinite(row["frequency"]) else np.nan
            row["loss_per_period"] = (loss_per_period(scheme, rho, row["frequency"], dt)
                                      if np.isfinite(row["frequency"]) else np.nan)
            rows.append(row)
            print(f"{label(scheme, rho)}, dt {dt:g}: {how} {folder}: f = {row['frequency']:.5g} Hz, "
                  f"A = {row['amplitude'] * 1e6:.4g} µm, {row['s_per_step']:.3g} s/step", flush=True)
        bands = {}
        ok = [r for r in rows if all(np.isfinite(r[q]) and r[q] > 0 for q in QUANTITIES)]
        if len(ok) >= 3:
            ok = sorted(ok, key=lambda r: r["dt"])
            bands = {q: mesh_band([r["dt"] for r in ok], [r[q] for r in ok], FORMAL_ORDER) for q in QUANTITIES}
        out["series"].append({"scheme": scheme, "rho_inf": rho, "label": label(scheme, rho), "rows": rows,
                              "bands": {q: b.as_dict() for q, b in bands.items()},
                              "gci_table": gci_table({q: b.finest for q, b in bands.items()}) if bands else ""})
    return out


def _reference(res: dict) -> dict | None:
    """The finest generalized-α run (the least damped, best resolved one), if there is one."""
    ga = [s for s in res["series"] if s["scheme"] == "generalized-alpha" and s["rows"]]
    if not ga:
        return None
    best = max(ga, key=lambda s: s["rho_inf"])
    return min(best["rows"], key=lambda r: r["dt"])


def markdown(res: dict) -> str:
    ref = _reference(res)
    lines = [f"**The streamer's tip under Δt refinement, BDF2 and generalized-α** (standard scene, "
             "kicked steady start, " + (f"FSI mesh h = {res['h']:g} m on the biofilm" if res["h"] > 0 else
                                        f"the scene's own FSI mesh ({_scene_h(res) * 1e6:g} µm on the biofilm)")
             + ", tip motion over the last "
             f"period before t = {res['end']:g} s; s/step and minutes per simulated second on a 2-core "
             "machine, " + res.get("conditions", CONDITIONS) + "; the scheme's damping per period: the share of an "
             "oscillation's amplitude its step removes per period at the run's frequency, linear theory "
             "1 − |r(iωΔt)|^N, `amplification`"
             + (f"; Δ: difference from the finest generalized-α run (ρ∞ = {ref and _ref_rho(res)}, "
                f"Δt = {ref['dt']:g} s)" if ref else "") + ")", "",
             "| scheme | Δt [s] | steps per period | scheme's damping per period | frequency [Hz] | "
             "amplitude [µm] | Δf | ΔA | Newton its/step | s/step | min per sim. s | limit cycle | min det F |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for s in res["series"]:
        for r in sorted(s["rows"], key=lambda r: -r["dt"]):
            df = da = "—"
            if ref is not None:
                df = f"{100 * (r['frequency'] / ref['frequency'] - 1):+.2f} %"
                da = f"{100 * (r['amplitude'] / ref['amplitude'] - 1):+.1f} %"
            lines.append(f"| {s['label']} | {r['dt']:g} | {r.get('steps_per_period', np.nan):.1f} | "
                         f"{100 * r.get('loss_per_period', np.nan):.2g} % | "
                         f"{r['frequency']:.2f} | {r['amplitude'] * 1e6:.2f} | "
                         f"{df} | {da} | {r['newton_per_step']:.2f} | {r['s_per_step']:.3g} | "
                         f"{r['min_per_sim_s']:.1f} | {'yes' if r['periodic'] else 'no'} | "
                         f"{r['min_det_fluid']:.3f} |")
    for s in res["series"]:
        if not s["bands"]:
            continue
        lines += ["", f"{s['label']}: the three finest levels (formal order 2, "
                  "`verification.convergence.mesh_band`)", "", s["gci_table"], ""]
        for q, b in s["bands"].items():
            lines.append(f"- {q}: **{b['status']}**; band ± {100 * b['band']:.3g} % of the finest level's "
                         f"{b['value']:.5g}" + (f" ({'; '.join(b['reasons'])})" if b.get("reasons") else ""))
    lines += ["", "Commands (each level's run folder):", ""]
    for s in res["series"]:
        for r in s["rows"]:
            lines.append(f"- {s['label']}, Δt {r['dt']:g} s: `{r['command']}`")
    return "\n".join(lines)


def _scene_h(res: dict) -> float:
    from streamer.scene import load_scene

    return load_scene(res["scene"]).numerics.interface_size


def _ref_rho(res: dict) -> str:
    ga = [s for s in res["series"] if s["scheme"] == "generalized-alpha" and s["rows"]]
    return f"{max(s['rho_inf'] for s in ga):g}"


def figure(res: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 3, figsize=(13, 3.8), constrained_layout=True)
    for s in res["series"]:
        rows = sorted(s["rows"], key=lambda r: r["dt"])
        dt = np.array([r["dt"] for r in rows]) * 1e3
        f = np.array([r["frequency"] for r in rows])
        A = np.array([r["amplitude"] for r in rows]) * 1e6
        wall = np.array([r["min_per_sim_s"] for r in rows])
        ax[0].plot(dt, A, "o-", label=s["label"])
        ax[1].plot(dt, f, "o-", label=s["label"])
        ax[2].plot(wall, A, "o-", label=s["label"])
    ax[0].set(xlabel="Δt [ms]", ylabel="tip amplitude [µm]", xscale="log")
    ax[1].set(xlabel="Δt [ms]", ylabel="tip frequency [Hz]", xscale="log")
    ax[2].set(xlabel="wall time [min per simulated second]", ylabel="tip amplitude [µm]", xlim=(0, None))
    from matplotlib.ticker import NullFormatter, ScalarFormatter

    levels = sorted({r["dt"] * 1e3 for s in res["series"] for r in s["rows"]})
    for a in ax:
        a.grid(True, which="both", alpha=0.3)
        a.xaxis.set_minor_formatter(NullFormatter())
        a.xaxis.set_major_formatter(ScalarFormatter())
    for a in ax[:2]:
        a.set_xticks(levels)
    ax[0].legend(fontsize=8)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def bench_markdown(paths: list[Path]) -> str:
    """The step costs of ``verification.bench_fsi`` runs (one JSON each) as one table."""
    rows = []
    for p in paths:
        b = json.loads(Path(p).read_text())
        w, c, n = b["wall_s"], b["counts"], b["steps"]
        rows.append({"level": b["level"], "unknowns": b["unknowns"],
                     "scheme": label(b.get("time_scheme", "bdf2"), b.get("rho_inf")), "dt": b["dt_s"],
                     "steps": n, "values": (c["newton_iterations"] / n, c["factorizations"] / n,
                                            w["per_step"], w["factorization"] / n, w["back_solve"] / n,
                                            (w["residual_assembly"] + w["jacobian_assembly"]) / n),
                     "minutes": b["minutes_per_simulated_second"], "file": Path(p).name, "start": b["start"]})
    rows.sort(key=lambda r: (r["unknowns"], r["scheme"], -r["dt"]))
    lines = ["| mesh (unknowns) | scheme | Δt [s] | steps | Newton its | factorisations | s/step | "
             "factorising | back-solves | assembly | min/sim. s |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        its, facts, *seconds = r["values"]
        lines.append(f"| {r['level']} ({r['unknowns']}) | {r['scheme'].replace('generalized-α, ', 'GA ')} | "
                     f"{r['dt']:g} | {r['steps']} | {its:.2f} | {facts:.2f} | "
                     + " | ".join(f"{v:.3f}" for v in seconds) + f" | {r['minutes']:.1f} |")
    lines += ["", "Per step: Newton iterations, factorisations, and the seconds of the step, of its "
              "factorisations, back-solves and assembly (residuals and Jacobians); GA: generalized-α."]
    starts: dict[str, list[str]] = {}
    for r in rows:
        starts.setdefault(r["start"], []).append(r["level"])
    lines += ["", "Files, in the order of the rows: " + ", ".join(f"`{r['file']}`" for r in rows) + "."]
    lines += ["", "Starts: " + "; ".join(
        f"{', '.join(dict.fromkeys(levels))} rows: {start}" for start, levels in starts.items())]
    return "\n".join(lines)


def write(res: dict, out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    (out / "time_scheme.json").write_text(json.dumps(res, indent=1, default=float))
    render(out)


def render(out: Path) -> None:
    res = json.loads((out / "time_scheme.json").read_text())
    (out / "time_scheme.md").write_text(
        "<!-- generated by python -m verification.time_scheme_study -->\n\n" + markdown(res) + "\n")
    figure(res, out / "time_scheme.png")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--levels", default="4e-4,2e-4,1e-4", help="Δt levels [s], comma-separated")
    ap.add_argument("--rho", default="0.5", help="ρ∞ of the generalized-α series, comma-separated")
    ap.add_argument("--bdf2-levels", default="", help="the BDF2 series' Δt levels (default: --levels)")
    ap.add_argument("--no-bdf2", action="store_true", help="leave the BDF2 series out")
    ap.add_argument("--h", type=float, default=QUICK_H,
                    help="FSI mesh size on the biofilm [m] (the others scale with it); 0: the scene's own mesh")
    ap.add_argument("--end", type=float, default=0.25)
    ap.add_argument("--runs", default="results/time-scheme", help="folder for the run folders")
    ap.add_argument("--reuse", default="", help="comma-separated run folders that may serve as levels")
    ap.add_argument("--out", default="lessons/verification/generated/time_scheme")
    ap.add_argument("--conditions", default=CONDITIONS,
                    help=f"how the runs shared the machine, for the caption (default: {CONDITIONS!r})")
    ap.add_argument("--render", metavar="DIR", help="only rewrite the page of DIR from its JSON")
    ap.add_argument("--bench", nargs="+", metavar="JSON", help="only tabulate these verification.bench_fsi "
                    "results (into OUT/time_scheme_bench.md)")
    a = ap.parse_args(argv)
    if a.bench:
        out = Path(a.out)
        out.mkdir(parents=True, exist_ok=True)
        text = bench_markdown([Path(p) for p in a.bench])
        (out / "time_scheme_bench.md").write_text(
            "<!-- generated by python -m verification.time_scheme_study --bench ... -->\n\n" + text + "\n")
        print(text)
        return
    if a.render:
        render(Path(a.render))
        return
    levels = [float(v) for v in a.levels.split(",")]
    bdf2_levels = [float(v) for v in a.bdf2_levels.split(",") if v] or None
    rhos = [float(v) for v in a.rho.split(",") if v]
    for r in rhos:
        if not 0.0 <= r <= 1.0:
            ap.error(f"--rho {r:g} is not allowed: rho_inf lies in [0, 1]")
    if any(v <= 0 or v >= a.end for v in levels + (bdf2_levels or [])):
        ap.error(f"--levels {a.levels} is not allowed: each Δt must lie in (0, --end)")
    schemes = ([] if a.no_bdf2 else [("bdf2", None)]) + [("generalized-alpha", r) for r in rhos]
    res = run(levels, schemes, a.h, a.end, Path(a.runs), tuple(Path(p) for p in a.reuse.split(",") if p),
              bdf2_levels, a.conditions)
    write(res, Path(a.out))
    print(markdown(res))


if __name__ == "__main__":
    main()
