"""The static streamer's steady transport with shock capturing: similarity under a change of
length scale, and a run that does not reach the requested limiter says so.

Similarity: the static scene scaled by λ in every length (channel, head, tail, mesh sizes and
the mesh itself), with u0/λ and the uptake rate k/λ², has the same Re, Pe, Sc, Thiele and Monod
numbers, so the same discrete equation up to the scaling of its coefficients: Sh̄ must agree to
the solver's tolerance, here asserted to 10⁻⁶ relative (Newton stops at ‖F‖ ≤ 10⁻¹¹ ‖F₀‖; an
absolute tolerance or floor in m, s or mol m⁻³ anywhere in the flow, SUPG or crosswind terms
would break this at λ = 0.1 or 10). The mesh is made once by gmsh (at λ = 1) and its
coordinates scaled: gmsh itself is not scale-invariant (the same scaled sizes give 6261 –
6329 triangles at λ = 0.1 … 10 on this mesh), which is not what this test is about.
"""

from __future__ import annotations

import dataclasses
import json
import math
import tomllib
from importlib import resources

import numpy as np
import pytest

from streamer.channel import ChannelModel, build_channel_model
from streamer.io import write_run
from streamer.scene import scene_from_dict

#: a coarse static mesh (seconds per solve): 20 µm on Γ, 25 µm in the biofilm
COARSE = {"interface_size": 2.0e-5, "biofilm_size": 2.5e-5, "wake_size": 6.0e-5, "far_size": 3.0e-4,
          "wake_length": 1.5e-3}
LAMBDAS = (0.1, 10.0, 0.37, 3.3)


def scaled_static(lam: float):
    """The static scene with every length ×λ, u0/λ and k/λ² (coarse mesh sizes ×λ)."""
    d = tomllib.loads(resources.files("streamer.scenes").joinpath("static.toml").read_text())
    g = d["geometry"]
    g["channel"] = {k: v * lam for k, v in g["channel"].items()}
    g["head"] = {"center": [v * lam for v in g["head"]["center"]], "diameter": g["head"]["diameter"] * lam}
    for k in ("length", "tip_radius", "root_width"):
        g["tail"][k] *= lam
    d["boundaries"]["inlet"]["velocity"] /= lam
    d["materials"]["substrate"]["uptake_rate"] /= lam**2
    d["numerics"]["mesh"] = {k: v * lam for k, v in COARSE.items()}
    return scene_from_dict(d)


@pytest.fixture(scope="module")
def reference():
    """The λ = 1 model (gmsh mesh) and its run."""
    model = build_channel_model(scaled_static(1.0))
    return model, model.run()


def _run_scaled(base_mesh, lam: float):
    mesh = dataclasses.replace(base_mesh, doflocs=base_mesh.doflocs * lam)
    return ChannelModel(scene=scaled_static(lam), mesh=mesh, components=[]).run()


def test_reference_solves_the_requested_equation(reference):
    _, out = reference
    info = out.results["shock_capturing"]
    assert info["converged"] and info["solved_ramp"] == info["requested_ramp"] == 0.0
    assert info["stages"][0]["converged"] and info["stages"][0]["iterations"] > 4  # see below
    assert "shock_capturing" not in out.failures


@pytest.mark.parametrize("lam", LAMBDAS)
def test_similarity_of_the_static_sherwood_number(reference, lam):
    model, ref = reference
    sc = scaled_static(lam)
    for k in ("Re", "Pe", "Sc", "Thiele2", "Monod"):
        assert math.isclose(sc.groups()[k], model.scene.groups()[k], rel_tol=1e-12), k
    out = _run_scaled(model.mesh, lam)
    info = out.results["shock_capturing"]
    assert info["converged"] and info["solved_ramp"] == 0.0
    assert abs(out.results["Sh_mean"] - ref.results["Sh_mean"]) <= 1e-6 * ref.results["Sh_mean"]


def test_unreached_limiter_is_flagged_in_the_summary(reference, tmp_path):
    """Forced non-convergence (4 Newton iterations per stage, where the requested ramp needs
    more — test_reference_solves_the_requested_equation checks how many): the continuation
    stops at a smoother ramp; the run says which equation it solved, in results.shock_capturing
    and as a failure (the CLI then exits with an error)."""
    model, _ = reference
    m = ChannelModel(scene=model.scene, mesh=model.mesh, components=[], dc_maxit=4)
    out = m.run()
    info = out.results["shock_capturing"]
    assert not info["converged"]
    assert info["requested_ramp"] == 0.0 and info["solved_ramp"] > 0.0
    assert m.transport.dc_ramp == info["solved_ramp"]  # the problem holds the equation solved
    assert "shock_capturing" in out.failures
    write_run(out, tmp_path)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["results"]["shock_capturing"]["solved_ramp"] == info["solved_ramp"]
    assert summary["results"]["shock_capturing"]["converged"] is False
    assert "shock_capturing" in summary["failures"]
    assert np.isfinite(summary["results"]["Sh_mean"])
