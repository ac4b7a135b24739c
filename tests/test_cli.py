"""The command line: outputs, exit codes, no partial output on bad input."""

import json
import subprocess
import sys

import pytest

from streamer.cli import main


def test_run_writes_summary_and_fields(tmp_path):
    out = tmp_path / "slab"
    assert main(["run", "slab", "--out", str(out), "--quiet"]) == 0
    s = json.loads((out / "summary.json").read_text())
    for key in ("scene", "groups", "unknowns", "wall_time_s", "results", "components"):
        assert key in s
    assert s["results"]["surface_flux"] > 0
    assert s["results"]["surface_flux_units"] == "mol m^-2 s^-1"
    assert 0 < s["results"]["effectiveness"] < 1
    assert s["groups"]["Thiele2"] == pytest.approx(4.8)
    assert (out / "fields.vtu").exists() and (out / "profile.csv").exists()
    assert (out / "concentration_profile.png").exists()


def test_bad_input_exit_code_2_no_output(tmp_path, capsys):
    out = tmp_path / "never"
    code = main(["run", "slab", "--set", "materials.substrate.diffusivity=-1", "--out", str(out)])
    assert code == 2
    err = capsys.readouterr().err
    assert "materials.substrate.diffusivity" in err and "Traceback" not in err
    assert not out.exists()


def test_console_script_bad_scene_exit_2(tmp_path):
    p = subprocess.run([sys.executable, "-m", "streamer.cli", "run", str(tmp_path / "x.toml")],
                       capture_output=True, text=True)
    assert p.returncode == 2
    assert "does not exist" in p.stderr and "Traceback" not in p.stderr


def test_empty_scene_file_exit_2_no_output(tmp_path, capsys):
    scene, out = tmp_path / "empty.toml", tmp_path / "never"
    scene.write_text("")
    assert main(["run", str(scene), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "is empty" in err and "Traceback" not in err
    assert not out.exists()


@pytest.mark.parametrize("args,keys", [
    # the Schäfer–Turek scene with the paper's absolute wake size: ~6e7 triangles
    (["tests/scenes/schafer_turek_2d1.toml", "--set", "numerics.mesh.wake_size=2e-5"],
     ["numerics.mesh.wake_size = 2e-05", "numerics.mesh.wake_length"]),
    (["disk", "--set", "numerics.mesh.size=1e-7"], ["numerics.mesh.size = 1e-07"]),
])
def test_element_count_guard_exit_2_no_output(tmp_path, capsys, args, keys):
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    args = [str(root / a) if a.endswith(".toml") else a for a in args]
    out = tmp_path / "never"
    assert main(["run", *args, "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert "numerics.mesh.max_elements = 2000000" in err and "\n" not in err
    for k in keys:
        assert k in err, err
    assert not out.exists()


def test_post_solve_failure_keeps_the_solve(tmp_path, capsys, monkeypatch):
    """A diagnostic that fails after the solve: the fields and summary are written, exit 1."""
    from streamer.model import Model

    def broken(self, c, dcdt):
        raise ValueError("diagnostic exploded")

    monkeypatch.setattr(Model, "_transport_results", broken)
    out = tmp_path / "slab"
    assert main(["run", "slab", "--out", str(out), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "diagnostics: ValueError: diagnostic exploded" in err and "Traceback" not in err
    s = json.loads((out / "summary.json").read_text())
    assert s["failures"] == {"diagnostics": "ValueError: diagnostic exploded"}
    assert s["results"]["newton_iterations"] >= 1  # the solve's own record is kept
    assert (out / "fields.vtu").is_file() and (out / "profile.csv").is_file()


def test_set_override_changes_the_result(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    main(["run", "slab", "--out", str(a), "--quiet"])
    main(["run", "slab", "--out", str(b), "--quiet", "--set", "materials.substrate.uptake_rate=0.06"])
    fa = json.loads((a / "summary.json").read_text())["results"]["surface_flux"]
    fb = json.loads((b / "summary.json").read_text())["results"]["surface_flux"]
    assert fb > fa


def test_scenes_and_info(capsys):
    assert main(["scenes"]) == 0
    assert "slab" in capsys.readouterr().out
    assert main(["info", "disk"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["groups"]["Monod"] == pytest.approx(0.12)


def test_verify_unknown_stage_exit_2(capsys):
    assert main(["verify", "9", "--quiet"]) == 2


def test_vtu_of_a_curved_p2_mesh_has_only_corner_vertices(tmp_path):
    """A MeshTri2 stores its edge nodes in p; the VTU carries the corner vertices only."""
    import meshio

    out = tmp_path / "disk"
    assert main(["run", "disk", "--out", str(out), "--quiet"]) == 0
    m = meshio.read(out / "fields.vtu")
    tri = m.cells_dict["triangle"]
    assert tri.max() == len(m.points) - 1  # every point is a triangle corner
    assert len(m.point_data["concentration"]) == len(m.points)


def test_the_command_sets_the_thread_settings_unless_they_are_set():
    """``streamer`` sets OPENBLAS_NUM_THREADS=1 and KMP_BLOCKTIME=0 before numpy and MKL load (the
    two thread pools otherwise spin against each other on two cores); a value the user set wins."""
    import os
    import subprocess
    import sys

    probe = "import streamer.cli, os; print(os.environ['OPENBLAS_NUM_THREADS'], os.environ['KMP_BLOCKTIME'])"
    env = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_NUM_THREADS", "KMP_BLOCKTIME")}
    out = subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["1", "0"]
    out = subprocess.run([sys.executable, "-c", probe], env=env | {"OPENBLAS_NUM_THREADS": "2"},
                         capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["2", "0"]
