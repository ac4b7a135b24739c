"""Stage 4b: the paper's Figs. 3–5 and its mass-transfer numbers from a coupled or replay run.

    python -m verification.stage4b_figures RUN_DIR [--out DIR]

Reads ``series.csv`` (Sh̄, Sh̄_tail, Sh̄_head, tip motion every step) and ``surface.npz`` (local
Sh(s, t), c(s, t)) of a run with ``physics.transport = "coupled"`` or ``"replay"`` and writes

* ``fig3.png`` — Sh̄(t), Sh̄_tail(t) and the tip's transverse displacement from the static start;
* ``fig4.png`` — the last two tip periods: tip position, tip velocity and Sh̄;
* ``fig5.png`` — local Sh(s) and c(s)/c0 on the surface, static (t = 0) against the moving
  streamer's average over the last tip period (with its range), and the relative increase;
* ``fig2.png``, ``fig6.png`` (from ``checkpoint.npz``; the model is rebuilt and the static field
  solved again) — c around the streamer, static and at the last state, and c along a segment
  normal to the tail's upper surface at ``PROFILE_AT`` of its length (the paper's point IV is not
  placed in its text);
* ``numbers.json`` — the paper's numbers from this run: Sh̄₀, the largest Sh̄, the last-period mean
  and its enhancement, the same for the tail, the ratio of the Sh̄ frequency to the tip's, the tip
  phase at which Sh̄ peaks (0 = an extreme position, 0.5 = mid-stroke), the tail Sh plateau.

Each number says over which window it was taken; a run that has not reached its quasi-steady
state gives the values of its window, and ``numbers.json`` says whether the tip motion is periodic.
"""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

import numpy as np

from streamer.signals import period_mean, periodic_stats, settling_time

#: static Sh below which a local relative increase is not computed (ratios of near-zero values)
SH_FLOOR = 1.0
#: the quasi-steady state: the one-period mean of Sh̄ within this fraction of its rise (an assumption;
#: the paper reads ≈ 1 s off its Fig. 3)
SETTLING_FRACTION = 0.1


def local_increase(Sh_static: np.ndarray, Sh_moving: np.ndarray) -> np.ndarray:
    """Sh_moving / Sh_static − 1 where the static Sh exceeds ``SH_FLOOR`` (NaN elsewhere)."""
    ok = Sh_static > SH_FLOOR
    return np.where(ok, Sh_moving / np.where(ok, Sh_static, 1.0) - 1.0, np.nan)


def _save(fig, path: Path, paths: list[Path], dpi: int = 120) -> None:
    import matplotlib.pyplot as plt

    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    paths.append(path)


def _series(run: Path) -> dict[str, np.ndarray]:
    with open(run / "series.csv") as fh:
        rows = list(csv.DictReader(fh))
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}


def _period(freq, t: np.ndarray) -> float:
    """1/freq, or a quarter of the run when no frequency was found (never longer than the run)."""
    span = float(t[-1] - t[0])
    if freq and np.isfinite(freq) and freq > 0:
        return min(1.0 / freq, span)
    return span / 4


def harmonics(t: np.ndarray, y: np.ndarray, f: float) -> dict:
    """Least-squares fit y ≈ a + b t + Σ_{k=1,2} A_k cos(2πk f t − φ_k): the amplitudes of the
    tip frequency f and of twice it in y (a linear drift, the slow relaxation from the static
    start, is part of the fit)."""
    w = 2 * np.pi * f
    cols = [np.ones_like(t), t - t.mean()]
    for k in (1, 2):
        cols += [np.cos(k * w * t), np.sin(k * w * t)]
    coef = np.linalg.lstsq(np.array(cols).T, y, rcond=None)[0]
    a1, a2 = np.hypot(coef[2], coef[3]), np.hypot(coef[4], coef[5])
    return {"A1": float(a1), "A2": float(a2), "dominant_harmonic": 2 if a2 > a1 else 1}


def numbers(run: Path) -> dict:
    s = _series(run)
    t = s["t"]
    out: dict = {"run": str(run), "t_end": float(t[-1]), "Sh_mean_0": float(s["Sh_mean"][0]),
                 "Sh_tail_0": float(s["Sh_tail"][0]), "Sh_head_0": float(s["Sh_head"][0])}
    # a rigid streamer's series has no tip displacement: it is zero
    tip = periodic_stats(t, s.get("tip_uy", np.zeros_like(t)))
    out["tip"] = {k: tip.get(k) for k in ("mean", "amplitude", "frequency", "periodic")}
    f_tip = tip.get("frequency") or np.nan
    T = _period(f_tip, t)
    # the last period: its last m = round(T/Δt) samples, each phase once (a window closed at
    # both ends would count the period's first phase twice and bias the mean by up to A/(m+1))
    dt = float(np.median(np.diff(t)))
    m = max(1, min(t.size - 1, int(round(T / dt))))
    last = np.zeros(t.size, dtype=bool)
    last[-m:] = True
    out["window_s"] = [float(t[last][0]), float(t[-1])]
    for k in ("Sh_mean", "Sh_tail", "Sh_head"):
        y = s[k]
        m = float(np.mean(y[last]))
        out[k] = {"max": float(np.max(y[1:])), "last_period_mean": m,
                  "last_period_amplitude": float(0.5 * np.ptp(y[last])),
                  "enhancement_of_mean": m / y[0] - 1.0, "enhancement_of_max": float(np.max(y[1:])) / y[0] - 1.0}
    if "balance_relative" in s:  # the global balance defect, in uptakes: the last period and the worst step
        b = np.abs(s["balance_relative"])
        worst = int(np.nanargmax(b[1:])) + 1
        out["balance"] = {"last_period_max": float(np.nanmax(b[last])), "worst": float(b[worst]),
                          "worst_t": float(t[worst])}
        if "balance_divergence_relative" in s:
            out["balance"]["divergence_last_period_max"] = float(np.nanmax(np.abs(s["balance_divergence_relative"][last])))
    # the quasi-steady state: when the one-period mean comes within 10 % of its rise and stays
    # (of a replay: the transport's own settling, its motion whole from t = 0)
    if np.isfinite(T):
        out["settling_s"] = {k: settling_time(t, s[k], T, SETTLING_FRACTION) for k in ("Sh_mean", "Sh_tail")}
        out["settling_fraction"] = SETTLING_FRACTION
        out["period_mean_peak"] = {}  # the largest one-period mean (an overshoot before the plateau)
        for k in ("Sh_mean", "Sh_tail"):
            tc, m = period_mean(t, s[k], T)
            if tc.size:
                i = int(np.argmax(m))
                out["period_mean_peak"][k] = {"t": float(tc[i]), "enhancement": float(m[i] / s[k][0] - 1.0)}
    summary = run / "summary.json"
    if summary.exists():
        out["transport"] = json.loads(summary.read_text()).get("scene", {}).get("physics", {}).get("transport")
    periods = max(2, min(6, int((t[-1] - t[0]) / T)))  # up to six periods for the spectrum
    two = t >= t[-1] - periods * T - 1e-12
    out["spectrum_periods"] = periods
    if two.sum() > 8:
        # which harmonic of the tip frequency Sh̄ oscillates at (the paper: exactly 2)
        if np.isfinite(f_tip):
            h = {k: harmonics(t[two], s[k][two], f_tip) for k in ("Sh_mean", "Sh_tail", "Sh_head")}
            out["Sh_harmonics"] = h
            out["Sh_frequency_over_tip_frequency"] = h["Sh_mean"]["dominant_harmonic"]
        else:
            out["Sh_frequency_over_tip_frequency"] = None
        # tip phase at the Sh̄ maxima: |v_tip| / max |v_tip| there (1 = mid-stroke, 0 = extreme)
        y = s["Sh_mean"][two]
        v = np.abs(s.get("tip_vy", np.zeros_like(t))[two])
        peaks = [i for i in range(1, len(y) - 1) if y[i] >= y[i - 1] and y[i] >= y[i + 1]]
        out["tip_speed_at_Sh_maxima_relative"] = [float(v[i] / v.max()) for i in peaks] if v.max() > 0 else []
    surf = run / "surface.npz"
    if surf.exists():
        with np.load(surf) as a:
            ts, Sh, s_ = a["t"], a["Sh"], a["s"]
            on_tail = a["on_tail"]
            lastS = ts >= t[last][0] - 1e-9 * dt
            tail_far = on_tail & (s_ > np.quantile(s_[on_tail], 0.25)) & (s_ < np.quantile(s_[on_tail], 0.75))
            out["tail_plateau"] = {"static": float(np.median(Sh[0, tail_far])),
                                   "moving_last_period": float(np.median(Sh[lastS][:, tail_far].mean(axis=0))),
                                   "what": "median of Sh over the middle half of the tail (by arc length)"}
            # relative increase only where the static Sh is not near zero (the root corners and
            # the tip's wake side have Sh → 0, where a ratio says nothing)
            ok = Sh[0] > SH_FLOOR
            inc = local_increase(Sh[0], Sh[lastS].mean(axis=0))
            out["local_increase_max"] = float(np.nanmax(inc))
            near_tip = on_tail & ok & (np.abs(s_ - s_[on_tail][np.argmax(a["x"][on_tail])]) < 0.5 * float(a["head_diameter"]))
            out["local_increase_near_tip"] = float(np.nanmax(inc[near_tip])) if near_tip.any() else None
            out["local_increase_what"] = (f"period mean / static − 1 where static Sh > {SH_FLOOR}; near the tip: "
                                          "within d/2 of arc length from the tail's farthest point")
    return out


#: the paper's values (Taherzadeh et al. 2012, text of the results section)
PAPER = {"Sh_mean_0": "25.7", "Sh_max": "28.5 (+11 %)", "tail": "+27 %", "plateau": "13–14 / 17–18",
         "harmonic": "2", "near_tip": "50–135 %", "quasi_steady": "≈ 1 s"}


def paper_table(nb: dict) -> str:
    """The paper's mass-transfer numbers beside this run's (Markdown)."""
    def pct(x):
        return f"{100 * x:+.1f} %" if x is not None and np.isfinite(x) else "—"

    harm = nb.get("Sh_harmonics") or {}
    h = {k: (harm.get(k) or {}).get("dominant_harmonic") for k in ("Sh_mean", "Sh_tail", "Sh_head")}
    tp = nb.get("tail_plateau") or {}
    nt = nb.get("local_increase_near_tip")
    rows = [
        ("Sh̄₀ (static)", f"{nb['Sh_mean_0']:.2f}", PAPER["Sh_mean_0"]),
        ("largest Sh̄", f"{nb['Sh_mean']['max']:.2f} ({pct(nb['Sh_mean']['enhancement_of_max'])})", PAPER["Sh_max"]),
        ("Sh̄ over the last tip period", f"{nb['Sh_mean']['last_period_mean']:.2f} "
         f"({pct(nb['Sh_mean']['enhancement_of_mean'])})", "—"),
        ("Sh̄_tail over the last tip period", f"{nb['Sh_tail']['last_period_mean']:.2f} "
         f"({pct(nb['Sh_tail']['enhancement_of_mean'])})", PAPER["tail"]),
        ("tail Sh plateau, static / moving", f"{tp.get('static', float('nan')):.1f} / "
         f"{tp.get('moving_last_period', float('nan')):.1f}", PAPER["plateau"]),
        ("dominant harmonic of the tip frequency in Sh̄ (Sh̄_tail, Sh̄_head)",
         f"{h['Sh_mean']} ({h['Sh_tail']}, {h['Sh_head']})", PAPER["harmonic"]),
        ("largest local Sh increase near the tip (period mean)", pct(nt) if nt is not None else "—", PAPER["near_tip"]),
        ("tip amplitude, frequency", f"{1e6 * (nb['tip']['amplitude'] or float('nan')):.1f} µm, "
         f"{nb['tip']['frequency'] or float('nan'):.1f} Hz", "—"),
    ]
    st = nb.get("settling_s")
    if st:
        def secs(x):
            return "not settled" if x is None else f"{x:.2f} s"

        what = " (the replay's: its motion whole from t = 0)" if nb.get("transport") == "replay" else ""
        rows.append((f"quasi-steady: Sh̄'s period mean within {100 * nb['settling_fraction']:.0f} % of its rise"
                     f" (Sh̄_tail's){what}", f"{secs(st['Sh_mean'])} ({secs(st['Sh_tail'])})", PAPER["quasi_steady"]))
    bal = nb.get("balance")
    if bal:
        rows.append(("global balance defect, last period (worst step) [uptakes]",
                     f"{bal['last_period_max']:.2g} ({bal['worst']:.3g} at t = {bal['worst_t']:.4g} s)", "—"))
    lines = ["| quantity | this run | paper |", "|---|---|---|"] + [f"| {a} | {b} | {c} |" for a, b, c in rows]
    lines += ["", f"Last-period window: {nb['window_s'][0]:.4f}–{nb['window_s'][1]:.4f} s of the run "
              f"(t_end = {nb['t_end']:.4f} s). Harmonic amplitudes A1 (tip frequency) and A2 (twice it), "
              "fitted with a linear drift: " + "; ".join(
                  f"{k}: A1 = {v['A1']:.2e}, A2 = {v['A2']:.2e}" for k, v in harm.items())]
    return "\n".join(lines) + "\n"


def figures(run: Path, out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    s = _series(run)
    t = s["t"]
    nb = numbers(run)
    paths = []
    fig, ax = plt.subplots(3, 1, figsize=(7, 7.5), sharex=True)
    ax[0].plot(t, s["Sh_mean"], lw=0.8)
    ax[0].axhline(s["Sh_mean"][0], ls="--", c="k", lw=0.7, label="static")
    ax[0].set_ylabel(r"$\overline{Sh}$")
    ax[0].legend()
    ax[1].plot(t, s["Sh_tail"], lw=0.8, c="C1")
    ax[1].axhline(s["Sh_tail"][0], ls="--", c="k", lw=0.7)
    ax[1].set_ylabel(r"$\overline{Sh}_{tail}$")
    ax[2].plot(t, 1e6 * s["tip_uy"], lw=0.8, c="C2")
    ax[2].set_ylabel("tip $u_y$ [µm]")
    ax[2].set_xlabel("t [s]")
    fig.suptitle("Fig. 3: mass transfer as the tail starts to move")
    fig.tight_layout()
    _save(fig, out / "fig3.png", paths)

    T = _period(nb["tip"]["frequency"], t)
    two = t >= t[-1] - 2.0 * T - 1e-12
    fig, ax = plt.subplots(3, 1, figsize=(7, 7), sharex=True)
    ax[0].plot(t[two], 1e6 * s["tip_uy"][two], ".-", ms=3)
    ax[0].set_ylabel("tip $u_y$ [µm]")
    ax[1].plot(t[two], 1e3 * s["tip_vy"][two], ".-", ms=3, c="C1")
    ax[1].set_ylabel("tip $v_y$ [mm/s]")
    ax[2].plot(t[two], s["Sh_mean"][two], ".-", ms=3, c="C2")
    ax[2].set_ylabel(r"$\overline{Sh}$")
    ax[2].set_xlabel("t [s]")
    fig.suptitle("Fig. 4: two tip periods")
    fig.tight_layout()
    _save(fig, out / "fig4.png", paths)

    surf = run / "surface.npz"
    if surf.exists():
        with np.load(surf) as a:
            ts, Sh, c, s_ = a["t"], a["Sh"], a["c"], a["s"]
            d, c0 = float(a["head_diameter"]), float(a["c0"])
        o = np.argsort(s_)
        last = ts >= t[-1] - T - 1e-12
        fig, ax = plt.subplots(3, 1, figsize=(7, 8), sharex=True)
        x = s_[o] / d
        ax[0].plot(x, Sh[0, o], "k--", lw=0.8, label="static")
        ax[0].plot(x, Sh[last][:, o].mean(axis=0), lw=0.9, label="moving (period mean)")
        ax[0].fill_between(x, Sh[last][:, o].min(axis=0), Sh[last][:, o].max(axis=0), alpha=0.3)
        ax[0].set_ylabel("Sh")
        ax[0].set_yscale("log")
        ax[0].legend()
        inc = 100 * local_increase(Sh[0, o], Sh[last][:, o].mean(axis=0))
        ax[1].plot(x, inc, lw=0.9)
        ax[1].set_ylabel(f"Sh increase [%]\n(static Sh > {SH_FLOOR:g})")
        ax[2].plot(x, c[0, o] / c0, "k--", lw=0.8)
        ax[2].plot(x, c[last][:, o].mean(axis=0) / c0, lw=0.9)
        ax[2].set_ylabel("$c_s/c_0$")
        ax[2].set_xlabel("s / d (from the front stagnation point, over the top, to the tip and back)")
        fig.suptitle("Fig. 5: local mass transfer on the surface")
        fig.tight_layout()
        _save(fig, out / "fig5.png", paths)
    (out / "numbers.json").write_text(json.dumps(nb, indent=1))
    (out / "numbers.md").write_text(f"<!-- generated by python -m verification.stage4b_figures {run} -->\n\n"
                                    + paper_table(nb))
    return paths


#: Fig. 6's segment: where on the tail (fraction of the tail's length from the head's rear) and
#: how far into the liquid and into the biofilm, in head diameters. The paper's point IV is not
#: placed in its text: an assumption, stated in the figure.
PROFILE_AT = 0.75
PROFILE_OUT, PROFILE_IN = 0.25, 0.08


def field_figures(run: Path, out: Path) -> list[Path]:
    """Fig. 2 (c around the streamer, static and at the run's last state) and Fig. 6 (c along a
    segment normal to the tail's upper surface, static and moving) from ``checkpoint.npz``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.tri import Triangulation

    from streamer.model import build_model
    from streamer.observers import load_checkpoint
    from streamer.physics.ale_transport import probe_matrix
    from streamer.plots import draw_outline
    from streamer.scene import scene_from_dict

    summ = json.loads((run / "summary.json").read_text())
    model = build_model(scene_from_dict(summ["scene"]))
    tr = model.transport
    static = model.initial_state().aux["transport"] if not hasattr(model, "cycle") else None
    if static is None:  # a replay: its initial state carries the static field onto phase 0
        st = model.initial_state()
        c_static = tr.split(st.aux["transport"].x)[0]
    else:
        c_static = tr.split(static.x)[0]
    state, _, _ = load_checkpoint(run)
    c_mov, d_mov = tr.split(state.aux["transport"].x)
    g = model.scene.geometry
    d0, c0 = g.head_diameter, model.scene.materials.inlet_concentration
    paths = []
    nv = int(tr.mesh.t.max()) + 1
    fig, ax = plt.subplots(2, 1, figsize=(9, 5.5), sharex=True)
    for a, (c, d, title) in zip(ax, ((c_static, np.zeros_like(d_mov), "static"),
                                     (c_mov, d_mov, f"moving, t = {state.t:.4f} s"))):
        X = (tr.nodes0[:, :nv] + d[:, :nv]) * 1e3  # mm
        tri = Triangulation(X[0], X[1], tr.mesh.t.T)
        im = a.tripcolor(tri, c[:nv] / c0, shading="gouraud", cmap="viridis", vmin=0, vmax=1)
        draw_outline(a, tr.mesh, points=X, scale=1.0)  # the biofilm's surface, where it is now
        a.set_xlim(1e3 * (g.head_center[0] - d0), 1e3 * (g.head_center[0] + 8 * d0))
        a.set_ylim(1e3 * (g.head_center[1] - 1.5 * d0), 1e3 * (g.head_center[1] + 1.5 * d0))
        a.set_aspect("equal")
        a.set_ylabel("y [mm]")
        a.set_title(title, fontsize=9)
    fig.colorbar(im, ax=ax, label="$c/c_0$", shrink=0.8)
    ax[-1].set_xlabel("x [mm]")
    fig.suptitle("Fig. 2: substrate around the streamer")
    _save(fig, out / "fig2.png", paths, dpi=130)

    # Fig. 6: the upper surface node of the tail nearest PROFILE_AT of the tail's length
    bas = tr.reference.basis
    tail = bas.get_dofs(model._surfaces["tail"]).all()
    x_rear = g.head_center[0] + d0 / 2
    target = x_rear + PROFILE_AT * g.tail_length
    up = tail[bas.doflocs[1, tail] > g.head_center[1]]
    k = up[np.argmin(np.abs(bas.doflocs[0, up] - target))]
    prof = {}
    for name, c, d in (("static", c_static, np.zeros_like(d_mov)), ("moving", c_mov, d_mov)):
        mesh = tr.deformed_mesh(d)
        from skfem import Basis

        b = Basis(mesh, bas.elem)
        # the surface normal there: from the two neighbouring surface nodes, turned outwards
        p = mesh.doflocs[:, up]
        i = np.argsort(np.hypot(*(p - mesh.doflocs[:, [k]])))[1:3]
        tvec = p[:, i[1]] - p[:, i[0]]
        n = np.array([-tvec[1], tvec[0]]) / np.hypot(*tvec)
        n = n if n[1] > 0 else -n
        s = np.linspace(-PROFILE_IN * d0, PROFILE_OUT * d0, 200)
        pts = mesh.doflocs[:, [k]] + n[:, None] * s[None, :]
        prof[name] = (s, probe_matrix(b, pts) @ c / c0)
    fig, a = plt.subplots(figsize=(6, 4))
    for name, (s, c) in prof.items():
        a.plot(1e6 * s, c, "--" if name == "static" else "-", label=name)
    a.axvline(0, c="k", lw=0.6)
    a.set_xlabel("distance from the tail surface along its normal [µm] (biofilm < 0 < liquid)")
    a.set_ylabel("$c/c_0$")
    a.set_title(f"Fig. 6: profile at {PROFILE_AT:.2f} of the tail's length (assumed point IV)", fontsize=9)
    a.legend()
    fig.tight_layout()
    _save(fig, out / "fig6.png", paths)
    np.savez(out / "fig6_profiles.npz", **{f"{k}_s": v[0] for k, v in prof.items()},
             **{f"{k}_c": v[1] for k, v in prof.items()})
    return paths


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run")
    ap.add_argument("--out")
    ap.add_argument("--no-fields", action="store_true", help="skip Figs. 2 and 6 (they rebuild the model)")
    a = ap.parse_args(argv)
    run = Path(a.run)
    out = Path(a.out or run)
    out.mkdir(parents=True, exist_ok=True)
    for p in figures(run, out):
        print("wrote", p)
    if (run / "checkpoint.npz").exists() and not a.no_fields:
        for p in field_figures(run, out):
            print("wrote", p)
    print(json.dumps(numbers(run), indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
