"""Figures (matplotlib, Agg backend): PNG for runs, PNG + SVG for the docs."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def save(fig, path: Path, svg: bool = False) -> list[Path]:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=130, bbox_inches="tight")
    out = [path]
    if svg:
        fig.savefig(path.with_suffix(".svg"), bbox_inches="tight")
        out.append(path.with_suffix(".svg"))
    plt.close(fig)
    return out


def run_figures(result, out: Path) -> list[Path]:
    """The figures of one run: the concentration profile/field, and the time series."""
    sc = result.scene
    c0 = sc.materials.inlet_concentration
    written = []
    prof = result.profiles.get("profile")
    if prof is not None:
        fig, ax = plt.subplots(figsize=(5, 3.4))
        xkey = "x" if "x" in prof else "r"
        ax.plot(prof[xkey] * 1e6, prof["c"] / c0, ".-" if len(prof["c"]) < 60 else "-", lw=1.2)
        ax.set_xlabel(("depth from substratum x" if xkey == "x" else "radius r") + " [µm]")
        ax.set_ylabel("c / c0")
        ax.set_title(f"{sc.name}: concentration")
        ax.grid(alpha=0.3)
        written += save(fig, out / "concentration_profile.png")
    if sc.geometry.kind == "channel" and "concentration" not in result.fields:
        return written + fsi_figures(result, out)
    if sc.geometry.kind == "channel":
        return written + channel_figures(result, out)
    if result.mesh.dim() == 2:
        fig, ax = plt.subplots(figsize=(5, 4.2))
        c = result.fields["concentration"][: result.mesh.nvertices]
        nv = result.mesh.nvertices
        tri = ax.tripcolor(result.mesh.p[0, :nv] * 1e6, result.mesh.p[1, :nv] * 1e6, result.mesh.t[:3].T,
                           c / c0, shading="gouraud", cmap="viridis")
        fig.colorbar(tri, ax=ax, label="c / c0")
        ax.set_aspect("equal")
        ax.set_xlabel("x [µm]")
        ax.set_ylabel("y [µm]")
        ax.set_title(f"{sc.name}: concentration")
        written += save(fig, out / "concentration_field.png")
    if result.series:
        t = np.array([r["t"] for r in result.series])
        q = np.array([r["surface_flux"] for r in result.series])
        fig, ax = plt.subplots(figsize=(5, 3.2))
        ax.plot(t, q, "-")
        ax.set_xlabel("t [s]")
        ax.set_ylabel("surface flux [mol m⁻² s⁻¹]")
        ax.grid(alpha=0.3)
        written += save(fig, out / "surface_flux.png")
    return written


def _zoom_window(sc):
    """Axis limits [m] around the streamer: a head diameter upstream, two behind the tail."""
    g = sc.geometry
    d = g.head_diameter
    x0 = g.head_center[0] - 1.5 * d
    x1 = g.head_center[0] + d / 2 + (g.tail_length if g.tail_shape != "none" else 0.0) + 2 * d
    return x0, x1, g.head_center[1] - 1.5 * d, g.head_center[1] + 1.5 * d


#: the mesh boundaries that make up the biofilm's surface Γ (head and tail)
SURFACE_BOUNDARIES = ("head_surface", "tail_surface", "surface")


def draw_outline(ax, mesh, points=None, scale: float = 1.0, **style) -> bool:
    """Draw the biofilm's surface Γ (the facets of the mesh boundaries
    :data:`SURFACE_BOUNDARIES`) on ``ax``; ``points``: the vertex coordinates to use (e.g. a
    deformed mesh's; default ``mesh.p``), multiplied by ``scale`` (e.g. 1e3 for mm). Returns
    False when the mesh names no such boundary (nothing drawn)."""
    from matplotlib.collections import LineCollection

    bnd = getattr(mesh, "boundaries", None) or {}
    facets = [np.asarray(bnd[k]) for k in SURFACE_BOUNDARIES if k in bnd]
    if not facets:
        return False
    p = (mesh.p if points is None else points)[:, :mesh.nvertices] * scale
    ends = mesh.facets[:, np.concatenate(facets)]
    segs = np.stack([p[:, ends[0]].T, p[:, ends[1]].T], axis=1)
    ax.add_collection(LineCollection(segs, **({"colors": "w", "linewidths": 0.8} | style)))
    return True


def channel_figures(result, out: Path) -> list[Path]:
    """Concentration and velocity magnitude around the streamer, and Sh(s) along Γ."""
    sc, mesh = result.scene, result.mesh
    nv = mesh.nvertices
    x0, x1, y0, y1 = _zoom_window(sc)
    written = []
    fields = []
    if "concentration" in result.fields:
        fields.append(("concentration", result.fields["concentration"][:nv] / sc.materials.inlet_concentration,
                       "c / c0", "viridis"))
    if "velocity" in result.fields:
        u = result.fields["velocity"]
        fields.append(("velocity", np.hypot(u[0], u[1]), "|u| [m/s]", "magma"))
    for name, val, label, cmap in fields:
        fig, ax = plt.subplots(figsize=(7, 2.9))
        tri = ax.tripcolor(mesh.p[0, :nv] * 1e3, mesh.p[1, :nv] * 1e3, mesh.t[:3].T, val,
                           shading="gouraud", cmap=cmap)
        fig.colorbar(tri, ax=ax, label=label)
        draw_outline(ax, mesh, scale=1e3)
        ax.set_xlim(x0 * 1e3, x1 * 1e3)
        ax.set_ylim(y0 * 1e3, y1 * 1e3)
        ax.set_aspect("equal")
        ax.set_xlabel("x [mm]")
        ax.set_ylabel("y [mm]")
        ax.set_title(f"{sc.name}: {name}")
        written += save(fig, out / f"{name}_field.png")
    prof = result.profiles.get("surface")
    if prof is not None:
        fig, (a1, a2) = plt.subplots(2, 1, figsize=(6, 5), sharex=True)
        a1.semilogy(prof["s_over_d"], prof["Sh"], "-", lw=1.2)
        a1.set_ylabel("local Sh")
        a1.grid(alpha=0.3, which="both")
        a1.set_title(f"{sc.name}: Sh̄ = {result.results['Sh_mean']:.2f}")
        a2.plot(prof["s_over_d"], prof["c_over_c0"], "-", lw=1.2)
        a2.set_ylabel("c / c0 on Γ")
        a2.set_xlabel("s / d (from the front stagnation point, over the top)")
        a2.grid(alpha=0.3)
        written += save(fig, out / "local_sherwood.png")
    return written


def convergence_plot(tables: dict, path: Path, title: str, ylabel: str = "error") -> list[Path]:
    """log–log error vs h, one line per (label → (h, err, expected order))."""
    fig, ax = plt.subplots(figsize=(5, 3.8))
    for label, (h, err, p) in tables.items():
        h, err = np.asarray(h), np.asarray(err)
        (line,) = ax.loglog(h, err, "o-", label=label)
        ax.loglog(h, err[-1] * (h / h[-1]) ** p, ":", color=line.get_color(), lw=1)
    ax.set_xlabel("h")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    return save(fig, path, svg=False)


def work_precision_plot(curves: dict, path: Path, title: str) -> list[Path]:
    """log–log error vs wall time, one curve per method (label → (time, err))."""
    fig, ax = plt.subplots(figsize=(5.5, 4))
    for label, (t, err) in curves.items():
        ax.loglog(t, err, "o-", label=label)
    ax.set_xlabel("wall time [s]")
    ax.set_ylabel("error")
    ax.set_title(title)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    return save(fig, path)


def fsi_figures(result, out: Path) -> list[Path]:
    """Stage 4a: the tip's motion and the forces against time, and the deformed mesh."""
    sc = result.scene
    written: list[Path] = []
    series = result.series
    if len(series) > 1:
        t = np.array([r["t"] for r in series])
        panels = [k for k in ("tip_ux", "tip_uy", "drag", "lift") if k in series[0]]
        fig, axes = plt.subplots(len(panels), 1, figsize=(6.4, 1.8 * len(panels)), sharex=True)
        axes = np.atleast_1d(axes)
        units = {"tip_ux": "tip uₓ [m]", "tip_uy": "tip u_y [m]", "drag": "drag [N/m]", "lift": "lift [N/m]"}
        for ax, k in zip(axes, panels):
            ax.plot(t, [r[k] for r in series], lw=1.0)
            ax.set_ylabel(units[k])
            ax.grid(alpha=0.3)
        axes[-1].set_xlabel("t [s]")
        axes[0].set_title(f"{sc.name}: tip motion and forces")
        written += save(fig, out / "tip_and_forces.png")
    mesh = result.mesh
    if "displacement" in result.fields:
        nv = mesh.nvertices
        u = result.fields["displacement"][:, :nv]
        x, y = mesh.p[0, :nv] + u[0], mesh.p[1, :nv] + u[1]
        fig, ax = plt.subplots(figsize=(7, 3))
        sub = mesh.subdomains or {}
        tail = np.asarray(sub.get("tail", []))
        ax.triplot(x, y, mesh.t[:3].T, lw=0.2, color="0.6")
        if tail.size:
            ax.triplot(x, y, mesh.t[:3, tail].T, lw=0.4, color="C3")
        x0, x1, y0, y1 = _zoom_window(sc)
        ax.set_xlim(x0, x1)
        ax.set_ylim(y0, y1)
        ax.set_aspect("equal")
        ax.set_title(f"{sc.name}: deformed mesh at t = {result.results.get('t_final', 0):.4g} s")
        written += save(fig, out / "deformed_mesh.png")
    return written
