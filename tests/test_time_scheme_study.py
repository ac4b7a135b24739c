"""verification.time_scheme_study: its page from a study's JSON, and its refusals (the runs
themselves are the study, not tests)."""

from __future__ import annotations

import json

import pytest

from verification import time_scheme_study as ts


def _row(dt, f, A):
    return {"dt": dt, "how": "run", "frequency": f, "amplitude": A, "periodic": True,
            "newton_per_step": 6.0, "s_per_step": 0.3, "min_per_sim_s": 0.3 / dt / 60,
            "min_det_fluid": 0.8, "command": f"streamer run standard --set numerics.time.dt={dt}"}


def test_the_page_compares_each_run_with_the_finest_generalized_alpha_run(tmp_path):
    res = {"scene": "standard", "h": 4e-5, "end": 0.25, "levels": [4e-4, 2e-4, 1e-4], "series": [
        {"scheme": "bdf2", "rho_inf": None, "label": ts.label("bdf2", None), "bands": {}, "gci_table": "",
         "rows": [_row(4e-4, 180.0, 4e-6), _row(2e-4, 190.0, 57e-6)]},
        {"scheme": "generalized-alpha", "rho_inf": 0.5, "label": ts.label("generalized-alpha", 0.5),
         "bands": {}, "gci_table": "", "rows": [_row(4e-4, 190.0, 63e-6), _row(1e-4, 200.0, 64e-6)]}]}
    (tmp_path / "time_scheme.json").write_text(json.dumps(res))
    ts.render(tmp_path)
    md = (tmp_path / "time_scheme.md").read_text()
    assert (tmp_path / "time_scheme.png").stat().st_size > 0
    assert "| 190.00 | 57.00 | -5.00 % | -10.9 % |" in md
    assert "| generalized-α, ρ∞ = 0.5 | 0.0001 | " in md and "| 200.00 | 64.00 | +0.00 % | +0.0 % |" in md
    assert "streamer run standard --set numerics.time.dt=0.0004" in md


@pytest.mark.parametrize("args", [["--rho", "1.5"], ["--levels", "0.3", "--end", "0.25"],
                                  ["--levels=-1e-4"]])
def test_bad_arguments_are_refused(args, capsys):
    with pytest.raises(SystemExit) as e:
        ts.main(args)
    assert e.value.code == 2
    assert "not allowed" in capsys.readouterr().err


def test_the_damping_column_is_each_scheme_s_linear_theory():
    """ρ∞ = 0 damps like BDF2, ρ∞ = 1 (the midpoint rule) not at all, ρ∞ = 0.5 in between; BDF2's
    loss per period is 1 − |r|^N with its principal root r."""
    f, dt = 192.0, 2e-4
    bdf2 = ts.loss_per_period("bdf2", None, f, dt)
    assert abs(ts.loss_per_period("generalized-alpha", 0.0, f, dt) - bdf2) < 1e-12
    assert abs(ts.loss_per_period("generalized-alpha", 1.0, f, dt)) < 1e-12
    assert 0 < ts.loss_per_period("generalized-alpha", 0.5, f, dt) < 0.1 * bdf2
    w = 2 * 3.141592653589793 * f * dt  # BDF2: 1 − |r| ≈ (ωΔt)⁴/4 per step for small ωΔt
    assert abs(bdf2 - (1 - (1 - w**4 / 4) ** (1 / (f * dt)))) < 0.15 * bdf2


def test_the_bench_table_reads_the_benchmark_files(tmp_path):
    b = {"level": "quick", "unknowns": 34299, "time_scheme": "generalized-alpha", "rho_inf": 0.5,
         "dt_s": 4e-4, "steps": 10, "start": "checkpoint at t = 0.25 s of runs/x",
         "wall_s": {"per_step": 0.5, "factorization": 1.0, "back_solve": 2.0, "residual_assembly": 0.5,
                    "jacobian_assembly": 0.5},
         "counts": {"newton_iterations": 70, "factorizations": 12}, "minutes_per_simulated_second": 20.8}
    (tmp_path / "b.json").write_text(json.dumps(b))
    md = ts.bench_markdown([tmp_path / "b.json"])
    assert "| quick (34299) | GA ρ∞ = 0.5 | 0.0004 | 10 | 7.00 | 1.20 | 0.500 | 0.100 | 0.200 | 0.100 | 20.8 |" in md
    assert "`b.json`" in md and "checkpoint at t = 0.25 s of runs/x" in md
