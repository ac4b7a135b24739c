"""`python -m verification`: every study listed with one line, and found by name."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from verification.__main__ import STAGES, main, studies

HERE = Path(__file__).resolve().parents[1] / "verification"


def test_list_shows_every_runnable_module_and_stage_once(capsys):
    assert main(["--list"]) == 0
    lines = capsys.readouterr().out.splitlines()
    names = [line.split()[0] for line in lines]
    assert names == sorted(names) and len(names) == len(set(names))
    runnable = {p.stem for p in HERE.glob("*.py") if not p.stem.startswith("_")
                and ("\ndef main(" in p.read_text() or '__name__ == "__main__"' in p.read_text())}
    assert set(names) == (runnable - {"stage1", "stage2", "stage3", "turek_hron", "stage4b"}) | set(STAGES)
    for line in lines:
        assert len(line.split(None, 1)) == 2, f"a study without a summary: {line!r}"


def test_library_modules_are_not_studies():
    for lib in ("tables", "convergence", "exact", "mms", "paper_values", "uncertainty"):
        assert lib not in studies()


def test_an_unknown_study_is_named_with_a_hint(capsys):
    assert main(["headlin"]) == 2
    assert "'headline'" in capsys.readouterr().err


def test_a_study_runs_by_name():
    out = subprocess.run([sys.executable, "-m", "verification", "headline", "--check"],
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr
