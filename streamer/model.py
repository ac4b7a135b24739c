"""Compose only the physics a scene calls for, solve it, and collect the results.

``build_model(scene)`` makes the mesh and the sub-models the scene's switches ask for and
records what it built in ``Model.components``; ``Model.run()`` solves and returns a
:class:`RunResult` (plain numbers, arrays and the mesh — no files: writing is :mod:`streamer.io`).
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from .diagnostics import boundary_flux, boundary_measure, reactive_measure, uptake
from .observers import FiniteGuard, PositivityMonitor, SeriesRecorder, progress_bar
from .physics.kinetics import Kinetics  # noqa: F401  (re-exported through results)
from .results import RunResult, kinetics_of, post_solve  # noqa: F401  (public API of this module)
from .physics.transport import TransportProblem
from .scene import Scene
from .solvers.steady import solve_steady
from .solvers.time import integrate

log = logging.getLogger(__name__)


@dataclass
class Model:
    scene: Scene
    mesh: Any
    components: list[str]
    transport: TransportProblem | None = None
    build_time_s: float = 0.0

    @property
    def unknowns(self) -> dict[str, int]:
        out = {}
        if self.transport is not None:
            out["concentration"] = self.transport.ndofs
        return out

    # ------------------------------------------------------------------ run
    def run(self, quiet: bool = True) -> RunResult:
        sc = self.scene
        pr = self.transport
        t0 = time.perf_counter()
        c0 = sc.materials.inlet_concentration
        series: list[dict] = []
        if sc.physics.transport == "steady":
            guess = np.full(pr.ndofs, c0)
            r = solve_steady(pr, guess, c0)
            c, dcdt = r.x, None
            solver_info = {"newton_iterations": r.iterations, "factorizations": r.factorizations,
                           "residual_history": r.residual_norms}
        else:
            surface_len = boundary_measure(self.mesh, "surface")
            rec = SeriesRecorder({
                "surface_flux": lambda t, c, d: (boundary_flux(pr, c, "surface", d) / surface_len
                                                 if d is not None else math.nan),
                "uptake": lambda t, c, d: uptake(pr, c),
                "c_min": lambda t, c, d: float(np.min(c)),
            })
            pos = PositivityMonitor()
            n = max(1, int(round(sc.numerics.t_end / sc.numerics.dt)))
            with progress_bar(n, f"{sc.name}: time steps", quiet) as bar:
                tr = integrate(pr, np.full(pr.ndofs, sc.materials.initial_concentration),
                               sc.numerics.t_end, sc.numerics.dt, scheme=sc.numerics.time_scheme,
                               observers=[FiniteGuard(), pos, rec], progress=bar)
            c = tr.c
            dcdt = None
            series = rec.rows
            solver_info = {"time_steps": len(tr.times) - 1,
                           "newton_iterations_total": int(sum(tr.newton_iterations)),
                           "min_concentration_over_run": pos.minimum}
        solve_time = time.perf_counter() - t0
        failures: dict[str, str] = {}
        results = post_solve(failures, "diagnostics", self._transport_results, c, dcdt, default={})
        results.update(solver_info)
        results["solve_time_s"] = solve_time
        return RunResult(scene=sc, results=results, mesh=self.mesh, basis=pr.basis,
                         fields={"concentration": c}, series=series,
                         profiles=post_solve(failures, "profiles", self._profiles, c, default={}),
                         components=list(self.components), failures=failures)

    def _transport_results(self, c: np.ndarray, dcdt) -> dict[str, Any]:
        sc, pr = self.scene, self.transport
        m = sc.materials
        flux_total = boundary_flux(pr, c, "surface", dcdt)
        area = boundary_measure(self.mesh, "surface")
        upt = uptake(pr, c)
        vol = reactive_measure(pr)
        r_bulk = float(pr.kinetics(np.array([m.inlet_concentration]))[0])
        out = {
            "surface_flux": flux_total / area,  # mol m^-2 s^-1
            "surface_flux_units": "mol m^-2 s^-1",
            "uptake": upt,
            "uptake_units": "mol m^-2 s^-1" if self.mesh.dim() == 1 else "mol m^-1 s^-1",
            "effectiveness": upt / (vol * r_bulk) if r_bulk > 0 else math.nan,
            "c_min": float(np.min(c)),
            "c_min_relative": float(np.min(c)) / m.inlet_concentration,
            "c_max": float(np.max(c)),
        }
        if dcdt is None and upt != 0:
            out["balance_error"] = abs(flux_total - upt) / abs(upt)
        return out

    def _profiles(self, c: np.ndarray) -> dict[str, dict[str, np.ndarray]]:
        """A 1D profile of c: along the slab, or along a radius of the disk."""
        g = self.scene.geometry
        if g.kind == "slab":
            x = self.transport.basis.doflocs[0]
            order = np.argsort(x)
            return {"profile": {"x": x[order], "c": c[order]}}
        if g.kind == "disk":
            r = np.hypot(*self.transport.basis.doflocs)  # every DOF: the field is radial
            order = np.argsort(r)
            return {"profile": {"r": r[order], "c": c[order]}}
        return {}


def build_mesh(scene: Scene):
    """The mesh a slab / disk scene needs (channel meshes: :mod:`streamer.geometry`)."""
    from . import mesh as meshing

    g, n = scene.geometry, scene.numerics
    if g.kind == "slab":
        return meshing.interval_mesh(g.thickness, max(1, math.ceil(g.thickness / n.mesh_size - 1e-9)))
    if g.kind == "disk":
        return meshing.disk_mesh(g.diameter / 2, n.mesh_size, order=n.element_order)
    raise NotImplementedError(f"geometry.kind = {g.kind!r} is built by the channel model")


#: which scene keys set each part of the size field (for the element-count guard's message)
_PART_KEYS = {"interface": ("interface_size",), "biofilm": ("biofilm_size",),
              "wake": ("wake_size", "wake_length"), "far": ("far_size",), "size": ("size",)}


def estimate_elements(scene: Scene, limit: float | None = None):
    """The :class:`~streamer.geometry.ElementEstimate` of a scene's mesh, before meshing: L/h
    intervals for a slab, area/(√3/4 h²) triangles for a disk and, for a channel, that integral
    over the size field (:func:`streamer.geometry.estimate_elements`; it may stop early, with a
    lower bound, once it exceeds ``limit``)."""
    from .geometry import TRIANGLE_AREA, ElementEstimate

    g, n = scene.geometry, scene.numerics
    if g.kind == "slab":
        total = float(math.ceil(g.thickness / n.mesh_size - 1e-9))
        return ElementEstimate(total, {"size": total})
    if g.kind == "disk":
        total = math.pi * (g.diameter / 2) ** 2 / (TRIANGLE_AREA * n.mesh_size**2)
        return ElementEstimate(total, {"size": total})
    from .channel import estimate_channel_elements

    return estimate_channel_elements(scene, limit)


def check_mesh_budget(scene: Scene) -> float:
    """Refuse (:class:`SceneError`) a scene whose mesh would exceed ``numerics.mesh.max_elements``,
    naming the sizes that make most of it; return the estimated element count."""
    from .scene import SceneError

    limit = scene.numerics.max_elements
    est = estimate_elements(scene, limit)
    total = est.total
    if total <= limit:
        return total
    m = scene.to_dict()["numerics"]["mesh"]
    causes = []
    for part, count in sorted(est.parts.items(), key=lambda kv: -kv[1]):
        if count >= 0.1 * total:
            keys = " and ".join(f"numerics.mesh.{k} = {m[k]:.3g} m" for k in _PART_KEYS[part])
            causes.append(f"{keys} ({100 * count / total:.0f} %)")
    raise SceneError(
        f"numerics.mesh: the mesh would have {'about' if est.complete else 'at least'} "
        f"{total:.2g} elements (estimate), above numerics.mesh.max_elements = {limit}; most of "
        f"them come from {'; '.join(causes)}; expected coarser sizes (or a larger "
        f"numerics.mesh.max_elements)")


def build_model(scene: Scene) -> Model:
    """Build exactly the sub-models the scene's physics switches call for (after checking the
    element-count estimate against ``numerics.mesh.max_elements``)."""
    t0 = time.perf_counter()
    check_mesh_budget(scene)
    from .fsi_model import build_fsi_model, is_fsi_scene

    if is_fsi_scene(scene):  # stage 4a: unsteady flow or an elastic tail
        if scene.physics.transport == "coupled":  # stage 4b: and the substrate on it
            from .coupled_model import build_coupled_model

            return build_coupled_model(scene)
        if scene.physics.transport == "replay":  # stage 4b: driven by a recorded cycle
            from .replay import build_replay_model

            return build_replay_model(scene)
        return build_fsi_model(scene)
    if scene.geometry.kind == "channel":
        from .channel import build_channel_model  # stage 3

        return build_channel_model(scene)
    mesh = build_mesh(scene)
    components = [f"mesh:{scene.geometry.kind}"]
    kin = kinetics_of(scene)
    pr = TransportProblem(
        mesh, order=scene.numerics.element_order, diffusivity=scene.materials.biofilm_diffusivity,
        kinetics=kin, dirichlet={"surface": scene.materials.inlet_concentration},
        solver=scene.numerics.linear_solver,
    )
    components += [f"transport:{op}" for op in pr.assembled]
    if kin.active:
        components.append(f"kinetics:{kin.kind}")
    return Model(scene=scene, mesh=mesh, components=components, transport=pr,
                 build_time_s=time.perf_counter() - t0)


def run_scene(scene: Scene, quiet: bool = True, keep_going: bool = False, *,
              observers=(), resume=None, series_rows=None) -> RunResult:
    """Build and run a scene; ``results`` gets the groups, unknowns and wall time.

    A step after the solve that fails (a diagnostic) raises ``RuntimeError`` naming it, unless
    ``keep_going``: the result then lists it in ``failures`` and holds everything else (the
    command line writes that, and exits 1). Time-stepping scenes (stage 4) take ``observers``
    (:mod:`streamer.observers`) and may ``resume`` from a checkpointed state (with the series
    rows recorded so far).
    """
    from .fsi_model import is_fsi_scene

    from .observers import waiting

    t0 = time.perf_counter()
    with waiting(f"{scene.name}: meshing and assembling", quiet):
        model = build_model(scene)
    if is_fsi_scene(scene):
        out = model.run(quiet=quiet, observers=observers, resume=resume, series_rows=series_rows)
    else:
        out = model.run(quiet=quiet)
    if out.failures and not keep_going:
        raise RuntimeError("after the solve, " + "; ".join(f"{k} failed: {v}"
                                                          for k, v in out.failures.items()))
    out.results["unknowns"] = model.unknowns
    out.results["groups"] = scene.groups()
    out.results["components"] = model.components
    out.results["build_time_s"] = model.build_time_s
    out.results["wall_time_s"] = time.perf_counter() - t0
    return out
