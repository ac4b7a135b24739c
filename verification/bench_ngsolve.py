"""Benchmark: our steady Navier–Stokes against NGSolve on Schäfer–Turek 2D-1, side by side (JSON).

    python -m verification.bench_ngsolve [--ngsolve-python PATH] [--tolerance 2e-4]
                                         [--out lessons/verification/generated/bench]

The drag coefficient c_D of the cylinder at Re = 20 (reference 5.57953523384, John & Matthies
2001) against the wall time of a whole solve — mesh, assembly, Newton from zero, the force — on
a ladder of meshes for each code, on the same machine and with the same two threads:

* **ours**: Taylor–Hood P2/P1 on a curved P2 mesh (``streamer.geometry.build_mesh``, sizes
  scaled by f), ``solve_steady_ns`` (stage 3's steady solver) with its defaults, c_D from the
  consistent residual force;
* **ours, FSI machinery**: the same meshes and elements solved by the machinery every FSI step
  runs on (``FSIProblem`` with a rigid body, steady: pointwise coefficients with closed-form
  derivatives, batched element matrices, ``NewtonSolver`` from zero), c_D from its residual
  force (``FSIProblem.forces``);
* **NGSolve**: Taylor–Hood P(k)/P(k−1), k = 2 and 3, on netgen meshes curved to order k, its
  Newton solver with UMFPACK (the PyPI wheel's Pardiso needs another MKL than ours), c_D from the
  residual tested with the cylinder's boundary values, the same definition as ours.

NGSolve is not a dependency of streamer: it is run by ``--ngsolve-python`` (default: this
Python), for example the interpreter of a separate virtual environment with ``pip install
ngsolve``. Without it, only our side is measured and the JSON says why.

The comparison reported: for each code, the least wall time of a level whose |c_D − ref| is
within ``--tolerance``, and their ratio (ours / NGSolve). Timings are measurements of this
machine (the JSON records its load), not assertions.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

#: Schäfer–Turek 2D-1 drag coefficient (John & Matthies 2001)
CD_REF = 5.57953523384
#: the mesh factors f of our ladder (sizes 0.02 f on the cylinder, 0.04 f in the wake, 0.08 f far)
OUR_FACTORS = (1.0, 0.7, 0.5, 0.35, 0.25)
#: NGSolve's ladder: (maxh, maxh on the cylinder, order k)
NGSOLVE_LEVELS = ((0.08, 0.02, 2), (0.05, 0.01, 2), (0.08, 0.02, 3), (0.05, 0.01, 3), (0.04, 0.008, 3),
                  (0.03, 0.005, 3))

_NGSOLVE_SCRIPT = r'''
import json, sys, time
levels = json.loads(sys.argv[1])
try:
    from netgen.geom2d import SplineGeometry
    import ngsolve as ngs
except Exception as exc:
    print(json.dumps({"error": f"NGSolve does not import: {exc}"})); sys.exit(0)
from ngsolve import (BilinearForm, CoefficientFunction, GridFunction, InnerProduct, div, dx, grad,
                     y)
ngs.SetNumThreads(2)
U_MEAN, D, H, NU = 0.2, 0.1, 0.41, 1e-3
print(json.dumps({"version": ngs.__version__}), flush=True)
for maxh, hcyl, k in levels:
    with ngs.TaskManager():
        t0 = time.perf_counter()
        geo = SplineGeometry()
        geo.AddRectangle((0, 0), (2.2, H), bcs=("wall", "outlet", "wall", "inlet"))
        geo.AddCircle((0.2, 0.2), r=D / 2, leftdomain=0, rightdomain=1, bc="cyl", maxh=hcyl)
        mesh = ngs.Mesh(geo.GenerateMesh(maxh=maxh))
        mesh.Curve(k)
        X = ngs.VectorH1(mesh, order=k, dirichlet="wall|cyl|inlet") * ngs.H1(mesh, order=k - 1)
        (u, p), (v, q) = X.TnT()
        a = BilinearForm(X)
        a += (NU * InnerProduct(grad(u), grad(v)) + InnerProduct(grad(u) * u, v)
              - div(u) * q - div(v) * p) * dx
        gfu = GridFunction(X)
        gfu.components[0].Set(CoefficientFunction((1.5 * U_MEAN * 4 * y * (H - y) / H**2, 0)),
                              definedon=mesh.Boundaries("inlet"))
        ngs.solvers.Newton(a, gfu, maxit=20, maxerr=1e-11, inverse="umfpack", printing=False)
        w = GridFunction(X)
        w.components[0].Set(CoefficientFunction((1, 0)), definedon=mesh.Boundaries("cyl"))
        res = gfu.vec.CreateVector()
        a.Apply(gfu.vec, res)
        cd = -ngs.InnerProduct(res, w.vec) / (0.5 * U_MEAN**2 * D)
        wall = time.perf_counter() - t0
    print(json.dumps({"maxh": maxh, "h_cylinder": hcyl, "order": k, "triangles": mesh.ne,
                      "unknowns": X.ndof, "c_D": cd, "wall_s": wall}), flush=True)
'''


def _mesh(f: float):
    """The curved P2 mesh of our ladders at mesh factor f."""
    from streamer.geometry import StreamerGeometry, build_mesh

    return build_mesh(StreamerGeometry.schafer_turek(), interface_size=0.02 * f, biofilm_size=0.02 * f,
                      far_size=0.08 * f, wake_size=0.04 * f, order=2, wake_half_width=0.1)


def ours(factors=OUR_FACTORS) -> list[dict]:
    """Our ladder: one row per mesh factor f (c_D, its error, unknowns, wall time)."""
    from streamer.physics.flow import forces, solve_steady_ns

    rows = []
    for f in factors:
        t0 = time.perf_counter()
        m = _mesh(f)
        sol = solve_steady_ns(m, 1.0, 1e-3, inlet=("parabolic", 0.2), walls="no-slip",
                              no_slip_boundaries=("head_surface",))
        drag, _ = forces(sol, "head_surface")
        cd = drag / (0.5 * 0.2**2 * 0.1)
        rows.append({"f": f, "elements": "P2/P1, curved P2", "triangles": int(m.t.shape[1]),
                     "unknowns": int(sol.n_unknowns), "c_D": cd, "error": cd - CD_REF,
                     "wall_s": time.perf_counter() - t0})
    return rows


def ours_fsi(factors=OUR_FACTORS, tol: float = 1e-10) -> list[dict]:
    """Our ladder on the FSI step's machinery (rigid body, steady): one row per mesh factor f."""
    import numpy as np

    from streamer.physics.fsi import FluidModel, FSIProblem, InletProfile
    from streamer.solvers.newton import NewtonSolver

    rows = []
    for f in factors:
        t0 = time.perf_counter()
        m = _mesh(f)
        pr = FSIProblem(m, FluidModel(1.0, 1e-3), None, InletProfile("parabolic", 0.2), walls="no-slip",
                        body_boundaries=("head_surface",))
        pr.static = True
        x0 = pr.apply_dirichlet(np.zeros(pr.ndofs), None)
        x, rep = NewtonSolver(tol=tol, maxit=30).solve(
            lambda x, j: pr.residual_and_jacobian(x, None, None, jacobian=j), x0, pr.free, pr.step_norm)
        if not rep.converged:
            raise RuntimeError(f"bench_ngsolve: the FSI machinery's Newton failed at f = {f}: {rep.reason}")
        drag, _ = pr.forces(x)
        cd = drag / (0.5 * 0.2**2 * 0.1)
        rows.append({"f": f, "elements": "P2/P1, curved P2 (FSI machinery)", "triangles": int(m.t.shape[1]),
                     "unknowns": int(pr.free.size), "newton_iterations": rep.iterations,
                     "factorizations": rep.factorizations, "c_D": cd, "error": cd - CD_REF,
                     "wall_s": time.perf_counter() - t0})
    return rows


def ngsolve(python: str, levels=NGSOLVE_LEVELS) -> dict:
    """NGSolve's ladder, run by the interpreter ``python``: {"version", "rows"} or {"error"}."""
    try:
        proc = subprocess.run([python, "-c", _NGSOLVE_SCRIPT, json.dumps(levels)], capture_output=True,
                              text=True, timeout=1800)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return {"error": f"{python} could not run the NGSolve ladder: {exc}"}
    out = {"rows": []}
    for line in proc.stdout.splitlines():
        d = json.loads(line)
        if "error" in d or "version" in d:
            out.update(d)
        else:
            d["elements"] = f"P{d['order']}/P{d['order'] - 1}, curved P{d['order']}"
            d["error"] = d["c_D"] - CD_REF
            out["rows"].append(d)
    if proc.returncode != 0 and "error" not in out:
        out["error"] = proc.stderr.strip().splitlines()[-1] if proc.stderr.strip() else f"exit {proc.returncode}"
    return out


def _warm_up() -> None:
    """Load the direct solver's library once, so that no level pays for finding it."""
    import scipy.sparse as sp

    from streamer.linalg import factorize, pardiso_available

    if pardiso_available():
        factorize(sp.eye(10, format="csr"), "pardiso")


def fastest_within(rows: list[dict], tolerance: float) -> dict | None:
    """The row of least wall time whose |c_D − ref| ≤ ``tolerance`` (None if there is none)."""
    ok = [r for r in rows if abs(r["error"]) <= tolerance]
    return min(ok, key=lambda r: r["wall_s"]) if ok else None


def run(python: str = sys.executable, tolerance: float = 2e-4) -> dict:
    _warm_up()
    mine = ours()
    mine_fsi = ours_fsi()
    theirs = ngsolve(python)
    best = {"ours": fastest_within(mine, tolerance), "ours_fsi": fastest_within(mine_fsi, tolerance),
            "ngsolve": fastest_within(theirs.get("rows", []), tolerance)}

    def ratio(key):
        return best[key]["wall_s"] / best["ngsolve"]["wall_s"] if best[key] and best["ngsolve"] else None
    return {"case": "Schäfer–Turek 2D-1, Re = 20", "c_D_reference": CD_REF, "tolerance": tolerance,
            "ours": mine, "ours_fsi": mine_fsi, "ngsolve": theirs, "fastest_within_tolerance": best,
            "wall_time_ratio_ours_over_ngsolve": ratio("ours"),
            "wall_time_ratio_fsi_machinery_over_ngsolve": ratio("ours_fsi"),
            "machine": {"cpus": os.cpu_count(), "load_average_1min": os.getloadavg()[0]}}


def main(argv=None) -> None:
    from streamer.io import write_json

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ngsolve-python", default=sys.executable,
                    help="the Python that imports ngsolve (default: this one)")
    ap.add_argument("--tolerance", type=float, default=2e-4, help="|c_D - reference| to reach")
    ap.add_argument("--out", default="lessons/verification/generated/bench")
    a = ap.parse_args(argv)
    if not a.tolerance > 0:
        ap.error(f"--tolerance {a.tolerance!r}: must be positive")
    d = run(a.ngsolve_python, a.tolerance)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    write_json(out / "bench_ngsolve.json", d)
    f = d["fastest_within_tolerance"]
    say = lambda r: "none reaches it" if r is None else f"{r['wall_s']:.2f} s ({r['unknowns']} unknowns, {r['elements']})"  # noqa: E731
    print(f"|c_D - ref| <= {a.tolerance:g}: ours {say(f['ours'])}; ours, FSI machinery {say(f['ours_fsi'])}; "
          f"NGSolve {d['ngsolve'].get('error') or say(f['ngsolve'])}; ratios "
          f"{d['wall_time_ratio_ours_over_ngsolve']}, {d['wall_time_ratio_fsi_machinery_over_ngsolve']}")
    print(f"-> {out / 'bench_ngsolve.json'}")


if __name__ == "__main__":
    main()
