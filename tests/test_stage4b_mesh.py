"""The stage 4b transport-mesh study (verification.stage4b_mesh) on very coarse meshes."""

import math

import numpy as np
import skfem
from skfem.element import ElementTriP2

from streamer.channel import channel_mesh
from streamer.coupled_model import transport_mesh
from streamer.physics.ale_transport import probe_matrix
from streamer.scene import load_scene
from verification import stage4b_mesh as tm

#: a coarse FSI mesh (80 µm on Γ) and a coarse transport level (60 µm on Γ)
FSI_H = 8e-5
LEVEL = 12.0


def _case(f):
    return {"name": f"t-f{f:g}", "kind": "coupled", "f": f, "fsi_h": FSI_H, "h": 5e-6 * f,
            "overrides": tm.fsi_overrides(FSI_H) + tm.transport_overrides(f)}


def test_chunked_probe_is_the_probe_matrix():
    """The workaround only batches the points: the same interpolation, row for row."""
    sc = load_scene("standard", ["physics.transport=coupled"] + _case(LEVEL)["overrides"])
    fb = skfem.Basis(channel_mesh(sc), ElementTriP2())
    pts = transport_mesh(sc).doflocs
    u = np.random.default_rng(1).standard_normal(fb.N)
    a, b = probe_matrix(fb, pts) @ u, tm.chunked_probe_matrix(fb, pts, size=500) @ u
    # the same local basis functions at the same points: equal to round-off (a point on an edge
    # shared by two elements may be evaluated in either, the P2 field being continuous there)
    assert np.abs(a - b).max() <= 1e-10 * np.abs(u).max()


def test_study_case_is_finite_and_the_balance_is_the_divergence_term():
    r = tm.run_coupled(_case(LEVEL))
    for q in tm.QUANTITIES + ("balance_relative", "balance_divergence_relative"):
        assert math.isfinite(r[q]) and (q.startswith("balance") or r[q] > 0), q
    assert r["coincident_nodes"] < 1.0  # another mesh than the FSI's: the probe interpolates
    # inlet − outlet − uptake = −∫ c ∇·b by the divergence theorem (steady, no solver residual
    # beyond the Newton tolerance): the two sides are computed independently
    assert abs(r["balance_relative"] - r["balance_divergence_relative"]) <= \
        0.02 * max(abs(r["balance_divergence_relative"]), 1.0)
    # the study's split −c₀∫∇·b − ∫(c − c₀)∇·b, by its own code from the velocity the model kept,
    # sums to the model's −∫ c ∇·b (a wrong velocity or concentration would not)
    split = r["flow_rate_part_relative"] + r["local_part_relative"]
    assert abs(split - r["balance_divergence_relative"]) <= 1e-6 * max(abs(split), 1e-3)
