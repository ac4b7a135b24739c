"""verification.predictor_error: the candidate guesses are what their names say."""

import numpy as np

from streamer.solvers.stepping import State
from verification.predictor_error import guesses


def test_each_guess_is_exact_for_the_motion_of_its_order():
    a, b, c = np.array([1.0, -2.0]), np.array([0.5, 3.0]), np.array([-4.0, 2.0])

    def x(t):
        return a + b * t + c * t * t

    t_prev, t_n, dt = 0.1, 0.3, 0.25  # unequal steps on purpose
    xdot = b + 2 * c * t_n
    s = State(t_n, x(t_n), t_n - t_prev, 2, (t_prev, x(t_prev)), hist={"c0": 0.0, "xh": xdot})
    g = guesses(s, dt)
    assert set(g) == {"predict", "x_n", "linear", "taylor"}
    np.testing.assert_allclose(g["predict"], x(t_n + dt), rtol=0, atol=1e-13)  # quadratic: exact
    np.testing.assert_allclose(g["taylor"], x(t_n) + dt * xdot)
    assert np.abs(g["linear"] - x(t_n + dt)).max() > 1e-3  # not exact for a quadratic ...
    lin = State(t_n, a + b * t_n, t_n - t_prev, 2, (t_prev, a + b * t_prev))
    np.testing.assert_allclose(guesses(lin, dt)["linear"], a + b * (t_n + dt), rtol=0, atol=1e-13)
    assert "taylor" not in guesses(lin, dt)  # ... and no slope, no Taylor guess
