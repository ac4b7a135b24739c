"""verification.bench_ngsolve: the comparison's bookkeeping (NGSolve itself is not installed here)."""

import sys

from verification.bench_ngsolve import fastest_within, ngsolve


def test_fastest_within_tolerance_takes_the_cheapest_accurate_level():
    rows = [{"error": 1e-3, "wall_s": 0.5}, {"error": -1e-4, "wall_s": 2.0}, {"error": 5e-5, "wall_s": 3.0}]
    assert fastest_within(rows, 2e-4) == rows[1]
    assert fastest_within(rows, 1e-5) is None


def test_a_python_without_ngsolve_is_reported_not_raised(tmp_path):
    # an interpreter that cannot import ngsolve (an empty site: -I isolates it from user paths)
    fake = tmp_path / "python"
    fake.write_text(f"#!/bin/sh\nexec {sys.executable} -I -S \"$@\"\n")
    fake.chmod(0o755)
    out = ngsolve(str(fake), levels=((0.08, 0.02, 2),))
    assert "error" in out and "NGSolve" in out["error"] and out["rows"] == []
    assert ngsolve(str(tmp_path / "missing"))["error"]
