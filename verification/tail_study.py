"""Stage 4b: which of the paper's unstated tail choices moves the enhancement?

    python -m verification.tail_study [--variants shipped,total-4.5d,centre-4.5d,root-0.5d]
        [--dt 2e-4] [--dt-of VARIANT=DT ...] [--end 0.25] [--replay-end 1.0] [--no-replay] [--jobs 2]
        [--runs runs/tail] [--out lessons/verification/generated/tail_study]
    python -m verification.tail_study --render DIR   # rewrite the table and figure from the JSON

The paper gives its streamer as "length/width ratio L/d = 4.5" and a drawing (its Fig. 1b, not in
its text). The shipped construction (``streamer.params.SHIPPED_TAIL``, chosen on the paper's
*static* facts by ``verification.geometry_study``) measures L = 4.5 d from the head's rear point
and gives the tail a root 0.75 d wide. Each variant changes one of these readings, in lengths of
the scene's own head diameter d:

- ``shipped``: the shipped construction;
- ``total-4.5d``: the whole streamer, front to tip, is 4.5 d long (the tail 3.5 d);
- ``centre-4.5d``: 4.5 d from the head's centre to the tip (the tail 4.0 d);
- ``root-0.5d``, ``root-0.3d``: a narrower root (0.5 d, 0.3 d), a more flexible tail;
- ``tail-<x>d``, ``root-<x>d``: any other tail length (from the head's rear point) or root width,
  in head diameters (``tail-3.75d``, ``root-0.4d``): a scan.

For each, the ``standard`` scene's FSI runs on the quick FSI mesh (40 µm on the surface,
:func:`verification.stage4a_refinement.level_sets`; ``--fsi-h H``: H on the surface, 0: the
scene's own 20 µm mesh) with generalized-α (ρ∞ = 0.5) from the
kicked static state to ``--end``, recording its last 25 ms; then the substrate is replayed from
the static state for ``--replay-end`` seconds on the quick transport mesh (10 µm on the surface:
the stage 4b page's quick pair). A folder that already holds the same finished run is reused; an
interrupted one resumes from its checkpoint. Each process runs single-threaded, so ``--jobs 2``
runs two variants at a time on two cores.

Before the moving runs, each variant's *static* facts on the paper's transport mesh (the stage 3
static scene at refinement factor ``--static-level``, 1 = the paper's 5 µm;
:func:`verification.geometry_study.solve_variant`, cached in ``RUNS/static-<variant>.json``): Sh̄₀
and the tail plateau beside the paper's 25.7 and 13–14 (``--static-level 0``: none).

Per variant: the tip's frequency f and amplitude A over the last period before ``--end``
(:func:`verification.stage4a_refinement.analyse_level`), its speed amplitude 2π f A against u0,
and the transport's Sh̄₀, the enhancements of Sh̄ and Sh̄_tail over the last tip period and the
largest local increase near the tip (:func:`verification.stage4b_compare.analyse`, the paper
table's windows). Writes ``tail_study.json``, ``tail_study.md`` and ``tail_study.png``.

The quick meshes do not resolve the head's boundary layer (Sh̄₀ ≈ 33 against 25.7), so the
variants are compared with each other, not with the paper's static numbers.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path


from streamer.params import SHIPPED_TAIL, TABLE1
from streamer.scene import SceneError, load_scene

from .outputs import StudyError, command_line, write_study
from .stage4a_refinement import QUICK_H, _series, analyse_level, ensure_level, level_sets
from .tables import format_or_dash
from .time_scheme_study import scheme_sets

DEFAULT_OUT = Path("lessons/verification/generated/tail_study")
SCENE = "standard"
#: each variant: what it reads differently, and its geometry in units of the head diameter d
#: (``tail_length``: from the head's rear point; ``root_width``); None keeps the shipped value
VARIANTS = {
    "shipped": ("the shipped construction: L = 4.5 d behind the head's rear point, root 0.75 d", None, None),
    "total-4.5d": ("the whole streamer, front to tip, 4.5 d long", 3.5, None),
    "centre-4.5d": ("4.5 d from the head's centre to the tip", 4.0, None),
    "root-0.5d": ("the tail's root 0.5 d wide", None, 0.5),
    "root-0.3d": ("the tail's root 0.3 d wide", None, 0.3),
}
DEFAULT_VARIANTS = ("shipped", "total-4.5d", "centre-4.5d", "root-0.5d")
#: the quick transport mesh of the stage 4b page (surface / biofilm / wake / far sizes [m] for
#: the paper's d = 333 µm; scaled with the scene's own d)
QUICK_TRANSPORT = {"interface_size": 1e-5, "biofilm_size": 1.33e-5, "wake_size": 4e-5, "far_size": 2e-4}
PAPER_D = TABLE1.head_diameter
RECORD_WINDOW = 0.025
RHO_INF = 0.5
DEFAULT_DT = 2e-4
#: the figure's window of the tip's limit cycle [s]
LAST_WINDOW = 0.012


def variant_reading(variant: str) -> tuple[str, float | None, float | None]:
    """``variant``'s reading, tail length and root width in head diameters (None: the shipped one):
    a named variant of :data:`VARIANTS`, or ``tail-<x>d`` / ``root-<x>d``."""
    if variant in VARIANTS:
        return VARIANTS[variant]
    kind, _, rest = variant.partition("-")
    try:
        x = float(rest[:-1]) if rest.endswith("d") else math.nan
    except ValueError:
        x = math.nan
    if kind in ("tail", "root") and math.isfinite(x) and x > 0:
        if kind == "tail":
            return f"the tail {x:g} d long behind the head's rear point", x, None
        return f"the tail's root {x:g} d wide", None, x
    raise StudyError(f"--variants {variant!r} is not allowed: expected one of {', '.join(VARIANTS)}, "
                     "or tail-<x>d / root-<x>d with a number x > 0 (in head diameters)")


def geometry_sets(variant: str, d: float) -> list[str]:
    """The ``--set`` overrides of ``variant``'s tail for a head of diameter ``d`` [m]."""
    _, length, root = variant_reading(variant)
    sets = []
    if length is not None:
        sets.append(f"geometry.tail.length={length * d:.6g}")
    if root is not None:
        sets.append(f"geometry.tail.root_width={root * d:.6g}")
    return sets


def fsi_sets(variant: str, d: float, dt: float, end: float, h: float | None = None) -> list[str]:
    """The FSI run of ``variant``: the mesh of surface size ``h`` [m] (None: the quick mesh, scaled
    with d; 0: the scene's own mesh), Δt, generalized-α, the last 25 ms recorded."""
    sets = level_sets("dt", dt, QUICK_H * d / PAPER_D if h is None or h == 0 else h, dt, end)
    if h == 0:
        sets = [x for x in sets if not x.startswith("numerics.mesh.")]
    return (sets + scheme_sets("generalized-alpha", RHO_INF)
            + [f"numerics.replay.record_window={RECORD_WINDOW:g}"] + geometry_sets(variant, d))


def replay_sets(variant: str, d: float, dt: float, source: Path, end: float,
                h: float | None = None, paper_transport: bool = False) -> list[str]:
    """The replayed transport of ``variant``: the FSI's meshes and scheme, the quick transport mesh
    (``paper_transport``: the scene's own, the paper's sizes), from the static state to ``end``."""
    mesh = [s for s in fsi_sets(variant, d, dt, end, h) if s.startswith("numerics.mesh.")]
    tmesh = [] if paper_transport else [f"numerics.transport_mesh.{k}={v * d / PAPER_D:.6g}"
                                        for k, v in QUICK_TRANSPORT.items()]
    return (mesh + tmesh + scheme_sets("generalized-alpha", RHO_INF) + geometry_sets(variant, d)
            + [f"numerics.time.dt={dt:g}", "physics.transport=replay", f"numerics.replay.source={source}",
               f"numerics.time.end={end:g}", "numerics.time.checkpoint_interval=0.05"])


STATIC_KEYS = ("Sh_mean", "Sh_head", "Sh_tail", "Sh_plateau", "head_min_Sh", "separation_angle", "drag",
               "h", "elements", "wall_time_s")


def static_facts(variant: str, level: float, runs: Path) -> dict:
    """Sh̄₀, the tail plateau and the rest of :data:`STATIC_KEYS` of ``variant``'s static streamer
    at the geometry study's refinement factor ``level`` (the paper's Table 1 scale), cached in
    ``runs/static-<variant>.json``."""
    from .geometry_study import TailVariant, solve_variant

    cache = Path(runs) / f"static-{variant}.json"
    _, length, root = variant_reading(variant)
    key = {"variant": variant, "level": level, "length": length, "root": root}
    if cache.exists():
        got = json.loads(cache.read_text())
        if got.get("key") == key:
            return got["facts"]
    member = TailVariant(variant, SHIPPED_TAIL.attachment, SHIPPED_TAIL.taper,
                         root if root is not None else SHIPPED_TAIL.root_width_ratio)
    extra = [] if length is None else [f"geometry.tail.length={length * PAPER_D:.6g}"]
    row = solve_variant(member, level, extra=extra)["row"]
    facts = {k: row.get(k) for k in STATIC_KEYS}
    cache.write_text(json.dumps({"key": key, "facts": facts}, indent=1, default=float))
    return facts


def _dt_tag(dt: float) -> str:
    """The run folders' suffix for a Δt other than the default: a checkpoint resumes whatever Δt
    it is given, so runs at two Δt must not share a folder."""
    return "" if dt == DEFAULT_DT else f"-dt{dt:g}"


def _variant(variant: str, d: float, u0: float, dt: float, end: float, replay_end: float | None,
             runs: Path, static_level: float = 0.0, h: float | None = None,
             paper_transport: bool = False) -> dict:
    from .stage4b_compare import analyse

    fsi_folder, how = ensure_level(runs / f"fsi-{variant}{_dt_tag(dt)}", SCENE, fsi_sets(variant, d, dt, end, h),
                                   end, [])
    tip = analyse_level(fsi_folder, end)
    sc = load_scene(SCENE, geometry_sets(variant, d))
    row = {"variant": variant, "reading": variant_reading(variant)[0], "dt": dt, "fsi": {"how": how, **tip},
           "tail_length_d": sc.geometry.tail_length / d, "root_width_d": sc.geometry.tail_root_width / d,
           "tip_speed_u0": 2 * math.pi * tip["frequency"] * tip["amplitude"] / u0}
    if static_level > 0:
        row["static"] = static_facts(variant, static_level, runs)
        print(f"{variant}: static Sh0 = {row['static']['Sh_mean']:.4g}, plateau = {row['static']['Sh_plateau']:.4g}",
              flush=True)
    print(f"{variant}: FSI {how} {fsi_folder}: f = {tip['frequency']:.5g} Hz, A = {1e6 * tip['amplitude']:.4g} µm",
          flush=True)
    if replay_end is not None:
        # a transport run matches only its own scene record, so ensure_level serves the replay too
        folder, how = ensure_level(runs / f"replay-{variant}{_dt_tag(dt)}", SCENE,
                                   replay_sets(variant, d, dt, fsi_folder, replay_end, h, paper_transport),
                                   replay_end, [])
        row["replay"] = {"how": how, **analyse(folder, variant)}
        print(f"{variant}: replay {how} {folder}: dSh = {row['replay']['enh_mean']:+.2f} %, "
              f"dSh_tail = {row['replay']['enh_tail']:+.2f} %", flush=True)
    return row


def run(variants: list[str], dt: float = DEFAULT_DT, end: float = 0.25, replay_end: float | None = 1.0,
        runs: Path = Path("runs/tail"), jobs: int = 2, static_level: float = 1.0,
        h: float | None = None, dt_of: dict[str, float] | None = None,
        paper_transport: bool = False) -> dict:
    """The study (module docstring); ``replay_end`` None: the FSI only; ``dt_of``: a Δt of its own
    for some variants (a more flexible tail whose Newton steps fail at the common Δt)."""
    dt_of = dict(dt_of or {})
    for v, x in dt_of.items():
        if v not in variants:
            raise StudyError(f"--dt-of {v}={x:g} is not allowed: {v!r} is not among --variants")
        if not x > 0:
            raise StudyError(f"--dt-of {v}={x!r} is not allowed: expected a time step > 0 s")
    if not variants:
        raise StudyError("--variants '' is not allowed: expected at least one variant")
    for v in variants:
        geometry_sets(v, 1.0)  # an unknown name is an error before anything runs
    if not dt > 0:
        raise StudyError(f"--dt {dt!r} is not allowed: expected a time step > 0 s")
    if not end > 2 * RECORD_WINDOW:
        raise StudyError(f"--end {end!r} is not allowed: expected more than {2 * RECORD_WINDOW:g} s "
                         "(the recorded window and a start before it)")
    if replay_end is not None and not replay_end > dt:
        raise StudyError(f"--replay-end {replay_end!r} is not allowed: expected more than one step ({dt:g} s)")
    if jobs < 1:
        raise StudyError(f"--jobs {jobs!r} is not allowed: expected at least 1")
    if h is not None and not h >= 0:
        raise StudyError(f"--fsi-h {h!r} is not allowed: expected a mesh size > 0 m, or 0 for the scene's own mesh")
    if not (static_level == 0 or 0.5 <= static_level <= 4):
        raise StudyError(f"--static-level {static_level!r} is not allowed: expected 0 (none) or a "
                         "refinement factor in [0.5, 4] (1: the paper's mesh)")
    base = load_scene(SCENE)
    d, u0 = base.geometry.head_diameter, base.boundaries.inlet_velocity
    try:
        for v in variants:  # every scene is valid before the first run starts
            load_scene(SCENE, fsi_sets(v, d, dt_of.get(v, dt), end, h))
    except SceneError as exc:
        raise StudyError(str(exc)) from exc
    runs = Path(runs)
    runs.mkdir(parents=True, exist_ok=True)
    with ThreadPoolExecutor(max_workers=jobs) as pool:
        rows = list(pool.map(lambda v: _variant(v, d, u0, dt_of.get(v, dt), end, replay_end, runs, static_level, h,
                                              paper_transport),
                             variants))
    return {"scene": SCENE, "head_diameter": d, "inlet_velocity": u0, "dt": dt, "end": end,
            "static_level": static_level, "fsi_h": h, "paper_transport": paper_transport,
            "replay_end": replay_end, "scheme": "generalized-alpha", "rho_inf": RHO_INF, "rows": rows}


def static_misfit(st: dict) -> tuple[float | None, bool]:
    """The geometry study's rule on one variant's static facts: the misfit (relative distance to
    Sh̄₀ = 25.7 plus to the 13–14 plateau, :func:`verification.geometry_study.misfit`, here from the
    one level's values) and whether the variant qualifies (its flow separates on the head, and
    the head's smallest local Sh lies below the tail plateau: the paper's trough at point II)."""
    from .geometry_study import misfit

    if not st or st.get("Sh_mean") is None or st.get("Sh_plateau") is None:
        return None, False
    m = misfit({"Sh_mean": {"value": st["Sh_mean"]}, "Sh_plateau": {"value": st["Sh_plateau"]}})
    ok = st.get("separation_angle") is not None and st.get("head_min_Sh") is not None \
        and st["head_min_Sh"] < st["Sh_plateau"]
    return m, ok


def _misfit_cell(st: dict) -> str:
    m, ok = static_misfit(st)
    return "—" if m is None else f"{100 * m:.1f} %" + ("" if ok else " (no trough on the head)")


def _mesh(res: dict) -> str:
    h = res.get("fsi_h")
    return ("of the quick preset (40 µm on the surface)" if h is None
            else "the scene ships" if h == 0 else f"of {1e6 * h:g} µm on the surface")


def _ordered(rows: list[dict]) -> list[dict]:
    """Rows by root width (widest first), then by tail length: the length scan reads downwards."""
    return sorted(rows, key=lambda r: (-round(r["root_width_d"], 6), r["tail_length_d"]))


def markdown(res: dict, command: str) -> str:
    rows = _ordered(res["rows"])
    lines = [f"<!-- generated by {command} -->", "",
             "**The tail's readings: static facts and motion** (lengths in head diameters d; static: "
             + (f"the stage 3 static streamer on the paper's mesh × {res['static_level']:g}, beside the "
                "paper's Sh̄₀ = 25.7 and tail plateau 13–14, and the geometry study's misfit from them"
                if res.get("static_level") else "not run")
             + f"; motion: the FSI mesh {_mesh(res)}, generalized-α "
             f"ρ∞ = {res['rho_inf']:g}, the tip over the last period before "
             f"{res['end']:g} s)", "",
             "| variant | tail / d | root / d | Sh̄₀ static | tail plateau | static misfit | Δt [ms] | f [Hz] "
             "| A [µm] | tip speed / u0 |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        t, st = r["fsi"], r.get("static") or {}
        lines.append("| " + " | ".join([
            r["variant"], f"{r['tail_length_d']:.2f}", f"{r['root_width_d']:.2f}", format_or_dash(st.get("Sh_mean"), ".2f"),
            format_or_dash(st.get("Sh_plateau"), ".2f"), _misfit_cell(st), f"{1e3 * r.get('dt', res['dt']):g}",
            format_or_dash(t["frequency"], ".1f"), format_or_dash(1e6 * t["amplitude"], ".1f"), format_or_dash(r["tip_speed_u0"], ".3f")]) + " |")
    if any(r.get("replay") for r in rows):
        lines += ["", f"**The enhancement** (the substrate replayed from the static state for "
                  f"{res['replay_end']:g} s on the "
                  + ("scene's own transport mesh (the paper's sizes)" if res.get("paper_transport")
                     else "quick transport mesh") + "; over its last tip period, in per cent of "
                  "the static values of the same meshes; near the tip: the largest local increase of the "
                  "period-mean Sh within d/2 of the tail's end)", "",
                  "| variant | Sh̄₀ (the replay's meshes) | ΔSh̄ | largest ΔSh̄ | Sh̄_tail,0 | ΔSh̄_tail | near the tip |",
                  "|---|---|---|---|---|---|---|"]
        for r in rows:
            p = r.get("replay")
            if not p:
                lines.append(f"| {r['variant']} | — | — | — | — | — | — |")
                continue
            lines.append("| " + " | ".join([
                r["variant"], f"{p['Sh_mean_0']:.2f}", f"{p['enh_mean']:+.2f} %", f"{p['enh_mean_max']:+.2f} %",
                f"{p['Sh_tail_0']:.2f}", f"{p['enh_tail']:+.2f} %",
                "—" if p["near_tip"] is None else f"{p['near_tip']:+.0f} %"]) + " |")
    lines += ["", "Variants: " + "; ".join(f"`{r['variant']}`: {r['reading']}" for r in rows) + "."]
    return "\n".join(lines) + "\n"


def figure(res: dict, path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    has_replay = any(r.get("replay") for r in res["rows"])
    fig, axes = plt.subplots(1, 3 if has_replay else 1, figsize=(13 if has_replay else 6, 3.8),
                             constrained_layout=True, squeeze=False)
    axes = axes[0]
    d = res["head_diameter"]
    for i, r in enumerate(_ordered(res["rows"])):
        c = f"C{i}"
        folder = Path(r["fsi"]["folder"])
        if (folder / "series.csv").exists():
            s = _series(folder)
            last = s["t"] >= s["t"][-1] - LAST_WINDOW
            axes[0].plot(1e3 * (s["t"][last] - s["t"][-1]), s["tip_uy"][last] / d, color=c, lw=1.0,
                         label=r["variant"])
        p = r.get("replay")
        if p:
            rf = Path(p["folder"])
            if (rf / "series.csv").exists():
                s = _series(rf)
                axes[1].plot(s["t"], 100 * (s["Sh_mean"] / s["Sh_mean"][0] - 1), color=c, lw=0.7, label=r["variant"])
            v = r["tip_speed_u0"]
            axes[2].plot(v, p["enh_mean"], "o", color=c, label=f"{r['variant']}: Sh̄")
            axes[2].plot(v, p["enh_tail"], "s", color=c, mfc="none", label=f"{r['variant']}: Sh̄_tail")
    axes[0].set_xlabel("t − t_end [ms]")
    axes[0].set_title(f"tip displacement u_y / d, the last {1e3 * LAST_WINDOW:g} ms of the FSI", fontsize=10)
    if axes[0].get_legend_handles_labels()[0]:
        axes[0].legend(fontsize=7)
    if has_replay:
        axes[1].set_xlabel("t [s] (replay)")
        axes[1].set_title("Sh̄ / Sh̄₀ − 1 [%]", fontsize=10)
        axes[2].set_xlabel("tip speed amplitude / u0")
        axes[2].set_title("last tip period: enhancement [%]", fontsize=10)
        axes[2].legend(fontsize=6, ncol=2)
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.axhline(0, color="k", lw=0.5)
    fig.suptitle("stage 4b: the tail's readings (quick meshes)", fontsize=10)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def render(out: Path, command: str) -> list[Path]:
    p = Path(out) / "tail_study.json"
    try:
        res = json.loads(p.read_text())
    except (OSError, ValueError) as exc:
        raise StudyError(f"--render {str(out)!r} is not allowed: {exc}; expected a folder with tail_study.json")
    return write_study(Path(out), "tail_study", res, markdown(res, res.get("command", command)), figure)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--variants", default=",".join(DEFAULT_VARIANTS),
                    help=f"comma-separated, of: {', '.join(VARIANTS)}")
    ap.add_argument("--dt", type=float, default=DEFAULT_DT, help="FSI and transport time step [s]")
    ap.add_argument("--end", type=float, default=0.25, help="FSI end time [s]")
    ap.add_argument("--replay-end", type=float, default=1.0, help="replayed transport end time [s]")
    ap.add_argument("--no-replay", action="store_true", help="the FSI only")
    ap.add_argument("--dt-of", action="append", default=[], metavar="VARIANT=DT",
                    help="a time step of its own for one variant (repeatable)")
    ap.add_argument("--fsi-h", type=float, default=None,
                    help="FSI mesh size on the surface [m] (default: the quick 40 µm; 0: the scene's own mesh)")
    ap.add_argument("--paper-transport", action="store_true",
                    help="replay on the scene's own transport mesh (the paper's sizes) instead of the quick one")
    ap.add_argument("--static-level", type=float, default=1.0,
                    help="refinement factor of the static runs (1: the paper's mesh; 0: none)")
    ap.add_argument("--jobs", type=int, default=2, help="variants run at a time (each single-threaded)")
    ap.add_argument("--runs", type=Path, default=Path("runs/tail"))
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT)
    ap.add_argument("--render", type=Path, help="rewrite the table and figure from DIR/tail_study.json")
    a = ap.parse_args(argv)
    command = command_line("verification.tail_study", argv)
    try:
        if a.render:
            render(a.render, command)
            return 0
        dt_of = {}
        for item in a.dt_of:
            v, _, x = item.partition("=")
            try:
                dt_of[v] = float(x)
            except ValueError:
                raise StudyError(f"--dt-of {item!r} is not allowed: expected VARIANT=DT, DT in seconds") from None
        res = run([v for v in a.variants.split(",") if v], a.dt, a.end,
                  None if a.no_replay else a.replay_end, a.runs, a.jobs, a.static_level, a.fsi_h, dt_of,
                  a.paper_transport)
    except StudyError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    res["command"] = command
    write_study(a.out, "tail_study", res, markdown(res, command), figure)
    return 0


if __name__ == "__main__":
    sys.exit(main())
