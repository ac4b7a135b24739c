"""verification.stage4b_figures.numbers on a synthetic run: the last period's mean."""

import numpy as np
import pytest

from verification.stage4b_figures import numbers


def test_the_last_period_mean_counts_each_phase_once(tmp_path):
    """Sh̄ = 30 + 2 cos(2π f t) sampled at 26 phases per tip period: the mean over one period of
    samples is 30 to round-off (the rectangle rule is exact for a sampled periodic signal),
    which a window closed at both ends (27 samples) misses by 2/27."""
    f, n, periods = 190.0, 26, 8
    t = np.arange(periods * n + 1) / (n * f)
    sh = 30.0 + 2.0 * np.cos(2 * np.pi * f * t)
    cols = {"t": t, "Sh_mean": sh, "Sh_tail": sh / 3, "Sh_head": sh * 4,
            "tip_uy": 5e-5 * np.sin(2 * np.pi * f * t), "tip_vy": 5e-5 * 2 * np.pi * f * np.cos(2 * np.pi * f * t)}
    lines = [",".join(cols)] + [",".join(repr(float(cols[k][i])) for k in cols) for i in range(t.size)]
    (tmp_path / "series.csv").write_text("\n".join(lines) + "\n")
    out = numbers(tmp_path)
    assert out["tip"]["frequency"] == pytest.approx(f, rel=1e-3)
    assert out["Sh_mean"]["last_period_mean"] == pytest.approx(30.0, abs=1e-9)
    assert out["Sh_tail"]["last_period_mean"] == pytest.approx(10.0, abs=1e-9)
    assert out["window_s"][1] - out["window_s"][0] == pytest.approx((n - 1) / (n * f), rel=1e-9)


def test_the_quasi_steady_time_and_the_overshoot_of_a_synthetic_rise(tmp_path):
    """Sh̄ rising from 30 as 30 + 3(1 − e^(−t/τ)) under the tip frequency's oscillation: the
    quasi-steady row is :func:`streamer.signals.settling_time` at 10 % (τ ln 10 to the window's
    end correction, within a step); of a rise with no overshoot the largest period mean lies at
    the end."""
    from verification.stage4b_figures import paper_table

    f, n, tau, end = 190.0, 26, 0.02, 0.2
    t = np.arange(int(round(end * n * f)) + 1) / (n * f)
    sh = 30.0 + 3.0 * (1 - np.exp(-t / tau)) + 0.5 * np.sin(2 * np.pi * f * t)
    cols = {"t": t, "Sh_mean": sh, "Sh_tail": sh / 3, "Sh_head": sh * 4,
            "tip_uy": 5e-5 * np.sin(2 * np.pi * f * t), "tip_vy": 5e-5 * 2 * np.pi * f * np.cos(2 * np.pi * f * t)}
    lines = [",".join(cols)] + [",".join(repr(float(cols[k][i])) for k in cols) for i in range(t.size)]
    (tmp_path / "series.csv").write_text("\n".join(lines) + "\n")
    out = numbers(tmp_path)
    # within 10 % of the rise: e^(−t/τ) k ≈ 0.1 (k = (2τ/T) sinh(T/2τ) ≈ 1 + 1e-4; the end's own
    # e^(−10) is negligible)
    assert out["settling_s"]["Sh_mean"] == pytest.approx(tau * np.log(10.0), abs=1.0 / (n * f))
    assert out["settling_s"]["Sh_tail"] == pytest.approx(out["settling_s"]["Sh_mean"], rel=1e-9)
    assert out["period_mean_peak"]["Sh_mean"]["t"] > end - 1.0 / f
    assert "quasi-steady" in paper_table(out) and "0.05 s" in paper_table(out)
