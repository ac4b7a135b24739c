"""The global balance inlet − outlet − uptake (streamer.diagnostics.global_balance).

A rectangle [0, 2] × [0, 1], Poiseuille flow b = (6 y (1 − y), 0) (exactly P2, divergence free,
b·n = 0 on the walls), Monod uptake in a disk, an inlet profile with a layer (c = 0 below the
centre line, 1 above, over a width 0.05: the SUPG and crosswind terms act at the inlet), natural
outlet, SUPG and the crosswind term on (mesh Péclet ≈ 25). By the identity of the diagnostics module,

    inflow − outflow − uptake = −∫ c_h ∇·b_h − Σ_{i off the boundaries} r_i ,

the balance of a divergence-free velocity closes to the algebraic residual the solver leaves:
at most N_free · max|r_free| (plus round-off of sums of fluxes of size F_in). The failing cases
are held to 1000 times that bound: a corrupted solution vector (in the uptake zone), a velocity
with ∇·b ≠ 0 (the convective form then does not conserve mass), a Galerkin-only inlet flux (SUPG
terms left out of the boundary residual) and a pointwise ∂c_h/∂n outlet flux. And what a
global check cannot see: a corruption in the liquid away from the boundaries.
"""

import numpy as np
import pytest
from skfem import Basis, FacetBasis, MeshTri
from skfem.element import ElementTriP2, ElementVector

from streamer.diagnostics import global_balance
from streamer.physics.kinetics import Kinetics
from streamer.physics.transport import TransportProblem
from streamer.solvers.steady import solve_steady

BOUNDARIES = ("inlet", "outlet", "bottom", "top")


def _mesh():
    m = MeshTri.init_tensor(np.linspace(0.0, 2.0, 41), np.linspace(0.0, 1.0, 21))
    return m.with_boundaries({"inlet": lambda x: np.isclose(x[0], 0.0), "outlet": lambda x: np.isclose(x[0], 2.0),
                              "bottom": lambda x: np.isclose(x[1], 0.0), "top": lambda x: np.isclose(x[1], 1.0)})


def inlet_profile(x):
    return 0.5 * (1.0 + np.tanh((x[1] - 0.5) / 0.05))


def _setup(order, field, dirichlet=None, supg=True, shock_capturing=True, disk=((0.7, 0.5), 0.2)):
    mesh = _mesh()
    vb = Basis(mesh, ElementVector(ElementTriP2()))
    u = vb.project(field)
    intorder = 2 * order + 1
    probe = Basis(mesh, ElementTriP2(), intorder=intorder)
    vel = np.array(probe.with_element(ElementVector(ElementTriP2())).interpolate(u).value)
    xc = mesh.p[:, mesh.t].mean(axis=1)
    (x0, y0), radius = disk
    reactive = np.flatnonzero((xc[0] - x0) ** 2 + (xc[1] - y0) ** 2 < radius**2)
    pr = TransportProblem(mesh, order=order, diffusivity=1e-3, kinetics=Kinetics("monod", 1.0, 0.1),
                          reactive=reactive, velocity=vel, supg=supg, shock_capturing=shock_capturing,
                          dirichlet=dirichlet or {"inlet": inlet_profile}, intorder=intorder)
    return pr, u


def poiseuille(x):
    return np.stack([6.0 * x[1] * (1.0 - x[1]), 0.0 * x[0]])


def _solve(pr):
    return solve_steady(pr, np.full(pr.ndofs, 1.0), 1.0).x


def _tolerance(pr, c, bal):
    """What the solve leaves: N_free max|r_free|, plus round-off of the flux sums."""
    r = pr.residual(c)[pr.free]
    f_in = max(abs(v) for v in bal.boundary_flux.values())
    return r.size * float(np.max(np.abs(r))) + 1e-12 * (f_in + abs(bal.uptake))


@pytest.fixture(scope="module", params=[1, 2], ids=["P1", "P2"])
def solved(request):
    pr, u = _setup(request.param, poiseuille)
    c = _solve(pr)
    return pr, u, c, global_balance(pr, c, u, BOUNDARIES)


def test_balance_closes_for_a_divergence_free_velocity(solved):
    pr, u, c, bal = solved
    tol = _tolerance(pr, c, bal)
    assert bal.uptake > 0.05 * bal.boundary_flux["inlet"]  # the uptake is a visible part of the inflow
    assert abs(bal.divergence_term) <= tol
    assert abs(bal.imbalance) <= tol
    # the walls carry nothing (b·n = 0, natural condition), the outlet's diffusive flux is weakly 0
    assert abs(bal.boundary_flux["top"]) <= tol and abs(bal.boundary_flux["bottom"]) <= tol
    assert abs(bal.diffusive["outlet"]) <= tol


def _nearest_interior(pr, x, y):
    interior = np.setdiff1d(pr.free, pr.basis.get_dofs().all())  # free DOFs off every boundary
    return interior[np.argmin(np.hypot(pr.basis.doflocs[0, interior] - x, pr.basis.doflocs[1, interior] - y))]


def test_balance_fails_for_a_corrupted_solution(solved):
    """c raised at one node in the uptake zone: the uptake changes, the boundary fluxes do not."""
    pr, u, c, bal = solved
    tol = _tolerance(pr, c, bal)
    bad = c.copy()
    bad[_nearest_interior(pr, 0.7, 0.5)] += 1e-3
    b2 = global_balance(pr, bad, u, BOUNDARIES)
    assert abs(b2.imbalance) > 1e3 * tol
    # and the identity says why: the algebraic residual at the corrupted node
    assert b2.imbalance == pytest.approx(b2.divergence_term + b2.solver_term, abs=tol)


def test_balance_does_not_see_what_conserves_mass(solved):
    """The limit of a global check: inflow, outflow and uptake read c only next to the boundaries
    and in the uptake zone, so a wrong value in the liquid away from both leaves the balance
    closed (a local error that conserves mass needs a local check, e.g. the MMS of stage 2)."""
    pr, u, c, bal = solved
    bad = c.copy()
    bad[_nearest_interior(pr, 1.5, 0.5)] += 1e-3
    b2 = global_balance(pr, bad, u, BOUNDARIES)
    assert abs(b2.imbalance) <= _tolerance(pr, c, bal)
    assert np.max(np.abs(pr.residual(bad)[pr.free])) > 1e-6  # although c no longer solves the equations


@pytest.mark.parametrize("order", [1, 2])
def test_balance_fails_where_the_velocity_is_not_divergence_free(order):
    """b = ((1 + x/2) 6 y(1 − y), 0): ∇·b = 3 y(1 − y) ≠ 0 — the convective form creates mass."""
    pr, u = _setup(order, lambda x: np.stack([(1.0 + 0.5 * x[0]) * 6.0 * x[1] * (1.0 - x[1]), 0.0 * x[0]]))
    c = _solve(pr)
    bal = global_balance(pr, c, u, BOUNDARIES)
    tol = _tolerance(pr, c, bal)
    assert abs(bal.imbalance) > 1e3 * tol
    assert bal.imbalance == pytest.approx(bal.divergence_term, abs=tol)


@pytest.mark.parametrize("order", [1, 2])
def test_galerkin_only_inlet_flux_does_not_close(order):
    """The SUPG (and crosswind) terms at the inlet DOFs belong to the inlet's flux: without them
    (the residual of the plain Galerkin form, same c) the balance is off. Here the uptake zone
    reaches the inlet, so the SUPG part of the reaction acts at the inlet's elements."""
    disk = ((0.0, 0.5), 0.3)
    pr, u = _setup(order, poiseuille, disk=disk)
    c = _solve(pr)
    bal = global_balance(pr, c, u, BOUNDARIES)
    tol = _tolerance(pr, c, bal)
    assert abs(bal.imbalance) <= tol
    pg, _ = _setup(order, poiseuille, supg=False, shock_capturing=False, disk=disk)
    din = pr.basis.get_dofs(pr.mesh.boundaries["inlet"]).all()
    galerkin_inlet = float(pg.residual(c)[din].sum())
    imbalance = bal.imbalance - bal.diffusive["inlet"] + galerkin_inlet
    assert abs(imbalance) > 1e3 * tol


def test_dirichlet_outlet_residual_flux_closes_pointwise_does_not():
    """A deliberately wrong outlet condition, c = 0 at the outlet: a steep layer there. The
    residual flux carries it and the balance still closes; ∫ D ∂c_h/∂n ds does not."""
    pr, u = _setup(2, poiseuille, dirichlet={"inlet": inlet_profile, "outlet": 0.0})
    c = _solve(pr)
    bal = global_balance(pr, c, u, BOUNDARIES)
    tol = _tolerance(pr, c, bal)
    assert abs(bal.diffusive["outlet"]) > 0.01 * abs(bal.boundary_flux["inlet"])  # the layer takes a lot
    assert abs(bal.imbalance) <= tol
    fb = FacetBasis(pr.mesh, pr.element, facets=pr.mesh.boundaries["outlet"], intorder=6)
    g = fb.interpolate(c).grad
    pointwise = float(np.sum(1e-3 * np.einsum("ieq,ieq->eq", g, fb.normals) * fb.dx))
    assert abs(bal.imbalance - bal.diffusive["outlet"] + pointwise) > 1e3 * tol


@pytest.mark.parametrize("order", [1, 2])
def test_quadrature_values_equal_skfem_interpolation(order):
    """The cached sparse operator gives the field at the quadrature points as skfem does, on a
    cell basis and on a facet basis."""
    from streamer.diagnostics import quadrature_values

    pr, _ = _setup(order, poiseuille)
    c = np.random.default_rng(3).standard_normal(pr.ndofs)
    fb = FacetBasis(pr.mesh, pr.element, facets=pr.mesh.boundaries["inlet"], intorder=7)
    for basis in (pr.basis, fb):
        ref = np.asarray(basis.interpolate(c))
        assert np.abs(quadrature_values(basis, c) - ref).max() <= 1e-13 * np.abs(ref).max()
        assert np.abs(quadrature_values(basis, 2 * c) - 2 * ref).max() <= 2e-13 * np.abs(ref).max()


def test_balance_of_another_velocity_on_the_same_problem_is_not_the_cached_one():
    """The velocity-dependent parts (b·n, ∇·b) kept on a problem are recomputed for a new
    velocity: the second call gives what a fresh problem gives."""
    pr, u = _setup(2, poiseuille)
    c = _solve(pr)
    global_balance(pr, c, u, BOUNDARIES)
    u2 = Basis(pr.mesh, ElementVector(ElementTriP2())).project(
        lambda x: np.stack([(1.0 + 0.5 * x[0]) * 6.0 * x[1] * (1.0 - x[1]), 0.0 * x[0]]))
    again = global_balance(pr, c, u2, BOUNDARIES)
    fresh_pr, _ = _setup(2, poiseuille)
    fresh = global_balance(fresh_pr, c, u2, BOUNDARIES)
    assert again.divergence_term == pytest.approx(fresh.divergence_term, rel=1e-12)
    assert again.convective == pytest.approx(fresh.convective, rel=1e-12)
    assert abs(again.divergence_term) > 1e-6 * abs(again.uptake)  # the second velocity is compressible
