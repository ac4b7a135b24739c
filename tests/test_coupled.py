"""Stage 4b: the substrate on the moving streamer (streamer.coupled_model), on coarse meshes."""

import csv
import json

import numpy as np
import pytest

from streamer.cli import main
from streamer.model import build_model
from streamer.scene import SceneError, load_scene

#: coarse FSI and transport meshes (minutes would go into resolving them; these test the wiring)
COARSE = ["numerics.mesh.interface_size=6e-5", "numerics.mesh.biofilm_size=6e-5",
          "numerics.mesh.wake_size=1.2e-4", "numerics.mesh.far_size=3e-4",
          "numerics.transport_mesh.interface_size=4e-5", "numerics.transport_mesh.biofilm_size=4e-5",
          "numerics.transport_mesh.wake_size=8e-5", "numerics.transport_mesh.far_size=3e-4",
          "physics.transport=coupled", "numerics.time.dt=2e-4"]


@pytest.mark.parametrize("radius", [0.0, 5e-4])
def test_uniform_field_stays_uniform_under_the_streamers_motion(radius):
    """No uptake: the static field is c ≡ c0, and it must stay c0 to round-off while the kicked
    tail moves the mesh (the geometric conservation law for constants, on the real motion;
    with SUPG and the lagged shock-capturing term) — also when the FSI mesh is held fixed
    beyond ``numerics.fsi.mesh_motion_radius``."""
    sc = load_scene("standard", COARSE + ["physics.reaction=none", "numerics.time.end=8e-4",
                                          "numerics.fsi.kick=0.1", "numerics.shock_capturing=true",
                                          f"numerics.fsi.mesh_motion_radius={radius}"])
    m = build_model(sc)
    state = m.initial_state()
    c0 = sc.materials.inlet_concentration
    moved = 0.0
    for state in m.steps(state):
        c, d = m.transport.split(state.aux["transport"].x)
        moved = max(moved, float(np.abs(d).max()))
        assert np.abs(c - c0).max() <= 1e-12 * c0
    assert moved > 1e-7  # the mesh did move (tip velocity 0.1 m/s for 0.8 ms)


def test_the_static_start_does_not_see_the_kick():
    """Sh̄₀ is the static streamer's, whatever seed starts the tail (a bug once solved the static
    field in the steady flow minus the seed, which left −kick on the tail's fixed nodes)."""
    sh0 = []
    for kick in (0.0, 0.1):
        m = build_model(load_scene("standard", COARSE + ["numerics.time.end=8e-4",
                                                         f"numerics.fsi.kick={kick}"]))
        state = m.initial_state()
        sh0.append(m._transport_row(state)["Sh_mean"])
        np.testing.assert_array_equal(m.static_x, m.steady_rigid_flow())
    assert sh0[1] == pytest.approx(sh0[0], rel=1e-10)


def test_coupled_run_records_sherwood_and_resumes_exactly(tmp_path):
    common = ["--quiet"] + [a for kv in COARSE for a in ("--set", kv)]
    straight, part = tmp_path / "straight", tmp_path / "part"
    assert main(["run", "standard", "--out", str(straight), "--set", "numerics.time.end=8e-4"] + common) == 0
    assert main(["run", "standard", "--out", str(part), "--set", "numerics.time.end=4e-4"] + common) == 0
    assert main(["run", "standard", "--resume", str(part), "--set", "numerics.time.end=8e-4"] + common) == 0
    rows = [list(csv.DictReader(open(f / "series.csv"))) for f in (straight, part)]
    assert len(rows[0]) == len(rows[1]) == 5
    for key in ("Sh_mean", "Sh_tail", "tip_uy"):
        x = np.array([float(r[key]) for r in rows[0]])
        y = np.array([float(r[key]) for r in rows[1]])
        assert np.all(np.isfinite(x))
        assert np.abs(x - y).max() <= 1e-7 * np.abs(x).max(), key
    # local Sh(s, t) on the surface, every step, kept across the resume
    surf = [np.load(f / "surface.npz") for f in (straight, part)]
    np.testing.assert_allclose(surf[0]["t"], [float(r["t"]) for r in rows[0]], rtol=1e-12)
    np.testing.assert_allclose(surf[1]["t"], surf[0]["t"], rtol=1e-12)
    assert surf[0]["Sh"].shape == (5, surf[0]["s"].size) and np.all(np.diff(np.sort(surf[0]["s"])) >= 0)
    np.testing.assert_allclose(surf[1]["Sh"], surf[0]["Sh"], rtol=1e-5)
    s = json.loads((straight / "summary.json").read_text())
    r = s["results"]
    assert "transport:ale" in s["components"] and s["unknowns"]["concentration"] > 0
    # inlet − outlet − uptake − dS/dt is, by the divergence theorem, −∫ c ∇·b (the part the
    # convective form does not conserve, from the interpolated velocity and the compressible
    # tail): the two sides are computed independently and must agree at every step
    for row in rows[0][:1] + rows[0][2:]:
        bal, div = float(row["balance_relative"]), float(row["balance_divergence_relative"])
        assert abs(bal - div) <= 0.02 * max(abs(div), 1.0), row["t"]
    assert r["Sh_mean_0"] == pytest.approx(float(rows[0][0]["Sh_mean"]))


def test_shock_capturing_steps_converge_on_the_moving_mesh():
    """The lagged crosswind term: every step converges (Newton on the uptake only), and the term
    is active (it changes Sh̄ from the SUPG-only run on the same mesh)."""
    base = COARSE + ["numerics.time.end=6e-4"]
    sh = {}
    for sc_on in (True, False):
        m = build_model(load_scene("standard", base + [f"numerics.shock_capturing={str(sc_on).lower()}"]))
        state = m.initial_state()
        rows = [m.sample(s) for s in m.steps(state)]
        assert len(rows) == 3 and all(np.isfinite(r["Sh_mean"]) for r in rows)
        sh[sc_on] = rows[-1]["Sh_mean"]
        assert (m.transport.shock_capturing and "transport:shock-capturing" in m.components) == sc_on
    assert abs(sh[True] / sh[False] - 1) > 1e-3


@pytest.mark.parametrize("override, key", [
    (["physics.flow=steady", "physics.structure=rigid"], "physics.transport"),
    (["numerics.transport_mesh.interface_size=2e-4"], "numerics.transport_mesh.interface_size"),
    (["numerics.transport_mesh.far_size=1e-3"], "numerics.transport_mesh.far_size"),
])
def test_bad_coupled_scenes_are_refused(override, key):
    with pytest.raises(SceneError, match=key.replace(".", r"\.")):
        load_scene("standard", ["physics.transport=coupled"] + override)
