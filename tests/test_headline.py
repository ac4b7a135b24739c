"""The headline numbers are written once (verification.headline) and every page includes them."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from verification import headline

ROOT = Path(__file__).resolve().parents[1]
INCLUDE = '--8<-- "generated/results.md"'


def test_results_table_and_readme_are_up_to_date(capsys):
    assert headline.main(["--check"]) == 0, capsys.readouterr().out


@pytest.mark.parametrize("page", ["index.md", "reproduction.md", "lesson6.md"])
def test_pages_that_quote_the_headline_include_the_one_file(page):
    assert INCLUDE in (ROOT / "lessons" / page).read_text(encoding="utf-8")


def test_readme_holds_the_generated_table_between_its_markers():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    table = headline.RESULTS_MD.read_text(encoding="utf-8")
    inside = readme.split(headline.BEGIN, 1)[1].split(headline.END, 1)[0]
    assert inside.strip() == table.strip()


def test_the_table_follows_its_sources(tmp_path, monkeypatch):
    """A changed study output changes the table: the numbers are read, not typed in."""
    src = tmp_path / "generated"
    shutil.copytree(headline.GENERATED, src, ignore=shutil.ignore_patterns("*.png", "cases"))
    path = src / "stage4b_full_fast" / "numbers.json"
    numbers = json.loads(path.read_text(encoding="utf-8"))
    numbers["Sh_mean_0"] = 12.3456
    path.write_text(json.dumps(numbers), encoding="utf-8")
    monkeypatch.setattr(headline, "GENERATED", src)
    md = headline.markdown(headline.groups())
    assert "| Sh̄₀, the static start | 12.35 |" in md


def test_every_group_names_its_preset_mesh_and_command():
    for g in headline.groups():
        assert g.where and g.command and g.rows, g.title
        assert "`" in g.command, f"{g.title}: the command is not spelled out"


def test_a_missing_source_is_named(tmp_path, monkeypatch):
    monkeypatch.setattr(headline, "GENERATED", tmp_path)
    with pytest.raises(FileNotFoundError, match="mesh_study.json"):
        headline.groups()
