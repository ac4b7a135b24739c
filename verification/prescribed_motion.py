"""Stage 4b: how much tail motion would the paper's enhancement need? The tail's recorded motion,
prescribed at a larger amplitude.

    python -m verification.prescribed_motion [--scales 0.5,1,2,3] [--end 0.06] [--replay-end 1.0]
        [--source-end 0.25] [--dt 2e-4] [--fsi-h H] [--mesh-motion-radius R] [--mesh-stiffening CHI]
        [--jobs 1] [--runs runs/prescribed] [--reuse DIR ...]
        [--out lessons/verification/generated/prescribed_motion]
    python -m verification.prescribed_motion --render DIR   # rewrite the table and figure from the JSON

The flapping tail of our FSI moves its tip at about 0.2 u0 and raises Sh̄ by about 1 % where the
paper reports +11 % (tail +27 %). The paper's own explanation is the tip's speed relative to
the liquid. This study asks how fast the tip would have to move for our transport to give the
paper's numbers, with everything else held: the shipped streamer's recorded limit cycle (its
shape, its frequency f, its phase between points of the tail) is imposed on the tail at
``scale`` times its displacement and velocity (``physics.tail_motion = "prescribed"``,
:class:`streamer.physics.fsi.PrescribedMotion`), the liquid answers it on the moving mesh
(Navier–Stokes, ALE; the tail's elastodynamics is dropped), and the substrate is replayed
through the new flow's cycle as in the other studies.

1. The source: the ``standard`` scene's FSI on the quick FSI mesh (40 µm on the surface;
   ``--fsi-h H``: H on the surface, 0: the scene's own 20 µm mesh), with
   generalized-α (ρ∞ = 0.5) at ``--dt``, the mesh moving within R = 0.5 mm of the tail at Newton
   tolerance 1e-5 (the mesh-motion page's setting, which moves the tip by < 0.01 %), from the
   kicked static state to ``--source-end``, recording its last 25 ms; and its substrate
   replayed for ``--replay-end`` s on the quick transport mesh (the reference row, "FSI").
2. Per scale: the prescribed run from the source cycle's phase 0 (its displacement and
   velocity times the scale, the liquid as recorded) to ``--end``, recording its last 25 ms
   (the liquid's periodicity defect says whether it has settled into the imposed cycle); then
   the substrate replayed through it for ``--replay-end`` s. Scale 1 repeats the FSI's own
   motion: its enhancement against the FSI row is the check of the method. (A scale must be
   > 0: the recorder finds the period from the tip's motion. The still tail in the shedding
   wake is the rigid control of ``verification.stage4b_compare``.)

Per row: the tip's amplitude and speed amplitude 2π f A / u0, the enhancements of Sh̄ and Sh̄_tail
over the last tip period and the largest local increase near the tip
(:func:`verification.stage4b_compare.analyse`). The tip speed at which the paper's +11 % and
+27 % are reached is read off by linear interpolation between the scales that bracket it; a
value beyond the largest scale is reported as such. Beside it, a least-squares power law
enh ∝ speed^p through the prescribed rows (log–log) and the speed at which it would reach the
paper's levels, marked as an extrapolation when it lies beyond the runs. Writes
``prescribed_motion.json``, ``.md`` and ``.png``. ``--reuse DIR``: a finished run folder of the
same scene (the mesh-motion study's ``q-R0.5mm-tol1e-05`` and its replay) serves instead of a new
run. Each run is a separate single-threaded process; ``--jobs 2`` runs two scales at a time.

``--mesh-motion-radius R`` and ``--mesh-stiffening CHI`` give the prescribed runs a mesh motion of
their own (R = 0: the whole mesh; CHI = 2: the small elements at the tip stiffer), for swings that
would tangle the source's; each run starts from its own extension of the scaled tail
(:meth:`streamer.physics.fsi.FSIProblem.extend_mesh`).

Assumption (documented): a scaled motion is the recorded displacement field times the scale,
so a larger swing keeps the recorded shape and stretches the tail slightly (second order in
the slope; reported as the tip's mean streamwise displacement against the FSI's).
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from streamer.replay import REPORT_FILE
from streamer.scene import SceneError, load_scene

from .outputs import StudyError, command_line, write_study
from .tables import format_or_dash
from .stage4a_refinement import _series, analyse_level, ensure_level
from .mesh_motion_radius import radius_sets, setting_keys
from .tail_study import RECORD_WINDOW, replay_sets

DEFAULT_OUT = Path("lessons/verification/generated/prescribed_motion")
SCENE = "standard"
#: the source FSI's mesh motion: R = 0.5 mm, Newton tolerance 1e-5 (verification.mesh_motion_radius)
RADIUS, NEWTON_TOL = 5e-4, 1e-5
DEFAULT_SCALES = (0.5, 1.0, 2.0, 3.0)
DEFAULT_DT = 2e-4
#: the paper's enhancements of Sh̄ and Sh̄_tail [%]
PAPER = {"enh_mean": 11.0, "enh_tail": 27.0}


def prescribed_keys(source: Path, scale: float, frequency_scale: float = 1.0, evenness: float = 0.0) -> list[str]:
    """The ``--set`` overrides of a tail moving as ``scale`` times the cycle recorded in ``source``,
    ``frequency_scale`` times as fast, its swing reshaped by ``evenness``."""
    return (["physics.tail_motion=prescribed", f'physics.tail_motion_source="{Path(source).resolve()}"',
             f"physics.tail_motion_scale={scale:g}"]
            + ([] if frequency_scale == 1 else [f"physics.tail_motion_frequency_scale={frequency_scale:g}"])
            + ([] if evenness == 0 else [f"physics.tail_motion_evenness={evenness:g}"]))


def frequency_of(row: dict) -> float:
    """A row's frequency scale (1 in the JSON of a study made before the key existed)."""
    return float(row.get("frequency_scale", 1.0))


def family(rows: list[dict], kind: str) -> list[dict]:
    """The prescribed rows of one family: ``"amplitude"`` (the recorded frequency, scaled
    swings) or ``"frequency"`` (the recorded swing, scaled frequencies; the × 1 row in both)."""
    if kind not in ("amplitude", "frequency"):
        raise ValueError(f"family: kind = {kind!r} is not allowed: expected 'amplitude' or 'frequency'")
    return [r for r in rows if "scale" in r and not r.get("evenness")
            and (frequency_of(r) == 1.0 if kind == "amplitude" else r["scale"] == 1.0)]


def row_label(scale: float, frequency_scale: float = 1.0, evenness: float = 0.0) -> str:
    return (f"prescribed × {scale:g}" + ("" if frequency_scale == 1 else f", f × {frequency_scale:g}")
            + ("" if not evenness else f", γ = {evenness:g}"))


def source_sets(d: float, dt: float, end: float, h: float | None = None) -> list[str]:
    """The FSI runs (the source, module docstring step 1; a prescribed run with its keys added) on
    the FSI mesh of surface size ``h`` (None: the quick mesh; 0: the scene's own)."""
    return radius_sets(RADIUS, d, dt, end, h, NEWTON_TOL)


def motion_keys(radius: float | None, stiffening: float | None) -> list[str]:
    """The prescribed runs' own mesh motion (None: the source's R = 0.5 mm, the scene's stiffening):
    a larger swing needs a mesh that moves further out and keeps the elements at the tip stiffer.
    Given after the source's keys, they override them."""
    return (([] if radius is None else [f"numerics.fsi.mesh_motion_radius={radius:.6g}"])
            + ([] if stiffening is None else [f"numerics.fsi.mesh_stiffening={stiffening:g}"]))


def motion_tag(radius: float | None, stiffening: float | None) -> str:
    """The folder suffix of :func:`motion_keys`."""
    return (("" if radius is None else f"-R{1e3 * radius:g}mm")
            + ("" if stiffening is None else f"-chi{stiffening:g}"))


def _replay(fsi_folder: Path, folder: Path, d: float, dt: float, replay_end: float, extra: list[str],
            reuse: list[Path], label: str, h: float | None = None) -> dict:
    from .stage4b_compare import analyse

    sets = replay_sets("shipped", d, dt, fsi_folder, replay_end, h) + setting_keys(RADIUS, NEWTON_TOL) + extra
    out, how = ensure_level(folder, SCENE, sets, replay_end, reuse)
    res = {"how": how, **analyse(out, label)}
    print(f"{label}: replay {how} {out}: dSh = {res['enh_mean']:+.3f} %, dSh_tail = {res['enh_tail']:+.3f} %",
          flush=True)
    return res


def _defect(folder: Path) -> dict:
    p = Path(folder) / REPORT_FILE
    return json.loads(p.read_text()).get("periodicity_defect", {}) if p.exists() else {}


def swing_share(sets: list[str]) -> dict:
    """The prescribed tail's mean swing over its elastic nodes, relative to its largest (the tip's):
    as recorded and as imposed (reshaped by ``physics.tail_motion_evenness``), from the scene's
    :class:`streamer.physics.fsi.PrescribedMotion` (the model is built, nothing is stepped)."""
    from streamer.fsi_model import build_fsi_model

    pm = build_fsi_model(load_scene(SCENE, sets)).problem.prescribed
    top = float(pm.swing.max())  # (each node's swing is bound twice, for x and y: the means are the nodes')
    return {"recorded": float(pm.swing.mean() / top), "imposed": float((pm.weights * pm.swing).mean() / top)}


def _tip(folder: Path, end: float, u0: float) -> dict:
    tip = analyse_level(folder, end)
    s = _series(folder)
    last = s["t"] >= s["t"][-1] - 1.0 / tip["frequency"] if tip["frequency"] else s["t"] >= s["t"][-1]
    tip["mean_ux"] = float(s["tip_ux"][last].mean())
    tip["speed_u0"] = 2 * math.pi * tip["frequency"] * tip["amplitude"] / u0 if tip["frequency"] else 0.0
    return tip


def _scale_row(scale: float, source: Path, d: float, u0: float, dt: float, end: float, replay_end: float | None,
               runs: Path, reuse: list[Path], h: float | None = None, radius: float | None = None,
               stiffening: float | None = None, frequency_scale: float = 1.0, evenness: float = 0.0) -> dict:
    """One prescribed row; a faster motion (``frequency_scale`` φ) steps at Δt / φ, so that every
    row has the source's steps per period."""
    extra = prescribed_keys(source, scale, frequency_scale, evenness) + motion_keys(radius, stiffening)
    tag = (f"x{scale:g}" + ("" if frequency_scale == 1 else f"-f{frequency_scale:g}")
           + ("" if not evenness else f"-even{evenness:g}") + motion_tag(radius, stiffening))
    step = dt / frequency_scale
    # the step to all its digits (the sets' 6 would leave a sliver of a last step before the end)
    exact = [] if frequency_scale == 1 else [f"numerics.time.dt={step!r}"]
    folder, how = ensure_level(runs / f"prescribed-{tag}", SCENE,
                               source_sets(d, step, end, h) + exact + extra, end, reuse)
    row = {"label": row_label(scale, frequency_scale, evenness), "scale": scale, "frequency_scale": frequency_scale,
           **({"evenness": evenness} if evenness else {}),
           "dt": step, "fsi": {"how": how, **_tip(folder, end, u0)}, "defect": _defect(folder)}
    print(f"{row['label']}: {how} {folder}: A = {1e6 * row['fsi']['amplitude']:.4g} µm, "
          f"liquid defect {row['defect'].get('v', math.nan):.3g}", flush=True)
    if replay_end is not None:
        row["replay"] = _replay(folder, runs / f"replay-{tag}", d, step, replay_end, exact + extra, reuse,
                                row["label"], h)
    return row


def crossing(rows: list[dict], key: str, level: float) -> dict:
    """The tip speed / u0 at which the enhancement ``key`` reaches ``level`` [%], linearly
    interpolated between the prescribed rows that bracket it; beyond the largest: ``above``."""
    pts = sorted((r["fsi"]["speed_u0"], r["replay"][key]) for r in rows if r.get("replay") and "scale" in r
                 and "fsi" in r)
    for (v0, e0), (v1, e1) in zip(pts, pts[1:]):
        if (e0 - level) * (e1 - level) <= 0 and e1 != e0:
            return {"speed_u0": v0 + (level - e0) * (v1 - v0) / (e1 - e0), "bracketed": True}
    top = max(pts, key=lambda p: p[0]) if pts else (math.nan, math.nan)
    return {"speed_u0": None, "bracketed": False, "largest_speed_u0": top[0], "largest": top[1]}


def power_law(rows: list[dict], key: str, level: float) -> dict | None:
    """A least-squares power law enh = a · speed^p through the prescribed rows (log–log), and the
    tip speed / u0 at which it reaches ``level`` [%]: an extrapolation when beyond the rows,
    reported as one; None with fewer than two rows of positive enhancement."""
    pts = [(r["fsi"]["speed_u0"], r["replay"][key]) for r in rows
           if r.get("replay") and "scale" in r and "fsi" in r and r["replay"][key] > 0 and r["fsi"]["speed_u0"] > 0]
    if len(pts) < 2:
        return None
    lv, le = np.log([p[0] for p in pts]), np.log([p[1] for p in pts])
    p, b = np.polyfit(lv, le, 1)
    speed = float(np.exp((math.log(level) - b) / p))
    return {"exponent": float(p), "speed_u0": speed, "extrapolated": speed > max(v for v, _ in pts),
            "largest_residual": float(np.max(np.abs(le - (p * lv + b))))}


def run(scales: list[float], dt: float = DEFAULT_DT, end: float = 0.06, replay_end: float | None = 1.0,
        source_end: float = 0.25, runs: Path = Path("runs/prescribed"), jobs: int = 1,
        reuse: list[Path] | None = None, h: float | None = None, radius: float | None = None,
        stiffening: float | None = None, frequency_scales: list[float] | None = None,
        evenness: list[float] | None = None) -> dict:
    """The study (module docstring); ``replay_end`` None: the flows only; ``radius``,
    ``stiffening``: the prescribed runs' own mesh motion (:func:`motion_keys`);
    ``frequency_scales``: rows of the recorded swing played that many times faster;
    ``evenness``: rows of every scale with the swing reshaped along the tail
    (``physics.tail_motion_evenness``)."""
    evenness = [g for g in evenness or [] if g != 0.0]
    for g in evenness:
        if not (math.isfinite(g) and 0 < g < 1):
            raise StudyError(f"--evenness {g!r} is not allowed: expected values in [0, 1)")
    frequency_scales = [f for f in frequency_scales or [] if f != 1.0]
    if not scales and not frequency_scales:
        raise StudyError("--scales '' is not allowed: expected at least one scale")
    for s in scales:
        if not (math.isfinite(s) and s > 0):
            raise StudyError(f"--scales {s!r} is not allowed: expected factors > 0 (a still tail has no "
                             "period to record; its control is the rigid run of verification.stage4b_compare)")
    for f in frequency_scales:
        if not (math.isfinite(f) and f > 0):
            raise StudyError(f"--frequency-scales {f!r} is not allowed: expected factors > 0")
    cases = ([(s, 1.0, 0.0) for s in scales] + [(1.0, f, 0.0) for f in frequency_scales]
             + [(s, 1.0, g) for g in evenness for s in scales])
    if not dt > 0:
        raise StudyError(f"--dt {dt!r} is not allowed: expected a time step > 0 s")
    for name, t in (("--end", end), ("--source-end", source_end)):
        if not t > 2 * RECORD_WINDOW:
            raise StudyError(f"{name} {t!r} is not allowed: expected more than {2 * RECORD_WINDOW:g} s "
                             "(the recorded window and a start before it)")
    if replay_end is not None and not replay_end > dt:
        raise StudyError(f"--replay-end {replay_end!r} is not allowed: expected more than one step ({dt:g} s)")
    if jobs < 1:
        raise StudyError(f"--jobs {jobs!r} is not allowed: expected at least 1")
    for name, v in (("--mesh-motion-radius", radius), ("--mesh-stiffening", stiffening)):
        if v is not None and not (math.isfinite(v) and v >= 0):
            raise StudyError(f"{name} {v!r} is not allowed: expected a value >= 0")
    if h is not None and not (math.isfinite(h) and h >= 0):
        raise StudyError(f"--fsi-h {h!r} is not allowed: expected a mesh size > 0 m, or 0 for the scene's own mesh")
    reuse = [Path(r) for r in reuse or []]
    for r in reuse:
        if not (r / "summary.json").exists():
            raise StudyError(f"--reuse {str(r)!r} is not allowed: it holds no finished run (summary.json)")
    base = load_scene(SCENE)
    d, u0 = base.geometry.head_diameter, base.boundaries.inlet_velocity
    runs = Path(runs)
    try:
        source_scene = load_scene(SCENE, source_sets(d, dt, source_end, h))
        for s, f, g in cases:  # every scene is valid before the first run starts
            load_scene(SCENE, source_sets(d, dt / f, end, h) + prescribed_keys(runs / "fsi", s, f, g)
                       + motion_keys(radius, stiffening))
    except SceneError as exc:
        raise StudyError(str(exc)) from exc
    runs.mkdir(parents=True, exist_ok=True)
    source, how = ensure_level(runs / "fsi", SCENE, source_sets(d, dt, source_end, h), source_end, reuse)
    ref = {"label": "FSI", "fsi": {"how": how, **_tip(source, source_end, u0)}, "defect": _defect(source)}
    print(f"FSI {how} {source}: f = {ref['fsi']['frequency']:.5g} Hz, A = {1e6 * ref['fsi']['amplitude']:.4g} µm",
          flush=True)

    def scale_row(case: tuple[float, float, float]) -> dict:
        s, f, g = case
        try:
            return _scale_row(s, source, d, u0, dt, end, replay_end, runs, reuse, h, radius, stiffening, f, g)
        except (subprocess.CalledProcessError, StudyError) as exc:  # one scale lost, not the study
            said = [ln for ln in (getattr(exc, "stderr", None) or "").splitlines() if "error" in ln.lower()]
            why = said[-1] if said else str(exc)
            print(f"{row_label(s, f, g)}: failed: {why}", flush=True)
            return {"label": row_label(s, f, g), "scale": s, "frequency_scale": f,
                    **({"evenness": g} if g else {}), "error": why}

    def fsi_replay() -> None:
        ref["replay"] = _replay(source, runs / "replay-fsi", d, dt, replay_end, [], reuse, "FSI", h)

    with ThreadPoolExecutor(max_workers=jobs) as pool:
        pending = pool.submit(fsi_replay) if replay_end is not None else None
        rows = list(pool.map(scale_row, cases))
        if pending is not None:
            pending.result()
    shares = {}
    for g in evenness:  # how much more of the tail swings (at scale 1; the scale does not change it)
        shares[f"{g:g}"] = swing_share(source_sets(d, dt, end, h) + prescribed_keys(source, 1.0, 1.0, g))
    res = {"scene": SCENE, "head_diameter": d, "inlet_velocity": u0, "dt": dt, "end": end,
           **({"swing_share": shares} if shares else {}),
           "source_end": source_end, "replay_end": replay_end, "source": str(source),
           "mesh_motion_radius": RADIUS, "newton_tol": NEWTON_TOL, "fsi_h": h, "prescribed_motion_keys": motion_keys(radius, stiffening),
           "kinematic_viscosity": base.materials.fluid_viscosity / base.materials.fluid_density,
           "fsi_interface_size": source_scene.numerics.interface_size,
           "reference": ref, "rows": rows}
    if replay_end is not None:
        f, v_fsi, a_fsi = ref["fsi"]["frequency"], ref["fsi"]["speed_u0"], ref["fsi"]["amplitude"]
        for kind, name in (("amplitude", "paper_crossings"), ("frequency", "paper_crossings_frequency")):
            members = family(rows, kind)
            if kind == "frequency" and not any(frequency_of(r) != 1.0 for r in members):
                continue
            res[name] = {k: {"level": v, **crossing(members, k, v), "power_law": power_law(members, k, v)}
                         for k, v in PAPER.items()}
            for c in res[name].values():
                pl = c["power_law"]
                if not (pl and f):
                    continue
                pl["times_fsi_speed"] = pl["speed_u0"] / v_fsi if v_fsi else None
                if kind == "amplitude":  # that speed at the recorded frequency: the amplitude
                    pl["amplitude_d"] = pl["speed_u0"] * u0 / (2 * math.pi * f * d)
                else:  # that speed at the recorded swing: the frequency
                    pl["frequency_hz"] = pl["speed_u0"] * u0 / (2 * math.pi * a_fsi) if a_fsi else None
        unit = next((r for r in rows if r["scale"] == 1.0 and frequency_of(r) == 1.0 and not r.get("evenness")
                     and r.get("replay")), None)
        if unit is not None and ref.get("replay"):
            res["check"] = {k: unit["replay"][k] - ref["replay"][k] for k in ("enh_mean", "enh_tail", "Sh_mean_0")}
    return res


def _cells(r: dict, d: float) -> list[str]:
    if "error" in r:
        return [r["label"], "failed: see the JSON"] + ["—"] * 9
    t, p, df = r["fsi"], r.get("replay") or {}, r.get("defect") or {}
    near = p.get("near_tip")
    return [r["label"], format_or_dash(1e6 * t["amplitude"], ".1f"), format_or_dash(t["amplitude"] / d, ".3f"), format_or_dash(t["frequency"], ".1f"),
            format_or_dash(t["speed_u0"], ".3f"), format_or_dash(1e6 * t["mean_ux"], ".2f"),
            format_or_dash(None if "v" not in df else 100 * df["v"], ".2f"),
            format_or_dash(p.get("enh_mean"), "+.2f"), format_or_dash(p.get("enh_mean_max"), "+.2f"), format_or_dash(p.get("enh_tail"), "+.2f"),
            "—" if near is None else f"{near:+.0f}"]


def _meshes(res: dict) -> str:
    h = res.get("fsi_h")
    fsi = ("the quick FSI mesh (40 µm on the surface)" if h is None else "the scene's own FSI mesh (20 µm)"
           if h == 0 else f"an FSI mesh of {1e6 * h:g} µm on the surface")
    motion = res.get("prescribed_motion_keys") or []
    return fsi + ", the quick transport mesh" + ("; the prescribed runs with " + ", ".join(
        f"`{k}`" for k in motion) if motion else "")


def stokes_layer(nu: float, f: float) -> float:
    """The thickness √(2ν/ω) [m] of the layer an oscillation of f [Hz] diffuses into a liquid of
    kinematic viscosity ν [m² s⁻¹] (Stokes' second problem)."""
    return math.sqrt(2 * nu / (2 * math.pi * f))


def _order(r: dict) -> tuple[float, float, float]:
    return r.get("evenness", 0.0), frequency_of(r), r["scale"]


def _crossing_lines(cr: dict, between: str, rows_name: str) -> list[str]:
    """The paper's levels read off one family (``cr``: its ``paper_crossings``) and its power law."""
    words = []
    for k, name in (("enh_mean", "Sh̄"), ("enh_tail", "Sh̄_tail")):
        x = cr[k]
        if x["bracketed"]:
            words.append(f"the paper's {name} +{x['level']:g} % at a tip speed of {x['speed_u0']:.2f} u0")
        else:
            words.append(f"the paper's {name} +{x['level']:g} % not reached up to {x['largest_speed_u0']:.2f} u0 "
                         f"(there {x['largest']:+.2f} %)")
    lines = ["", f"Read off between the {between}: " + "; ".join(words) + "."]
    fits = []
    for k, name in (("enh_mean", "Sh̄"), ("enh_tail", "Sh̄_tail")):
        pl = cr[k].get("power_law")
        if pl:
            at = (f" ({pl['times_fsi_speed']:.1f} times the free tail's tip speed; an amplitude "
                  f"of {pl['amplitude_d']:.2f} d at its frequency)" if pl.get("amplitude_d") else
                  f" ({pl['times_fsi_speed']:.1f} times the free tail's tip speed; a frequency of "
                  f"{pl['frequency_hz']:.0f} Hz at its swing)" if pl.get("frequency_hz") else "")
            fits.append(f"Δ{name} ∝ speed^{pl['exponent']:.2f} (largest log residual {pl['largest_residual']:.2f}) "
                        f"reaches +{cr[k]['level']:g} % at {pl['speed_u0']:.2f} u0" + at
                        + (" — an extrapolation beyond the runs" if pl["extrapolated"] else ""))
    if fits:
        lines += ["", f"A power law through the {rows_name} (least squares in log–log): " + "; ".join(fits) + "."]
    return lines


def markdown(res: dict, command: str) -> str:
    d = res["head_diameter"]
    faster = any(frequency_of(r) != 1.0 for r in res["rows"])
    lines = [f"<!-- generated by {command} -->", "",
             f"**The recorded motion at larger amplitudes{' and frequencies' if faster else ''}"
             f"{', and reshaped along the tail' if any(r.get('evenness') for r in res['rows']) else ''}** ({_meshes(res)}; "
             f"Δt = {1e3 * res['dt']:g} ms{', over the frequency scale in the faster rows' if faster else ''}, "
             f"generalized-α; FSI: the free tail to {res['source_end']:g} s; prescribed: "
             f"the FSI's last period imposed at the scale, to {res['end']:g} s; the substrate replayed "
             f"for {res['replay_end']:g} s; enhancements over the last tip period, in per cent of the "
             "static values; the liquid's periodicity defect: the largest change of the velocity over "
             "one period of the recording, relative to its largest value)", "",
             "| run | A [µm] | A / d | f [Hz] | tip speed / u0 | tip mean u_x [µm] | liquid defect [%] "
             "| ΔSh̄ [%] | largest ΔSh̄ [%] | ΔSh̄_tail [%] | near the tip [%] |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in [res["reference"]] + sorted(res["rows"], key=_order):
        lines.append("| " + " | ".join(_cells(r, d)) + " |")
    if res.get("check"):
        c = res["check"]
        same = "the same Sh̄₀" if c["Sh_mean_0"] == 0 else f"Sh̄₀ {c['Sh_mean_0']:+.3g}"
        lines += ["", f"The check: prescribed × 1 against the FSI, ΔSh̄ {c['enh_mean']:+.3f} and ΔSh̄_tail "
                  f"{c['enh_tail']:+.3f} percentage points ({same})."]
    if res.get("swing_share"):
        sh = res["swing_share"]
        first = next(iter(sh.values()))
        lines += ["", "The tail's mean swing over its nodes, relative to the tip's: "
                  f"{100 * first['recorded']:.0f} % as recorded; "
                  + "; ".join(f"γ = {g}: {100 * v['imposed']:.0f} %" for g, v in sh.items()) + "."]
    nu, h = res.get("kinematic_viscosity"), res.get("fsi_interface_size")
    if faster and nu and h:  # how thin the oscillating flow's layer gets against the flow mesh
        freqs = [r["fsi"]["frequency"] for r in [res["reference"]] + res["rows"] if r.get("fsi", {}).get("frequency")]
        lo, hi = min(freqs), max(freqs)
        lines += ["", f"The oscillating flow's Stokes layer √(2ν/ω), ω = 2π f: {1e6 * stokes_layer(nu, lo):.0f} µm "
                  f"at {lo:.0f} Hz, {1e6 * stokes_layer(nu, hi):.0f} µm at {hi:.0f} Hz; the FSI mesh's size on the "
                  f"surface: {1e6 * h:.0f} µm."]
    if res.get("paper_crossings") and len(family(res["rows"], "amplitude")) > (1 if faster else 0):
        lines += _crossing_lines(res["paper_crossings"], "scales" if not faster else "amplitude scales",
                                 "prescribed rows" if not faster else "rows of the recorded frequency")
    if res.get("paper_crossings_frequency"):
        lines += _crossing_lines(res["paper_crossings_frequency"], "frequency scales",
                                 "rows of the recorded swing")
    return "\n".join(lines) + "\n"


def figure(res: dict, path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 3.8), constrained_layout=True)
    rows = [res["reference"]] + sorted(res["rows"], key=_order)
    for i, r in enumerate(rows):
        p = r.get("replay")
        if not p or not (Path(p["folder"]) / "series.csv").exists():
            continue
        s = _series(Path(p["folder"]))
        axes[0].plot(s["t"], 100 * (s["Sh_mean"] / s["Sh_mean"][0] - 1), lw=0.7, color=f"C{i}",
                     ls="--" if r["label"] == "FSI" else "-", label=r["label"])
    done = [r for r in rows if "scale" in r and r.get("replay") and "fsi" in r]
    faster = any(frequency_of(r) != 1.0 for r in done)
    for key, mk, name in (("enh_mean", "o", "Sh̄"), ("enh_tail", "s", "Sh̄_tail")):
        pres = sorted(family(done, "amplitude"), key=lambda r: r["fsi"]["speed_u0"])
        line, = axes[1].plot([r["fsi"]["speed_u0"] for r in pres], [r["replay"][key] for r in pres], mk + "-",
                             label=f"prescribed{', wider' if faster else ''}: {name}")
        if faster:
            fast = sorted(family(done, "frequency"), key=lambda r: r["fsi"]["speed_u0"])
            axes[1].plot([r["fsi"]["speed_u0"] for r in fast], [r["replay"][key] for r in fast], mk + "--",
                         mfc="none", color=line.get_color(), label=f"prescribed, faster: {name}")
        for g in sorted({r["evenness"] for r in done if r.get("evenness")}):
            ev = sorted((r for r in done if r.get("evenness") == g), key=lambda r: r["fsi"]["speed_u0"])
            axes[1].plot([r["fsi"]["speed_u0"] for r in ev], [r["replay"][key] for r in ev], mk + ":",
                         mfc="none", ms=9, color=line.get_color(), label=f"prescribed, γ = {g:g}: {name}")
        ref = res["reference"].get("replay")
        if ref:
            axes[1].plot(res["reference"]["fsi"]["speed_u0"], ref[key], "x", ms=9, color=line.get_color(),
                         label=f"FSI: {name}")
        axes[1].axhline(PAPER[key], color=line.get_color(), lw=0.8, ls=":", label=f"paper: {name} +{PAPER[key]:g} %")
    axes[0].set_xlabel("t [s] (replay)")
    axes[0].set_title("Sh̄ / Sh̄₀ − 1 [%]", fontsize=10)
    axes[0].legend(fontsize=7)
    axes[1].set_xlabel("tip speed amplitude 2π f A / u0")
    axes[1].set_title("last tip period: enhancement [%]", fontsize=10)
    axes[1].legend(fontsize=7)
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.axhline(0, color="k", lw=0.5)
    import textwrap

    reshaped = any(r.get("evenness") for r in res["rows"])
    fig.suptitle("stage 4b: the recorded tail motion, prescribed at larger amplitudes"
                 + (" and frequencies" if faster else "") + (", and reshaped along the tail" if reshaped else "")
                 + "\n"
                 + "\n".join(textwrap.wrap(_meshes(res).replace("`", ""), 150)), fontsize=8)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def render(out: Path, command: str) -> list[Path]:
    p = Path(out) / "prescribed_motion.json"
    try:
        res = json.loads(p.read_text())
    except (OSError, ValueError) as exc:
        raise StudyError(f"--render {str(out)!r} is not allowed: {exc}; expected a folder with prescribed_motion.json")
    return write_study(Path(out), "prescribed_motion", res, markdown(res, res.get("command", command)), figure)


def _scales(text: str, option: str = "--scales") -> list[float]:
    try:
        return [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise StudyError(f"{option} {text!r} is not allowed: expected comma-separated numbers > 0") from None


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scales", default=",".join(f"{s:g}" for s in DEFAULT_SCALES),
                    help="comma-separated factors of the recorded motion")
    ap.add_argument("--frequency-scales", default="",
                    help="comma-separated factors of the recorded frequency, at the recorded swing "
                    "(each run steps at --dt over its factor)")
    ap.add_argument("--evenness", default="",
                    help="comma-separated γ in (0, 1): rows of every scale with the swing reshaped along "
                    "the tail (physics.tail_motion_evenness)")
    ap.add_argument("--dt", type=float, default=DEFAULT_DT, help="time step of every run at the recorded frequency [s]")
    ap.add_argument("--end", type=float, default=0.06, help="end time of each prescribed run [s]")
    ap.add_argument("--source-end", type=float, default=0.25, help="end time of the source FSI [s]")
    ap.add_argument("--replay-end", type=float, default=1.0, help="replayed transport end time [s]")
    ap.add_argument("--no-replay", action="store_true", help="the flows only")
    ap.add_argument("--fsi-h", type=float, default=None,
                    help="FSI mesh size on the surface [m] (default: the quick 40 µm; 0: the scene's own 20 µm mesh)")
    ap.add_argument("--mesh-motion-radius", type=float, default=None,
                    help="the prescribed runs' mesh-motion radius [m] (default: the source's 0.5 mm; 0: the whole mesh)")
    ap.add_argument("--mesh-stiffening", type=float, default=None,
                    help="the prescribed runs' mesh-stiffening exponent (default: the scene's)")
    ap.add_argument("--jobs", type=int, default=1, help="runs at a time (each single-threaded)")
    ap.add_argument("--runs", type=Path, default=Path("runs/prescribed"))
    ap.add_argument("--reuse", type=Path, action="append", default=[], metavar="DIR",
                    help="a finished run folder of the same scene to use instead of a new run (repeatable)")
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT)
    ap.add_argument("--render", type=Path, help="rewrite the table and figure from DIR/prescribed_motion.json")
    a = ap.parse_args(argv)
    command = command_line("verification.prescribed_motion", argv)
    try:
        if a.render:
            render(a.render, command)
            return 0
        res = run(_scales(a.scales), a.dt, a.end, None if a.no_replay else a.replay_end, a.source_end, a.runs,
                  a.jobs, a.reuse, a.fsi_h, a.mesh_motion_radius, a.mesh_stiffening,
                  _scales(a.frequency_scales, "--frequency-scales"), _scales(a.evenness, "--evenness"))
    except StudyError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    res["command"] = command
    write_study(a.out, "prescribed_motion", res, markdown(res, command), figure)
    return 0


if __name__ == "__main__":
    sys.exit(main())
