"""Stage 4b: transport on the moving mesh (streamer.physics.ale_transport) against manufactured
solutions on a moving, curving mesh (verification.ale_mms)."""

import numpy as np
import pytest
from skfem import Basis
from skfem.element import ElementTriP2
from skfem.mesh import MeshTri2

from streamer.physics import ale_transport as at
from verification import ale_mms

BAND = 0.15  # observed order = design order ± 0.15


def test_uniform_field_stays_uniform_under_mesh_motion():
    """Geometric conservation for constants: c ≡ 1, convection + SUPG + shock capturing, curved
    P2 elements moving with amplitude 0.1 of the domain."""
    assert ale_mms.constant_check(n=6, steps=6) < 1e-12


def test_time_order_is_two_on_a_moving_mesh():
    """A field quadratic in space (exact for P2 on straight elements): the error is BDF2's alone."""
    s = ale_mms.time_study(dts=(0.04, 0.02, 0.01), n=4, t_end=0.4)
    assert abs(s["observed_order"] - 2.0) <= BAND, s


@pytest.mark.parametrize("order", [1, 2])
def test_space_order_on_a_moving_curved_mesh(order):
    s = ale_mms.space_study(order, ns=(8, 16, 32), dt=2.5e-3, t_end=0.1, curved=True)
    assert abs(s["observed_order"] - (order + 1)) <= BAND, s


def test_the_mms_sees_a_wrong_mesh_velocity(monkeypatch):
    """The time study is sensitive to the ALE term: with w_h = 0 (a deliberate bug) the error
    stops converging."""
    good = ale_mms.time_study(dts=(0.04, 0.02, 0.01), n=4, t_end=0.4)["rows"][-1]["l2"]
    orig = at.ALETransport.mesh_velocity_at_qp
    monkeypatch.setattr(at.ALETransport, "mesh_velocity_at_qp",
                        staticmethod(lambda gb, v: 0.0 * orig(gb, v)))
    bad = ale_mms.time_study(dts=(0.04, 0.02, 0.01), n=4, t_end=0.4)
    assert bad["rows"][-1]["l2"] > 50 * good
    assert bad["observed_order"] < 0.5


def test_probe_matrix_interpolates_p2_fields_on_curved_meshes():
    m = MeshTri2.init_circle(3)
    b = Basis(m, ElementTriP2())
    f = lambda x: 1.0 + 2.0 * x[0] - x[1] + 0.5 * x[0] * x[1]
    # a field of the reference coordinates, represented exactly by isoparametric P2 only at
    # the nodes: compare with the finite-element interpolant evaluated by skfem itself
    u = f(b.doflocs)
    rng = np.random.default_rng(0)
    r, th = 0.97 * np.sqrt(rng.random(200)), 2 * np.pi * rng.random(200)
    pts = np.array([r * np.cos(th), r * np.sin(th)])
    P = at.probe_matrix(b, pts)
    assert P.shape == (200, b.N)
    np.testing.assert_allclose(np.asarray(P.sum(axis=1)).ravel(), 1.0, atol=1e-12)
    # at the quadrature points of the mesh the probe must agree with skfem's interpolation
    xq = np.asarray(b.global_coordinates()).reshape(2, -1)
    vq = np.asarray(b.interpolate(u)).ravel()
    np.testing.assert_allclose(at.probe_matrix(b, xq) @ u, vq, atol=1e-10)
