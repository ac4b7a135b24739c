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
