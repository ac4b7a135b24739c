"""verification.stage4b_compare on synthetic transport runs (the refinement tests' replay folders)."""

import csv
import json

import pytest
from test_stage4b_refinement import A_STAR, S_STAR, SH0, _level

from verification import stage4b_compare as cmp


def _rigid(path, src):
    """A rigid coupled run: the moving one's series without a tip displacement, Sh at its static value."""
    path.mkdir()
    with open(src / "series.csv") as fh:
        rows = list(csv.DictReader(fh))
    keep = [k for k in rows[0] if k != "tip_uy"]
    with open(path / "series.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=keep, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({**r, "Sh_mean": SH0, "tip_vy": 0.0})
    s = json.loads((src / "summary.json").read_text())
    s["scene"]["physics"] = {"transport": "coupled", "structure": "rigid"}
    (path / "summary.json").write_text(json.dumps(s))
    return path


def test_runs_are_compared_with_their_labels_and_a_rigid_run_has_no_tip(tmp_path):
    moving, _, e = _level(tmp_path / "m", 28)
    s = json.loads((moving / "summary.json").read_text())
    s["scene"]["materials"] = {"biofilm": {"youngs_modulus": 4000.0}}
    (moving / "summary.json").write_text(json.dumps(s))
    rigid = _rigid(tmp_path / "r", moving)
    res = cmp.compare([(None, rigid), (None, moving), ("mine", moving)])
    r, m, mine = res["runs"]
    assert (r["label"], m["label"], mine["label"]) == ("rigid", "E = 4000 Pa", "mine")
    assert r["tip_amplitude"] == 0.0 and r["tip_frequency"] is None and r["enh_mean"] == pytest.approx(0.0)
    assert m["tip_amplitude"] == pytest.approx(e["A"], rel=1e-9) and m["tip_frequency"] == pytest.approx(e["f"])
    assert m["enh_mean"] == pytest.approx(100 * (e["Sh"] / SH0 - 1), abs=1e-6)
    text = cmp.markdown(res, "python -m verification.stage4b_compare r m")
    assert "| rigid | coupled |" in text and "| E = 4000 Pa | replay |" in text
    assert A_STAR > 0 and S_STAR > 0


def test_runs_on_other_meshes_or_without_transport_are_refused(tmp_path, capsys):
    a, _, _ = _level(tmp_path / "a", 28)
    b, _, _ = _level(tmp_path / "b", 28, h=4e-5)  # carries meshes, a does not
    out = tmp_path / "out"
    with pytest.raises(SystemExit) as exc:
        cmp.main([str(a), str(b), "--out", str(out)])
    assert exc.value.code == 2 and "their meshes differ" in capsys.readouterr().err
    s = json.loads((a / "summary.json").read_text())
    s["scene"]["physics"]["transport"] = "off"
    (a / "summary.json").write_text(json.dumps(s))
    with pytest.raises(SystemExit) as exc:
        cmp.main([str(a), "--out", str(out)])
    assert exc.value.code == 2 and "physics.transport = 'off'" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        cmp.main([str(tmp_path / "none"), "--out", str(out)])
    assert exc.value.code == 2 and "has no summary.json" in capsys.readouterr().err
    assert not out.exists()
    assert cmp.main([str(b), "--out", str(out), "--allow-other-meshes"]) == 0
    assert {p.name for p in out.iterdir()} == {"compare.json", "compare.md", "compare.png"}
