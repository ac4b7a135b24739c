"""Figures as a reader expects them: the biofilm's outline on the field plots."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from skfem import MeshTri  # noqa: E402

from streamer.plots import draw_outline  # noqa: E402


def _square_with_surface():
    m = MeshTri.init_symmetric().refined(2)
    left = m.facets_satisfying(lambda x: np.isclose(x[0], 0.0))
    return m.with_boundaries({"head_surface": left})


def test_the_outline_is_the_named_surface_facets():
    m = _square_with_surface()
    fig, ax = plt.subplots()
    assert draw_outline(ax, m, scale=1e3)
    (lines,) = ax.collections
    segs = np.asarray(lines.get_segments())
    assert len(segs) == len(m.boundaries["head_surface"])
    assert np.allclose(segs[..., 0], 0.0)  # every segment on x = 0, scaled
    plt.close(fig)


def test_a_mesh_without_a_surface_draws_nothing():
    fig, ax = plt.subplots()
    assert not draw_outline(ax, MeshTri())
    assert not ax.collections
    plt.close(fig)


def test_the_outline_follows_given_points():
    m = _square_with_surface()
    fig, ax = plt.subplots()
    moved = m.p + np.array([[0.5], [0.0]])
    draw_outline(ax, m, points=moved)
    segs = np.asarray(ax.collections[0].get_segments())
    assert np.allclose(segs[..., 0], 0.5)
    plt.close(fig)
