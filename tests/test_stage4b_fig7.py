"""Fig. 7 (verification.stage4b_fig7): the Re sweep's cases, fits and pipeline, on a tiny preset
(coarse meshes, milliseconds of motion) on a local dask cluster."""

import json

import numpy as np
import pytest

from verification import stage4b, stage4b_fig7
from verification.stage4b_fig7 import RE_FIT, power_law

TINY = {"fsi": {"numerics.mesh.interface_size": 6e-5, "numerics.mesh.biofilm_size": 6e-5,
                "numerics.mesh.wake_size": 1.2e-4, "numerics.mesh.far_size": 3e-4, "numerics.fsi.kick": 0.1},
        "transport": {"numerics.transport_mesh.interface_size": 4e-5, "numerics.transport_mesh.biofilm_size": 4e-5,
                      "numerics.transport_mesh.wake_size": 8e-5, "numerics.transport_mesh.far_size": 3e-4},
        "fsi_end": 0.007, "record_window": 0.006, "replay_end": 0.002}


def _row(record):
    from streamer.sweep import result_row

    return result_row(record)


def test_power_law_recovers_an_exact_exponent_over_the_interval():
    re = np.array([33.0, 50.0, 83.0, 100.0, 133.0, 150.0])
    sh = np.where(re >= 80, 3.0 * re**0.7, 5.0 * re**0.3)  # a different law below the interval
    fit = power_law(re, sh, RE_FIT)
    assert fit["exponent"] == pytest.approx(0.7, abs=1e-12) and fit["prefactor"] == pytest.approx(3.0)
    assert fit["points"] == 4 and fit["Re_from"] == 83.0
    assert np.isnan(power_law(re[:1], sh[:1])["exponent"])


def test_the_sweep_covers_the_papers_cases():
    cases = stage4b_fig7.cases("full")
    static = [c for c in cases if c.kind == "static"]
    moving = [c for c in cases if c.kind == "moving"]
    re = sorted(c.scenes()["run"].groups()["Re"] for c in static)
    assert re[0] == pytest.approx(33.3, abs=0.1) and re[-1] == pytest.approx(149.85, abs=0.1)
    assert len(static) == 8 and len(moving) == 16
    assert {c.meta["E"] for c in moving} == {4000.0, 1000.0}
    # the stage 4b streamer run is one of the quick sweep's cases (computed once)
    assert stage4b.streamer_case("quick").key in {c.key for c in stage4b_fig7.cases("quick")}


def test_fig7_pipeline_on_a_local_cluster(monkeypatch, tmp_path):
    monkeypatch.setitem(stage4b.PRESETS, "tiny", TINY)
    monkeypatch.setitem(stage4b_fig7.PRESETS, "tiny", {"streamer": "tiny", "static_u0": (0.3, 0.4),
                                                       "moving_u0": (0.4,)})
    # stage 4b's own streamer run first (as `streamer verify 4b` does): the sweep reuses it
    from streamer.sweep import run_case

    shared = run_case(stage4b.streamer_case("tiny"), str(tmp_path / "cases"))
    an = stage4b_fig7.run(tmp_path, "tiny", workers=2)
    reused = next(r for r in an["rows"] if r["key"] == shared["key"])
    assert reused["label"] == "E=4000 u0=0.4" and reused["Sh_mean"] == _row(shared)["Sh_mean"]
    assert (tmp_path / "fig7.png").exists() and (tmp_path / "fig7.md").exists()
    saved = json.loads((tmp_path / "fig7.json").read_text())
    status = {r["label"]: r["status"] for r in saved["rows"]}
    assert status == {"static u0=0.3": "done", "static u0=0.4": "done", "E=4000 u0=0.4": "done",
                      "E=1000 u0=0.4": "no sustained oscillation"}
    # the softer tail's free vibration is slower: 6 ms hold fewer than the two clear maxima of
    # the tip velocity a period needs, which the row says (the figure: hollow, at zero)
    soft = next(r for r in saved["rows"] if r["label"] == "E=1000 u0=0.4")
    assert "no periodic tip motion" in soft["error"] and an["curves"]["E1000"]["not_oscillating"] == [soft["Re"]]
    # more flow, more transfer
    assert an["fits"]["static"]["exponent"] > 0 and an["fits"]["static"]["points"] == 2
    # the moving runs' static start is the static case of the same velocity, computed apart
    assert an["static_start_agreement"] <= 1e-8
    assert np.isfinite(an["curves"]["E4000"]["Sh"][0]) and an["curves"]["E1000"]["Sh"] == []
    assert "| moving, E = 1000 Pa, Re 80–150 |" in an["markdown"] and "0.74" in an["markdown"]
    # a rerun reads every case back (no cluster needed): the same analysis
    again = stage4b_fig7.run(tmp_path, "tiny", workers=2)
    assert again["curves"] == an["curves"]
