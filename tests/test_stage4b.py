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
    text = stage4b.run(tmp_path, quick=True, quiet=True, figures=set(stage4b.FIGURES[:5]))
    for f in ("fig2.png", "fig3.png", "fig4.png", "fig5.png", "fig6.png", "numbers.json", "stage4b.json"):
        assert (tmp_path / f).exists(), f
    nb = json.loads((tmp_path / "numbers.json").read_text())
    assert nb["Sh_mean_0"] > 0 and nb["Sh_mean"]["max"] > 0
    assert "figures fig2, fig3, fig4, fig5, fig6 only" in text and "Fig. 7" not in text
    assert "| Sh̄₀ (static) |" in text and "25.7" in text and "not periodic yet" in text
    runs = json.loads((tmp_path / "stage4b.json").read_text())["runs"]
    rows = (Path(runs["replay_dir"]) / "series.csv").read_text().splitlines()
    assert len(rows) > 20


def test_only_selects_stages_and_figures():
    from streamer.scene import SceneError
    from verification.studies import available_stages, parse_only

    assert parse_only(None) == (available_stages(), None)
    assert parse_only("fig3, fig7") == (["4b"], {"fig3", "fig7"})
    assert parse_only("1,fig5") == (["1", "4b"], {"fig5"})
    assert parse_only("4b,fig5") == (["4b"], None)  # the whole stage includes its figures
    assert parse_only("2") == (["2"], None)
    for bad in ("fig8", "", " , ", "stage1"):
        with pytest.raises(SceneError, match="--only"):
            parse_only(bad)


def test_reproduce_with_a_bad_only_exits_2_and_writes_nothing(tmp_path, capsys):
    from streamer.cli import main

    assert main(["reproduce", "--only", "fig9", "--out", str(tmp_path / "r"), "--quiet"]) == 2
    assert "fig7" in capsys.readouterr().err and not (tmp_path / "r").exists()
    assert main(["reproduce", "--workers", "0", "--out", str(tmp_path / "r"), "--quiet"]) == 2
    assert not (tmp_path / "r").exists()


def test_the_quick_report_says_what_it_is_before_its_numbers(tmp_path):
    from verification.studies import QUICK_PREFACE, reproduce

    text = reproduce(tmp_path / "r", preset="quick", quiet=True, only="1")
    head, _, rest = text.partition(QUICK_PREFACE)
    assert rest and "## Stage 1" in rest and "## Stage" not in head
    assert "wall time in this run" in rest
