"""Stage 4b study (verification.stage4b): the whole pipeline — FSI with a recording, the replayed
transport, the paper's figures and numbers — on a tiny preset (coarse meshes, milliseconds)."""

import json
from pathlib import Path

import pytest

from verification import stage4b


@pytest.fixture
def tiny(monkeypatch):
    p = {"fsi": {"numerics.mesh.interface_size": 6e-5, "numerics.mesh.biofilm_size": 6e-5,
                 "numerics.mesh.wake_size": 1.2e-4, "numerics.mesh.far_size": 3e-4,
                 "numerics.fsi.kick": 0.1},
         "transport": {"numerics.transport_mesh.interface_size": 4e-5,
                       "numerics.transport_mesh.biofilm_size": 4e-5,
                       "numerics.transport_mesh.wake_size": 8e-5, "numerics.transport_mesh.far_size": 3e-4},
         "fsi_end": 0.009, "record_window": 0.009, "replay_end": 0.005}
    monkeypatch.setitem(stage4b.PRESETS, "quick", p)
    # the MMS part is tested in test_ale_transport; keep this test to the streamer pipeline
    monkeypatch.setattr(stage4b, "_mms", lambda: ([], 0.0, 0.0))
    return p


def test_stage4b_pipeline_writes_figures_and_the_paper_table(tiny, tmp_path):
    text = stage4b.run(tmp_path, quick=True, quiet=True)
    for f in ("fig2.png", "fig3.png", "fig4.png", "fig5.png", "fig6.png", "numbers.json", "stage4b.json"):
        assert (tmp_path / f).exists(), f
    nb = json.loads((tmp_path / "numbers.json").read_text())
    assert nb["Sh_mean_0"] > 0 and nb["Sh_mean"]["max"] > 0
    assert "| Sh̄₀ (static) |" in text and "25.7" in text and "not periodic yet" in text
    runs = json.loads((tmp_path / "stage4b.json").read_text())["runs"]
    rows = (Path(runs["replay_dir"]) / "series.csv").read_text().splitlines()
    assert len(rows) > 20
