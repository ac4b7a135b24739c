"""Stage 4b: replay a recorded FSI limit cycle to drive the transport (one-way coupling).

The substrate does not act on the flow or the tail (the paper's model is one-way in that sense),
so once the FSI has reached its limit cycle the transport can be driven by *one recorded period*,
repeated, instead of solving the FSI again every step. Each phase of the cycle then has the same
mesh, velocity and step size every period: its assembled problem — and the factorisation of its
Jacobian — is kept and reused.

Recording (:class:`CycleRecorder`, an observer of any unsteady FSI / rigid-flow run with
``numerics.replay.record_window`` > 0): it keeps the FSI states of the last ``record_window``
seconds; at the end it finds the period T from the tip's transverse velocity, resamples the last
period on n = round(T/Δt) equal phases (linear interpolation in time between the recorded
steps; Δt the run's step, so a window in which steps were retried at a fraction of it is
resampled the same way), measures how periodic the motion is — the largest difference between the state at t and
at t − T over the period, relative to the largest value, for the displacement and the velocity —
and writes ``cycle.npz`` with a fingerprint of what defines the motion (geometry, flow, tail,
materials, FSI mesh and numerics, Δt).

The period is *closed* before it is written: a motion still growing or drifting ends the period
at x(t0 + T) ≠ x(t0), and repeating it as recorded would put a jump between the last phase and
the first into every period — a spurious mesh velocity of jump/Δt at the seam. The jump
d = x(t0 + T) − x(t0) is spread over the phases so that phase 0 is the run's last state (where a
concurrent run resumed from the run's checkpoint starts) and the latest phases, the nearest to
the limit cycle, are changed least. Displacement and velocity are closed *together*. With e
the jump of the mesh velocity ∂u/∂t (BDF2 from the recorded states, at both ends of the period),
the displacement gets the cubic c_u(s) = d_u h00(s) + T e h10(s) (Hermite basis, s = k/n: c_u =
d_u and c_u' = T e at s = 0, both zero at s = 1), and the velocity its rate c_u'(s)/T plus
w(s)(d_v − e), w(s) = ½(1 + cos πs). In the solid, where v = ∂u/∂t, d_v = e: the velocity is
the displacement's rate, the interface still moves with the fluid (a mismatch there would be a
velocity through the wall, in the concentration boundary layer), and in the fluid u − u_G
changes only by the smooth blend of its own jump. Position, velocity and mesh velocity all
repeat across the seam; the displacement stays zero where it is fixed. The pressure (and on a
fixed mesh the velocity) is blended with w. Its size, relative like the
defect, is reported as ``closure_u`` and ``closure_v`` beside the defect (an assumption of the
replay, documented on the stage 4b page: a small closure means the assumption costs little).

Replay (``physics.transport = "replay"``, ``numerics.replay.source`` = the FSI run's folder): the
fingerprint must match the scene's (another geometry, mesh or flow is refused, naming what
differs); the transport starts from the steady static field carried onto the cycle's first
configuration, with the period's last phase as its history, and steps with Δt = T/n.
"""

from __future__ import annotations

import hashlib
import json
import logging
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .coupled_model import CoupledModel, transport_mesh
from .observers import Observer
from .scene import Scene, SceneError
from .signals import periodic_stats
from .solvers.newton import NewtonSolver
from .solvers.stepping import State, StepFailure

log = logging.getLogger(__name__)

__all__ = ["Cycle", "CycleRecorder", "ReplayModel", "build_replay_model", "load_cycle", "motion_definition"]

CYCLE_FILE = "cycle.npz"
#: what the recorder found (period, defect; or why no cycle was written)
REPORT_FILE = "cycle.json"


#: the keys of a prescribed tail motion (part of a recording's definition only when prescribed,
#: so that recordings made before they existed keep their fingerprints)
_PRESCRIBED = ("tail_motion", "tail_motion_source", "tail_motion_scale")
#: ... and these only when they are not at their value from before they existed (recordings
#: made before them keep their fingerprints too)
_ADDED_LATER = {"tail_motion_frequency_scale": 1.0, "tail_motion_evenness": 0.0}


def motion_definition(scene: Scene) -> dict:
    """What defines the FSI motion of a scene (and so whether a recording fits it): geometry,
    flow / structure switches, boundaries, fluid and biofilm materials, the FSI mesh and
    numerics, the time step and scheme (and ρ∞ for generalized-α: the key does not enter a BDF2
    recording's definition, which stays what it was before the scheme existed) — not the
    substrate, transport or output keys."""
    d = scene.to_dict()
    n = d["numerics"]
    fsi = dict(n["fsi"])
    if fsi.get("mesh_motion_radius") == 0.0:  # a key added later: recordings made before lack it
        del fsi["mesh_motion_radius"]
    fsi.pop("predictor", None)  # Newton's initial guess: the same motion to the Newton tolerance
    time_keys = {"dt": n["time"]["dt"], "scheme": n["time"]["scheme"]}
    if n["time"]["scheme"] == "generalized-alpha":
        time_keys["rho_inf"] = n["time"]["rho_inf"]
    physics = {k: d["physics"][k] for k in ("flow", "structure")
               + (_PRESCRIBED if d["physics"].get("tail_motion") == "prescribed" else ())}
    for key, before in _ADDED_LATER.items():
        if d["physics"].get(key, before) != before:
            physics[key] = d["physics"][key]
    return {
        "geometry": d["geometry"],
        "physics": physics,
        "boundaries": {k: v for k, v in d["boundaries"].items() if k != "surface"},
        "materials": {k: d["materials"][k] for k in ("fluid", "biofilm") if k in d["materials"]},
        "numerics": {"mesh": n["mesh"], "fsi": fsi, "linear_solver": n["linear_solver"],
                     **time_keys},
    }


def _fingerprint(definition: dict) -> str:
    return hashlib.sha256(json.dumps(definition, sort_keys=True).encode()).hexdigest()[:16]


def _differences(a: Any, b: Any, prefix: str = "") -> list[str]:
    """Dotted keys where two nested dicts differ (for the refusal's message)."""
    if isinstance(a, dict) and isinstance(b, dict):
        out = []
        for k in sorted(set(a) | set(b)):
            out += _differences(a.get(k), b.get(k), f"{prefix}{k}.")
        return out
    return [] if a == b else [f"{prefix[:-1]} ({a!r} recorded, {b!r} here)"]


@dataclass
class Cycle:
    """One period of FSI states on n equal phases."""

    states: np.ndarray  # (n, ndofs)
    period: float  # T [s]
    t0: float  # time of phase 0 in the recorded run [s]
    defect: dict  # periodicity defect per field (relative)
    definition: dict
    fingerprint: str
    recorded_dt: float

    @property
    def phases(self) -> int:
        return self.states.shape[0]

    @property
    def dt(self) -> float:
        return self.period / self.phases


def load_cycle(source: str | Path) -> Cycle:
    """Read ``cycle.npz`` (a path to the file or to the run folder holding it)."""
    p = Path(source)
    if p.is_dir():
        p = p / CYCLE_FILE
    if not p.exists():
        raise SceneError(f"numerics.replay.source = {str(source)!r} is not allowed: there is no "
                         f"{CYCLE_FILE} there; expected the folder of an FSI run made with "
                         "numerics.replay.record_window > 0")
    with np.load(p, allow_pickle=False) as a:
        return Cycle(np.array(a["states"]), float(a["period"]), float(a["t0"]),
                     json.loads(str(a["defect_json"])), json.loads(str(a["definition_json"])),
                     str(a["fingerprint"]), float(a["recorded_dt"]))


class CycleRecorder(Observer):
    """Keeps the last ``window`` seconds of FSI states; writes ``cycle.npz`` at the end.

    With ``interval`` (the run's checkpoint interval) it also saves the window kept so far to
    ``cycle_window.npz`` on the checkpoints' schedule, and a resumed run starts from it (the
    states up to the resumed time), so that a run killed near its end still records a whole
    window. It must act before the checkpoint observer, so that the saved window always reaches
    the checkpoint's time."""

    WINDOW_FILE = "cycle_window.npz"

    def __init__(self, folder, window: float, scene: Scene, interval: float = 0.0):
        from .observers import IntervalObserver

        self.folder = Path(folder)
        self.window = float(window)
        self.definition = motion_definition(scene)
        self.buffer: deque = deque()
        self.report: dict = {}
        self._saver = IntervalObserver(interval) if interval > 0 else None

    def start(self, state, model) -> None:
        saved = self.folder / self.WINDOW_FILE
        if state.step > 0 and saved.exists():  # a resumed run: what was kept before it
            with np.load(saved, allow_pickle=False) as a:
                if str(a["fingerprint"]) == _fingerprint(self.definition):
                    keep = a["t"] <= state.t + 1e-12
                    self.buffer.extend(zip(a["t"][keep].tolist(), a["X"][keep]))
        if not self.buffer or self.buffer[-1][0] < state.t - 1e-12:
            self.buffer.append((state.t, state.x.copy()))

    def step(self, state, model) -> None:
        self.buffer.append((state.t, state.x.copy()))
        while self.buffer and self.buffer[0][0] < state.t - self.window - 1e-12:
            self.buffer.popleft()
        if self._saver is not None and self._saver.due(state):
            self._save_window()

    def _save_window(self) -> None:
        self.folder.mkdir(parents=True, exist_ok=True)
        tmp = self.folder / (self.WINDOW_FILE + ".tmp.npz")
        np.savez(tmp, t=np.array([b[0] for b in self.buffer]), X=np.array([b[1] for b in self.buffer]),
                 fingerprint=_fingerprint(self.definition))
        tmp.replace(self.folder / self.WINDOW_FILE)

    def finish(self, state, model, error=None) -> None:
        try:
            self.report = self.write(model)
        except ValueError as exc:  # not enough of a cycle: say so, keep the run's results
            self.report = {"written": False, "reason": str(exc)}
            log.warning("cycle recording: %s", exc)
            old = self.folder / CYCLE_FILE
            if old.exists():  # a cycle of an earlier, shorter run is not this run's
                old.unlink()
        from .io import write_json

        write_json(self.folder / REPORT_FILE, self.report)

    def write(self, model) -> dict:
        t = np.array([b[0] for b in self.buffer])
        X = np.array([b[1] for b in self.buffer])
        cyc = make_cycle(t, X, model, self.definition)
        self.folder.mkdir(parents=True, exist_ok=True)
        tmp = self.folder / (CYCLE_FILE + ".tmp.npz")
        np.savez(tmp, states=cyc.states, period=cyc.period, t0=cyc.t0,
                 defect_json=json.dumps(cyc.defect), definition_json=json.dumps(cyc.definition),
                 fingerprint=cyc.fingerprint, recorded_dt=cyc.recorded_dt)
        tmp.replace(self.folder / CYCLE_FILE)
        return {"written": True, "period_s": cyc.period, "phases": cyc.phases, "t0": cyc.t0,
                "periodicity_defect": cyc.defect}


def make_cycle(t: np.ndarray, X: np.ndarray, model, definition: dict) -> Cycle:
    """The last period of the recorded states (t, X) on equal phases (see the module docstring)."""
    if len(t) < 8:
        raise ValueError(f"only {len(t)} states recorded; a cycle needs a window of at least two periods")
    dts = np.diff(t)
    if len(dts) > 1 and dts[-1] < dts[-2] * (1 - 1e-9):  # the run's last step, cut to its end time
        t, X, dts = t[:-1], X[:-1], dts[:-1]
    # the run's step: a retried step is a fraction of it, and the steps grow back to it; the
    # phases are interpolated in time, so a window with retried steps is resampled like any other
    dt_run = float(dts.max())
    pr = model.problem
    signal = X[:, pr.index(1, np.array([model.tip_dof]))[0]]  # tip transverse velocity
    st = periodic_stats(t, signal)
    if not st.get("frequency") or not np.isfinite(st["frequency"]):
        raise ValueError("no periodic tip motion found in the recorded window")
    T = 1.0 / st["frequency"]
    if t[-1] - t[0] < 2 * T:
        raise ValueError(f"the recorded window ({t[-1] - t[0]:.4g} s) is shorter than two periods "
                         f"(T = {T:.4g} s); expected a longer numerics.replay.record_window")
    n = max(4, int(round(T / dt_run)))
    phase_t = t[-1] - T + T * np.arange(n) / n

    def at(times):
        i = np.clip(np.searchsorted(t, times) - 1, 0, len(t) - 2)
        w = ((times - t[i]) / (t[i + 1] - t[i]))[:, None]
        return (1 - w) * X[i] + w * X[i + 1]

    states = at(phase_t)
    earlier = at(phase_t - T)
    defect = {}
    s_now, s_then = [pr.split(x) for x in states], [pr.split(x) for x in earlier]
    # the closure: the jump between the period's end, x(t0 + T) (the run's last state), and its
    # start x(t0), spread smoothly over the phases so that the repeated period has no seam
    jump = X[-1] - states[0]
    s_jump = pr.split(jump)
    for f in ("u", "v"):
        if f not in s_now[0]:
            continue
        scale = max(float(np.max(np.abs(np.array([s[f] for s in s_now])))), 1e-300)
        defect[f] = max(float(np.max(np.abs(a[f] - b[f]))) for a, b in zip(s_now, s_then)) / scale
        defect[f"closure_{f}"] = float(np.max(np.abs(s_jump[f]))) / scale
    defect["tip_vy_periodic"] = bool(st.get("periodic"))
    s = (np.arange(n) / n)[:, None]
    w = 0.5 * (1.0 + np.cos(np.pi * s))
    if "u" in s_jump:
        # displacement and velocity closed together (module docstring)
        h = dt_run

        def mesh_rate(t1):  # BDF2 ∂u/∂t at t1 from the recorded (interpolated) states
            y = at(np.array([t1, t1 - h, t1 - 2 * h]))
            return pr.split((3 * y[0] - 4 * y[1] + y[2]) / (2 * h))["u"]

        e = mesh_rate(t[-1]) - mesh_rate(t[-1] - T)  # the jump of the mesh velocity
        du, dv = pr.displacement_vector(s_jump["u"]), pr.velocity_vector(s_jump["v"])
        e_as_u, e_as_v = pr.displacement_vector(e), pr.velocity_vector(e)
        rest = jump - du - dv  # the pressure
        h00, h10 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s
        dh00, dh10 = 6 * s**2 - 6 * s, 3 * s**2 - 4 * s + 1
        c_u = h00 * du + T * h10 * e_as_u
        c_v = (dh00 / T) * pr.velocity_vector(s_jump["u"]) + dh10 * e_as_v + w * (dv - e_as_v)
        states = states + c_u + c_v + w * rest
    else:  # a fixed mesh: the velocity (and pressure) blended smoothly
        states = states + w * jump[None, :]
    return Cycle(states, T, float(phase_t[0]), defect, definition, _fingerprint(definition), dt_run)


@dataclass
class ReplayModel(CoupledModel):
    """The transport driven by a recorded FSI cycle (see the module docstring)."""

    cycle: Cycle | None = None
    cache: bool = True
    _newtons: dict = field(default_factory=dict, repr=False)
    _static_row: dict = field(default_factory=dict, repr=False)
    #: numerics.replay.periodic's record (streamer.replay_periodic)
    periodic: dict = field(default_factory=dict, repr=False)

    def __post_init__(self):
        super().__post_init__()
        here = motion_definition(self.scene)
        if self.cycle.fingerprint != _fingerprint(here):
            diff = _differences(self.cycle.definition, here)
            raise SceneError("numerics.replay.source: the recording was made with another "
                             f"geometry, mesh or flow: {'; '.join(diff[:4])}"
                             f"{' ...' if len(diff) > 4 else ''}; expected a recording of this scene")
        if self.cycle.states.shape[1] != self.problem.ndofs:
            raise SceneError(f"numerics.replay.source: the recording holds {self.cycle.states.shape[1]} "
                             f"unknowns per state, this scene's FSI mesh {self.problem.ndofs}; "
                             "expected a recording of this mesh")

    def initial_state(self) -> State:
        """The static field (steady rigid flow, as the coupled start) carried onto phase 0."""
        t0 = time.perf_counter()
        static = super().initial_state()
        # the row of t = 0 is the static state itself (Sh̄₀ on the undeformed streamer)
        self._static_row = self._transport_row(static)
        cyc, tr = self.cycle, self.transport
        c = tr.split(static.aux["transport"].x)[0]
        d0 = self.displacement_of(cyc.states[0])
        d_last = self.displacement_of(cyc.states[-1])
        sub = State(0.0, tr.join(c, d0), cyc.dt, 0, (-cyc.dt, tr.join(c, d_last)))
        # the store the first steps' balance differentiates: the static field on the two
        # configurations the transport starts from (not on the static one)
        self._storage = [(-cyc.dt, float(tr.galerkin_mass_times(sub.previous[1]).sum())),
                         (0.0, float(tr.galerkin_mass_times(sub.x).sum()))]
        state = State(0.0, cyc.states[0].copy(), cyc.dt, 0, (-cyc.dt, cyc.states[-1].copy()))
        state.aux = {"transport": sub}
        self.timings["replay_initial_s"] = time.perf_counter() - t0
        return state

    def steps(self, state: State):
        """Phase after phase of the cycle; the transport step at each (problems kept per phase)."""
        if "transport" not in state.aux:
            raise ValueError("replay: the state has no transport part")
        cyc, tr, n = self.cycle, self.transport, self.cycle.phases
        t_end = self.scene.numerics.t_end
        from . import replay_periodic

        if state.step == 0 and self.scene.numerics.replay.get("periodic", "march") == "shooting":
            state = replay_periodic.shoot(self, state)  # the periodic state, a few periods before the end
        sub = state.aux["transport"]
        last = state
        k = state.step
        while state.t < t_end - 1e-9 * cyc.dt:
            k += 1
            j = k % n
            x = cyc.states[j]
            key = j if self.cache and k >= 2 else None  # the first step is BDF1
            newton = None
            if self.cache and key is not None:
                newton = self._newtons.setdefault(j, NewtonSolver(tr.solver, tol=tr.tol, maxit=20))
            t0 = time.perf_counter()
            try:
                sub, pr, info = tr.step(sub, cyc.dt, self.displacement_of(x), self.velocity_of(x),
                                        self.scene.numerics.transport_time_scheme, cache_key=key, newton=newton)
            except RuntimeError as exc:
                raise StepFailure(f"{exc}; the last good state (t = {last.t:.6g} s) is kept", last,
                                  {"t": state.t + cyc.dt, "transport": str(exc)})
            state = State(sub.t, x, cyc.dt, k, (last.t, last.x))
            state.aux = {"transport": sub}
            state.info = {"transport_newton_iterations": info["newton_iterations"],
                          "phase": j, "step_s": time.perf_counter() - t0}
            self._problem_now = pr
            replay_periodic.observe_phase(self, sub, j)
            last = state
            yield state

    def sample(self, state: State) -> dict:
        """The transport row and the replayed tip motion (no FSI solve, so no forces)."""
        pr = self.problem
        s = pr.split(state.x)
        row = {"t": state.t, "phase": int(state.info.get("phase", 0))}
        if "u" in s:
            row.update(tip_ux=float(s["u"][0, self.tip_dof]), tip_uy=float(s["u"][1, self.tip_dof]))
        row.update(tip_vx=float(s["v"][0, self.tip_dof]), tip_vy=float(s["v"][1, self.tip_dof]))
        tr_row = self._static_row if state.step == 0 and self._static_row else self._transport_row(state)
        row.update({k: (float(v) if not isinstance(v, (int, np.integer)) else int(v))
                    for k, v in tr_row.items()})
        row.update(newton_iterations=0, factorizations=0, retries=0, dt=state.dt,
                   min_det_fluid=1.0, min_det_solid=1.0, wall_s=time.perf_counter() - self._wall0)
        return row

    def summarise(self, series: list[dict]) -> dict:
        out = super().summarise(series)
        out["replay"] = {"period_s": self.cycle.period, "phases": self.cycle.phases,
                         "dt_s": self.cycle.dt, "recorded_dt_s": self.cycle.recorded_dt,
                         "periodicity_defect": self.cycle.defect, "cached_phases": len(self.transport._cache)}
        from .replay_periodic import periodic_summary

        out["replay"]["periodic"] = periodic_summary(self, series)
        return out


def build_replay_model(scene: Scene) -> ReplayModel:
    """The FSI problem (for its mesh and field layout only), the transport, and the cycle."""
    from .fsi_model import build_fsi_model

    cyc = load_cycle(scene.numerics.replay["source"])
    base = build_fsi_model(scene)
    t0 = time.perf_counter()
    tmesh = transport_mesh(scene)
    comps = [c for c in base.components if c.startswith("mesh:")] + [
        "replay:fsi-cycle", "mesh:transport", "transport:ale", "transport:diffusion",
        "transport:convection"]
    if scene.numerics.supg:
        comps.append("transport:supg")
    if scene.physics.reaction != "none":
        comps += ["transport:reaction", f"kinetics:{scene.physics.reaction}"]
    model = ReplayModel(scene=scene, mesh=base.mesh, problem=base.problem, components=comps,
                        timings=dict(base.timings), tmesh=tmesh, cycle=cyc,
                        cache=scene.numerics.replay["cache"])
    model.timings["transport_mesh_s"] = time.perf_counter() - t0
    model.build_time_s = base.build_time_s + time.perf_counter() - t0
    return model
