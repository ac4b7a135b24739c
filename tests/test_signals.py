"""Mean, amplitude and frequency of periodic signals (Turek–Hron's definitions)."""

import numpy as np
import pytest

from streamer.signals import envelope, growth_rate, onset_time, periodic_stats


def test_sine_limit_cycle():
    t = np.linspace(0.0, 10.0, 4001)
    y = 0.3 + 2.0 * np.sin(2 * np.pi * 1.37 * t + 0.4)
    st = periodic_stats(t, y)
    assert st["periodic"]
    # sampled at 2.5 ms: the discrete extremes lie within (π f Δt)²/2 ≈ 6e-5 of the true ones
    assert abs(st["mean"] - 0.3) < 2e-4 and abs(st["amplitude"] - 2.0) < 2e-4
    assert abs(st["frequency"] / 1.37 - 1) < 1e-4  # parabolic peak interpolation


def test_drag_like_double_frequency():
    """A squared sine (drag-like) has twice the frequency of the sine (lift-like)."""
    t = np.linspace(0.0, 5.0, 5001)
    st = periodic_stats(t, 5.0 + np.sin(2 * np.pi * 2.0 * t) ** 2)
    assert abs(st["frequency"] - 4.0) < 1e-3 and abs(st["mean"] - 5.5) < 1e-4


def test_alternating_crests_repeat_every_two_and_count_per_crest():
    """FSI3's drag: its period is the lift's (f), with a dominant component at 2f, so its crests
    alternate in height and in spacing. One crest interval is not a period (the spacings differ
    by more than 2 %); two are. The frequency is counted per crest, 2f (Turek–Hron's drag
    frequency), and the mean and amplitude are over the whole period."""
    f = 5.46
    t = np.linspace(0.0, 3.0, 30001)
    w = 2 * np.pi * f * t
    y = 460.0 + 28.0 * np.cos(2 * w) + 3.0 * np.cos(w + 0.9)
    st = periodic_stats(t, y)
    assert st["periodic"]
    assert abs(st["frequency"] / (2 * f) - 1) < 1e-4
    last = t >= t[-1] - 1 / f
    assert abs(st["amplitude"] - 0.5 * np.ptp(y[last])) < 1e-3 and abs(st["mean"] - 0.5 * (y[last].max() + y[last].min())) < 1e-3
    # the same signal still growing is no limit cycle, in either count
    assert not periodic_stats(t, np.exp(0.8 * t) * (y - 460.0))["periodic"]


def test_growing_oscillation_is_not_a_limit_cycle():
    t = np.linspace(0.0, 5.0, 5001)
    y = np.exp(0.8 * t) * np.sin(2 * np.pi * 3.0 * t)
    st = periodic_stats(t, y)
    assert not st["periodic"] and abs(st["frequency"] - 3.0) < 0.1


def test_steady_signal():
    t = np.linspace(0.0, 1.0, 101)
    st = periodic_stats(t, np.full_like(t, 4.2))
    assert st["mean"] == 4.2 and st["amplitude"] == 0.0 and np.isnan(st["frequency"])
    assert not st["periodic"]


def test_onset():
    t = np.linspace(0.0, 1.0, 1001)
    y = 1e-3 * np.exp(20 * t) * np.sin(2 * np.pi * 40 * t)
    y = np.clip(y, -1, 1)
    # |y| first exceeds 0.1 when exp(20 t) ≈ 100 (t ≈ 0.23), near a crest of the sine
    assert 0.2 < onset_time(t, y, 0.0, 1.0) < 0.26


def test_envelope_and_growth_rate_of_a_growing_oscillation():
    t = np.linspace(0.0, 2.0, 20001)
    y = 0.5 + 1e-2 * np.exp(1.5 * t) * np.sin(2 * np.pi * 10.0 * t)
    tc, amp = envelope(t, y)
    # maxima count once they rise 20 % of the second half's range: the last ~11 of 20 periods
    assert tc.size >= 10 and np.allclose(np.diff(tc), 0.1, rtol=1e-3)
    # half the range over one period: the true envelope at mid-period within its change over
    # half a period, exp(sigma T / 2) - 1 = 7.8 %; the ratio is the same in every period
    ratio = amp / (1e-2 * np.exp(1.5 * tc))
    assert np.all(np.abs(ratio - 1) < np.expm1(1.5 * 0.05)) and np.ptp(ratio) < 1e-6
    assert abs(growth_rate(t, y) - 1.5) < 1e-6


def test_growth_rate_of_a_limit_cycle_and_a_decay():
    t = np.linspace(0.0, 2.0, 20001)
    # the sampled extremes are within (pi f dt)^2 / 2 = 5e-6 of the true ones: over the last five
    # periods (0.4 s) the slope of ln(amplitude) is within ~2.5e-5 of zero
    assert abs(growth_rate(t, np.sin(2 * np.pi * 10.0 * t))) < 1e-4
    assert abs(growth_rate(t, np.exp(-2.0 * t) * np.sin(2 * np.pi * 10.0 * t)) + 2.0) < 1e-4


def test_envelope_of_a_steady_signal_is_empty():
    t = np.linspace(0.0, 1.0, 101)
    tc, amp = envelope(t, np.full_like(t, 3.0))
    assert tc.size == 0 and amp.size == 0 and np.isnan(growth_rate(t, np.full_like(t, 3.0)))


# ---------------------------------------------------------------------- settling (the plateau time)
def _rise(n, A, B, tau, T, end, phase=0.3):
    t = np.linspace(0.0, end, int(round(end / (T / n))) + 1)
    return t, A * (1 - np.exp(-t / tau)) + B * np.sin(2 * np.pi * t / T + phase)


@pytest.mark.parametrize("n", [10, 20, 40])
def test_the_settling_time_of_an_exponential_rise_under_an_oscillation(n):
    """y = A(1 − e^(−t/τ)) + B sin(2πt/T + φ): its one-period mean is A − A k e^(−t/τ), k =
    (2τ/T) sinh(T/2τ), the oscillation dropping out; it comes within 10 % of its rise from y(0)
    to the last period's mean at a time known in closed form. The trapezoidal mean (error
    Δt²/12 · |ȳ''|) and the linear crossing (Δt²/8 · |ȳ''|) put it off by about Δt²/(5τ): the
    test allows Δt²/τ."""
    from streamer.signals import settling_time

    A, B, tau, T, end, f = 2.0, 0.3, 0.15, 5e-3, 1.0, 0.1
    t, y = _rise(n, A=A, B=B, tau=tau, T=T, end=end)
    k = (2 * tau / T) * np.sinh(T / (2 * tau))
    last = A - A * k * np.exp(-(end - T / 2) / tau)
    exact = -tau * np.log(np.exp(-(end - T / 2) / tau) + f * (last - y[0]) / (A * k))
    assert settling_time(t, y, T, f) == pytest.approx(exact, abs=(T / n) ** 2 / tau)


def test_a_record_that_has_not_settled_says_so():
    from streamer.signals import settling_time

    T = 5e-3
    t = np.linspace(0.0, 0.2, 2001)
    assert settling_time(t, t.copy(), T) is None  # a ramp: within 10 % of its end over its last 10 % only
    assert settling_time(t, t.copy(), T, stretch=0.05) == pytest.approx(0.9 * (0.2 - T / 2) + 0.1 * 0.0, rel=1e-9)
    assert settling_time(t, np.ones_like(t), T) is None  # no rise
    assert settling_time(t[:15], t[:15], T) is None  # shorter than two periods
    with pytest.raises(ValueError, match="fraction"):
        settling_time(t, t, T, fraction=1.5)
    with pytest.raises(ValueError, match="stretch"):
        settling_time(t, t, T, stretch=0.0)
    with pytest.raises(ValueError, match="period"):
        settling_time(t, t, 0.0)
