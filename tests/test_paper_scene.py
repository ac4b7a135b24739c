"""`streamer run paper`: the paper's standard case with its Sherwood numbers in one command — the
FSI with its recording, then the replayed transport, in one output folder (tiny meshes here)."""

from __future__ import annotations

import json

import pytest

from streamer.cli import main
from streamer.runner import chain_scenes, is_chained_replay
from streamer.scene import SceneError, load_scene

#: the paper scene on coarse meshes for a few milliseconds (as tests/test_stage4b.py's tiny preset)
TINY = ["numerics.mesh.interface_size=6e-5", "numerics.mesh.biofilm_size=6e-5",
        "numerics.mesh.wake_size=1.2e-4", "numerics.mesh.far_size=3e-4", "numerics.fsi.kick=0.1",
        "numerics.transport_mesh.interface_size=4e-5", "numerics.transport_mesh.biofilm_size=4e-5",
        "numerics.transport_mesh.wake_size=8e-5", "numerics.transport_mesh.far_size=3e-4",
        "numerics.replay.fsi_end=0.009", "numerics.replay.record_window=0.009",
        "numerics.time.end=0.005"]


def test_the_paper_scene_is_the_standard_case_with_its_transport():
    paper, standard = load_scene("paper"), load_scene("standard")
    assert is_chained_replay(paper) and not is_chained_replay(standard)
    for part in ("geometry", "materials", "boundaries"):
        assert paper.to_dict()[part] == standard.to_dict()[part], part
    parts = chain_scenes(paper, "OUT")
    assert parts["fsi"].physics.transport == "off" and parts["fsi"].numerics.t_end == 0.5
    assert parts["fsi"].numerics.replay["record_window"] == 0.03
    assert parts["replay"].numerics.replay["source"].endswith("fsi")
    assert parts["replay"].numerics.t_end == 1.0


@pytest.mark.parametrize("sets, match", [
    (["numerics.replay.fsi_end=0.0"], "fsi_end > 0"),
    (["numerics.replay.record_window=0.0"], "record_window"),
    (["numerics.replay.record_window=0.6"], "record_window <= fsi_end"),
    (["physics.transport='coupled'"], "fsi_end"),
])
def test_a_chain_without_what_it_needs_is_refused(sets, match):
    with pytest.raises(SceneError, match=match):
        load_scene("paper", sets)


def test_resume_points_to_rerunning_the_same_command(tmp_path, capsys):
    assert main(["run", "paper", "--resume", str(tmp_path), "--quiet"]) == 2
    assert "--out" in capsys.readouterr().err


def test_one_command_gives_the_moving_sherwood_numbers_and_reuses_finished_parts(tmp_path):
    out = tmp_path / "paper"
    argv = ["run", "paper", "--quiet", "--out", str(out)] + [a for s in TINY for a in ("--set", s)]
    assert main(argv) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["chain"] == {"fsi": str(out / "fsi"), "replay": str(out / "replay")}
    assert (out / "fsi" / "cycle.npz").exists()
    assert summary["results"]["Sh_mean"]["mean"] > 0 and "tip_uy" in summary["fsi_results"]
    rows = (out / "replay" / "series.csv").read_text().splitlines()
    assert "Sh_mean" in rows[0] and len(rows) > 5
    stamp = (out / "replay" / "series.csv").stat().st_mtime_ns
    assert main(argv) == 0  # both parts finished: read back, nothing rerun
    assert (out / "replay" / "series.csv").stat().st_mtime_ns == stamp
    assert json.loads((out / "summary.json").read_text())["results"] == summary["results"]
