"""Transport operator: Jacobian (Taylor test), Newton's quadratic convergence, SUPG consistency."""

import numpy as np
import pytest

from streamer import mesh as meshing
from streamer.physics.kinetics import Kinetics
from streamer.physics.transport import TransportProblem
from streamer.solvers.newton import newton
from verification import mms
from verification.fe import mms_problem


def _taylor_orders(F, J, x, dx):
    f0 = F(x)
    Jdx = J(x) @ dx
    eps = 10.0 ** -np.arange(2, 6)
    r0 = [np.linalg.norm(F(x + e * dx) - f0) for e in eps]
    r1 = [np.linalg.norm(F(x + e * dx) - f0 - e * Jdx) for e in eps]
    return np.diff(np.log(r0)) / np.diff(np.log(eps)), np.diff(np.log(r1)) / np.diff(np.log(eps))


@pytest.mark.parametrize("order,lumped", [(1, True), (1, False), (2, False)])
def test_jacobian_taylor_monod_supg(order, lumped):
    """‖F(x+εδ) − F(x)‖ = O(ε) and ‖F(x+εδ) − F(x) − εJδ‖ = O(ε²)."""
    ms = mms.get("convection-diffusion-reaction-2d")
    pr = mms_problem(ms, meshing.square_mesh(0.2), order, lumped_reaction=lumped)
    rng = np.random.default_rng(1)
    x = 0.5 + 0.3 * rng.random(pr.ndofs)
    dx = rng.standard_normal(pr.ndofs)
    o0, o1 = _taylor_orders(pr.residual, pr.jacobian, x, dx)
    assert np.all(np.abs(o0 - 1) < 0.05)
    assert np.all(np.abs(o1 - 2) < 0.05)


def test_kinetics_derivative_is_exact():
    kin = Kinetics("monod", 0.03, 0.003)
    c = np.linspace(-0.01, 0.05, 61)
    c = c[np.abs(c) > 1e-5]  # the C¹ extension below 0 has a jump in R'' at c = 0
    h = 1e-7
    fd = (kin(c + h) - kin(c - h)) / (2 * h)
    np.testing.assert_allclose(kin.derivative(c), fd, rtol=1e-6, atol=1e-9)


def test_newton_converges_quadratically():
    m = meshing.interval_mesh(1e-4, 50)
    pr = TransportProblem(m, order=2, diffusivity=2.5e-9, kinetics=Kinetics("monod", 0.03, 0.003),
                          dirichlet={"surface": 0.025})
    # stop at 1e-10 of the start: this residual's round-off floor is about 1e-12 of it (3.8e-20
    # against 3.6e-8 with numpy 2.4 / scipy 1.17), so a stop at 1e-12 waits on round-off
    r = newton(pr.residual, pr.jacobian, np.full(pr.ndofs, 0.025), pr.free, reuse_ratio=0.0,
               rtol=1e-10, xtol=0.0)
    e = np.array(r.residual_norms)
    e = e[e > 1e-10 * e[0]]  # above the round-off floor
    rates = np.log(e[2:] / e[1:-1]) / np.log(e[1:-1] / e[:-2])
    assert r.converged
    assert rates.max() > 1.8  # quadratic once in the basin of attraction


def test_supg_does_not_change_a_pure_diffusion_problem():
    """With no velocity, SUPG must be inert (no operator, same solution)."""
    m = meshing.square_mesh(0.1)
    kw = dict(order=1, diffusivity=1.0, kinetics=Kinetics("first-order", 2.0), dirichlet={"left": 1.0})
    a = TransportProblem(m, supg=True, **kw)
    b = TransportProblem(m, supg=False, **kw)
    assert "supg" not in a.assembled and "convection" not in a.assembled
    assert abs(a.A - b.A).max() == 0


def test_supg_consistency_p2_exact_quadratic():
    """P2 SUPG reproduces a quadratic solution exactly (consistency incl. the −DΔc term)."""
    m = meshing.square_mesh(0.25)
    b = np.array([1.0, 0.5])
    D = 1e-3
    c = lambda x: x[0] ** 2 + x[0] * x[1]  # noqa: E731
    # b·∇c − DΔc = 2x + y + 0.5 x − 2D
    f = lambda x, t: b[0] * (2 * x[0] + x[1]) + b[1] * x[0] - 2 * D  # noqa: E731
    pr = TransportProblem(m, order=2, diffusivity=D, velocity=lambda x: np.stack([b[0] + 0 * x[0], b[1] + 0 * x[0]]),
                          dirichlet={k: (lambda x: c(x)) for k in m.boundaries}, source=f)
    r = newton(pr.residual, pr.jacobian, pr.dirichlet_values(), pr.free, linear=True)
    assert np.abs(r.x - c(pr.basis.doflocs)).max() < 1e-10


@pytest.mark.parametrize("order", [1, 2])
@pytest.mark.parametrize("convection", [False, True])
def test_sparse_reaction_operators_equal_the_forms(order, convection):
    """The reaction residual and Jacobian by the cached sparse quadrature operators equal those
    assembled by skfem forms (Galerkin, SUPG-weighted and SUPG-only parts), on a curved mesh with
    the uptake on half the elements."""
    from skfem import MeshTri
    from skfem.mesh import MeshTri2

    from streamer.physics.kinetics import Kinetics
    from streamer.physics.transport import TransportProblem

    mesh = MeshTri2.from_mesh(MeshTri.init_tensor(np.linspace(0, 1, 7), np.linspace(0, 1, 7)))
    mesh = mesh.with_boundaries({"all": lambda x: np.ones(x.shape[1], dtype=bool)})
    vel = (lambda x: np.array([1.0 + 0 * x[0], 0.5 + 0 * x[1]])) if convection else None
    pr = TransportProblem(mesh, order=order, diffusivity=1e-2, kinetics=Kinetics("monod", 1.0, 0.3),
                          velocity=vel, reactive=np.arange(0, mesh.t.shape[1], 2), dirichlet={"all": 1.0})
    c = 0.5 + 0.3 * np.random.default_rng(0).random(pr.ndofs)
    for supg_only in ([False, True] if convection else [False]):
        r1, J1 = pr._reaction_quadrature(c, True, supg_only)
        r2, J2 = pr._reaction_quadrature_forms(c, True, supg_only)
        np.testing.assert_allclose(r1, r2, rtol=0, atol=1e-13 * np.abs(r2).max())
        assert abs(J1 - J2).max() <= 1e-13 * abs(J2).max()
