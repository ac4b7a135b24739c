"""Lesson 6: transport on a moving mesh — conservation, the wall's velocity, and the replay.

Lesson 5's cylinder (imported from ``lesson5_moving.py``: a perfect sink in the potential flow of a
stream U = 1 at Pe = 400, oscillating across it, y_c = A sin(2πft), f d/U = 0.2, on a mesh that
moves rigidly with it out to r = 1.5 d), now to look at the numerics of the moving mesh:

1. the geometric conservation law: c ≡ 1 stays 1 under the cylinder's mesh motion;
2. the liquid's velocity at the moving wall: the mesh's discrete (BDF2) wall velocity V_h against
   the exact V — the latter is a flow through the wall of O(Δt²) and a wrong enhancement; the
   time step halved; the coarse mesh;
3. the replay idea: the periodic motion replayed phase by phase, each phase's assembled problem and
   factorisation kept, against the direct run — the same Sh̄(t), and the time each took (measured:
   wall and CPU time per period).

Run:   python lessons/scripts/lesson6_ale.py [--quick] [--out DIR]
Writes DIR/lesson6_replay.png, DIR/lesson6_ale.txt (every number the lesson quotes) and, not with
--quick, the exercise's answer DIR/lesson6_exercise.txt. ``--quick`` (the tests): the coarse mesh,
no wall-velocity, time-step or mesh variants. Ends with checks (assertions): c ≡ 1 preserved to
round-off, the replay equal to the direct run to the solver's tolerance with no factorisation
after its second period, and V_h's error against V second order in Δt.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from lesson5_moving import (  # noqa: E402
    A_REF, F0, MESHES, PE, PERIODS, STEPS, Motion, harmonics, o_grid, peak_phase, potential_flow,
    quasi_steady, run_moving, sherwood, static, transport)

from streamer.physics.ale_transport import ALETransport  # noqa: E402

lines: list[str] = []
T_START, C_START = time.perf_counter(), time.process_time()


def say(text: str = "") -> None:
    print(text, flush=True)
    lines.append(text)


def vh_error(steps: int) -> float:
    """Relative error of the amplitude of the mesh's BDF2 wall velocity V_h against V's, at
    ``steps`` steps per period (V_h at the end of a period, where V = V0, against V0)."""
    mo = Motion(A_REF)
    return mo.V_h(1 / F0, 1 / F0 / steps) / mo.V(0.0) - 1


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parents[1] / "figures")
    ap.add_argument("--quick", action="store_true", help="coarse mesh, no variants (also STREAMER_QUICK=1)")
    args = ap.parse_args()
    quick = args.quick or os.environ.get("STREAMER_QUICK") == "1"
    args.out.mkdir(parents=True, exist_ok=True)
    main_mesh = "coarse" if quick else "fine"
    mesh = o_grid(*MESHES[main_mesh])
    tr = transport(mesh)
    st_static, pr_static, _ = static(tr)
    Sh0 = sherwood(tr, pr_static, st_static)
    say(f"the cylinder of lesson 5 on the {main_mesh} O-grid ({tr.ndofs} P2 unknowns), Pe = {PE:g}: "
        f"Sh̄0 = {Sh0:.3f} at rest; A/d = {A_REF:g}, f d/U = {F0:g}, {STEPS} steps per period")

    # ======================================================================= 1. geometric conservation
    say()
    tr_one = ALETransport(mesh, order=2, diffusivity=1.0 / PE, dirichlet={"surface": 1.0, "inlet": 1.0},
                          tol=1e-13)
    st1 = tr_one.initial_state(np.ones(tr_one.ndofs), dt=0.25)
    mo = Motion(1.0)
    for k in range(1, 9):
        yc, V = mo.yc(0.25 * k), mo.V_h(0.25 * k, 0.25, first=k == 1)
        st1, _, _ = tr_one.step(st1, 0.25, mo.displacement(tr_one.nodes0, 0.25 * k),
                                lambda x, t, yc=yc, V=V: potential_flow(x, yc, V))
    gcl = float(np.max(np.abs(tr_one.split(st1.x)[0] - 1.0)))
    say(f"1. c ≡ 1 (c = 1 on every boundary) under the motion A/d = 1, 8 BDF2 steps: max |c − 1| = {gcl:.1e}")

    # ======================================================================= 2. the direct run
    say()
    ref = run_moving(tr, Motion(A_REF), start=st_static)
    ref_mean = harmonics(ref["sh"], STEPS)[0]
    qs = quasi_steady(A_REF * 2 * math.pi * F0)
    say(f"2. A/d = {A_REF:g}, the direct run ({PERIODS} periods, a new problem every step): Sh̄_t = {ref_mean:.3f}, "
        f"enhancement {ref_mean / Sh0 - 1:+.2%} (quasi-steady {qs - 1:+.2%}); maximum "
        f"{ref['sh'][-STEPS:].max() / Sh0 - 1:+.2%}; peak at "
        f"{peak_phase(ref['t'][-STEPS:], ref['sh'][-STEPS:], Motion(A_REF)):+.0f}° after mid-stroke")
    variants = {}
    if not quick:
        sh = run_moving(tr, Motion(A_REF), start=st_static, exact_v=True, replay=True)["sh"]
        variants["exact_v"] = harmonics(sh, STEPS)[0]
        say(f"the liquid's wall velocity the exact V instead of the mesh's BDF2 V_h (a flow through the moving "
            f"wall of O(Δt²)): Sh̄_t = {variants['exact_v']:.3f}, enhancement {variants['exact_v'] / Sh0 - 1:+.2%}, "
            f"maximum {sh[-STEPS:].max() / Sh0 - 1:+.2%} — wrong; at {STEPS} steps per period V_h's amplitude "
            f"is {vh_error(STEPS):+.1%} off V's")
        r2 = run_moving(tr, Motion(A_REF), steps=2 * STEPS, start=st_static, replay=True)
        t, sh = r2["t"], r2["sh"]
        variants["dt"] = harmonics(sh, 2 * STEPS)[0]
        say(f"{2 * STEPS} steps per period: Sh̄_t = {variants['dt']:.3f} ({variants['dt'] / ref_mean - 1:+.2%} "
            f"against {STEPS} steps; enhancement {variants['dt'] / Sh0 - 1:+.2%}), maximum "
            f"{sh[-2 * STEPS:].max():.3f}, peak at "
            f"{peak_phase(t[-2 * STEPS:], sh[-2 * STEPS:], Motion(A_REF)):+.0f}° after mid-stroke")
        tr_c = transport(o_grid(*MESHES["coarse"]))
        st_c, pr_c, _ = static(tr_c)
        sh0_c = sherwood(tr_c, pr_c, st_c)
        variants["coarse"] = harmonics(run_moving(tr_c, Motion(A_REF), start=st_c, replay=True)["sh"], STEPS)[0]
        say(f"the coarse mesh ({tr_c.ndofs} P2 unknowns): Sh̄0 = {sh0_c:.3f}, Sh̄_t = {variants['coarse']:.3f}, "
            f"enhancement {variants['coarse'] / sh0_c - 1:+.2%} (fine: {ref_mean / Sh0 - 1:+.2%})")

    # ======================================================================= 3. replay
    say()
    rp = run_moving(tr, Motion(A_REF), start=st_static, replay=True)
    diff_rp = float(np.max(np.abs(rp["sh"] - ref["sh"])) / Sh0)

    def per_period(v, fmt="{:.1f}"):
        return ", ".join(fmt.format(x) for x in v)

    say(f"3. replay of A/d = {A_REF:g}, {PERIODS} periods: CPU time per period direct {per_period(ref['cpu'])} s, "
        f"replay {per_period(rp['cpu'])} s (last period: {ref['cpu'][-1] / max(rp['cpu'][-1], 1e-3):.0f} times "
        f"less); wall time direct {per_period(ref['wall'])} s, replay {per_period(rp['wall'])} s (shared machine); "
        f"factorisations per period direct {per_period(ref['facs'], '{}')}, replay {per_period(rp['facs'], '{}')}; "
        f"max |Sh̄_replay − Sh̄_direct| / Sh̄0 = {diff_rp:.1e}")

    # ======================================================================= figure
    fig, axs = plt.subplots(1, 2, figsize=(11, 3.6), layout="constrained")
    ax = axs[0]
    ax.plot(ref["t"] * F0, ref["sh"], "-", label="direct")
    ax.plot(rp["t"] * F0, rp["sh"], "x", ms=4, label="replay")
    ax.set_xlabel("t f")
    ax.set_ylabel("Sh̄(t)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    ax.set_title(f"A/d = {A_REF:g}: max difference {diff_rp:.0e} of Sh̄0", fontsize=10)
    ax = axs[1]
    x = np.arange(1, PERIODS + 1)
    ax.bar(x - 0.2, ref["cpu"], 0.4, label="direct")
    ax.bar(x + 0.2, rp["cpu"], 0.4, label="replay")
    ax.set_xticks(x)
    ax.set_xlabel("period")
    ax.set_ylabel("CPU time [s] (measured)")
    ax.legend(fontsize=8)
    ax.set_title("cost per period: the replay keeps each phase's problem", fontsize=10)
    fig.savefig(args.out / "lesson6_replay.png", dpi=80)
    plt.close(fig)

    # ======================================================================= the exercise (full)
    if not quick:
        ex = (f"V_h's amplitude against V's: {vh_error(STEPS):+.2%} at {STEPS} steps per period, "
              f"{vh_error(2 * STEPS):+.2%} at {2 * STEPS} (ratio {vh_error(STEPS) / vh_error(2 * STEPS):.2f}; "
              f"second order: 4); enhancement at {STEPS} steps {ref_mean / Sh0 - 1:+.2%}, at {2 * STEPS} "
              f"{variants['dt'] / Sh0 - 1:+.2%}, quasi-steady {qs - 1:+.2%}")
        print("exercise: " + ex)
        (args.out / "lesson6_exercise.txt").write_text(ex + "\n")

    # ======================================================================= the checks
    say()
    say(f"check: c ≡ 1 preserved under the mesh motion to round-off: {gcl:.1e} (1e-12)")
    assert gcl < 1e-12, gcl
    say(f"check: the replay gives the direct run's Sh̄(t) to {diff_rp:.0e} of Sh̄0 (1e-6); after its first period "
        f"it factorises only phase 1's matrix, first kept in period 2 (the start was BDF1), then nothing: "
        f"{rp['facs']}")
    assert diff_rp < 1e-6, diff_rp
    assert rp["facs"][1] <= 1 and all(f == 0 for f in rp["facs"][2:]), rp["facs"]
    ratio = vh_error(STEPS) / vh_error(2 * STEPS)
    # the BDF2 derivative of a sine at its zero, (4 sin θ − sin 2θ)/(2θ) = 1 + θ²/3 − 7θ⁴/60 + O(θ⁶)
    series = [th * th / 3 - 7 * th**4 / 60 for th in (2 * math.pi / STEPS, math.pi / STEPS)]
    pred = series[0] / series[1]
    say(f"check: V_h's error against V falls as Δt² (BDF2): ratio {ratio:.3f} when Δt is halved (4 ± 0.5); "
        f"the error's series θ²/3 − 7θ⁴/60 (θ = ωΔt) predicts {pred:.3f} (± 0.005, its O(θ⁶) rest)")
    assert abs(ratio - 4) < 0.5 and abs(ratio - pred) < 0.005, (ratio, pred)
    say(f"(script run in {time.perf_counter() - T_START:.0f} s wall, {time.process_time() - C_START:.0f} s CPU)")
    (args.out / "lesson6_ale.txt").write_text("\n".join(lines[:-1]) + "\n")
    print(f"OK: figures in {args.out}")


if __name__ == "__main__":
    main()
