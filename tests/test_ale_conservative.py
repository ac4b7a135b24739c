"""Stage 4b: the conservative ALE form of the moving-mesh transport (ALETransport(form=
"conservative")): a closed box keeps its substrate, a uniform field stays uniform (the discrete
GCL), the manufactured-solution orders are those of the convective form, and corrupting the GCL's
time quadrature, the mesh velocity or the conservative time derivative is seen.

The box: the unit square, its interior nodes moved by a swirling motion (curved P2 elements
when ``curved``), no Dirichlet data (natural boundaries everywhere), a divergence-free
flow with b·n = 0 on the walls, no reaction. The total ∫_Ω(t) c dx can change only by round-off
and the solver's tolerance (Newton to 10⁻¹³ relative): the tests allow 10⁻¹² relative.
"""

import numpy as np
import pytest

from streamer.physics import ale_transport as at
from verification import ale_mms

BAND = 0.15  # observed order = design order ± 0.15
#: the steps of the box runs: equal steps, a jump up, a jump down (variable-step BDF2)
STEPS = (0.05, 0.05, 0.03, 0.07, 0.05, 0.02, 0.05, 0.05)


def box_flow(x, t):
    """A divergence-free flow with b = 0 on the walls of the unit square (stream function
    sin²(πx) sin²(πy)), turning with time."""
    X, Y = x[0], x[1]
    s = 1.0 + 0.5 * np.sin(3.0 * t)
    return s * np.array([np.sin(np.pi * X) ** 2 * np.sin(2 * np.pi * Y),
                         -np.sin(2 * np.pi * X) * np.sin(np.pi * Y) ** 2])


class SwirlMotion:
    """Interior motion whose displacement gradient has rank 2 (the two components with their
    own shape; zero at t = 0): along a straight path the element areas are then really quadratic in
    time. (verification.ale_mms.Motion moves every node in one direction, so its areas are
    linear in time and any time quadrature of the mesh velocity satisfies the GCL.)"""

    def __init__(self, amplitude=0.08, period=1.0):
        self.a, self.T = amplitude, period

    def displacement(self, X, t):
        w = 2 * np.pi / self.T
        return self.a * np.array([np.sin(np.pi * X[0]) * np.sin(np.pi * X[1]) * np.sin(w * t),
                                  np.sin(2 * np.pi * X[0]) * np.sin(np.pi * X[1]) * np.sin(w * t)])


def _box(order, curved, form, velocity, c_init, scheme="bdf2", motion=SwirlMotion(),
         shock_capturing=False):
    mesh = ale_mms.square_mesh(6, curved)
    tr = at.ALETransport(mesh, order=order, diffusivity=0.01, tol=1e-13, form=form,
                         shock_capturing=shock_capturing)
    c0 = c_init(tr.reference.basis.doflocs)
    state = tr.initial_state(c0, dt=STEPS[0])
    total0 = float((tr.reference.M @ c0).sum())
    totals, dev = [], []
    for dt in STEPS:
        d = motion.displacement(tr.nodes0, state.t + dt)
        state, pr, _ = tr.step(state, dt, d, velocity, scheme=scheme)
        c = tr.split(state.x)[0]
        totals.append(float((pr.M @ c).sum()))
        dev.append(float(np.max(np.abs(c - c0))))
    return np.abs(np.array(totals) / total0 - 1.0), np.array(dev), tr


def _bumpy(x):
    return 1.0 + 0.5 * np.sin(3.0 * x[0]) * np.cos(2.0 * x[1])


@pytest.mark.parametrize("scheme", ["bdf1", "bdf2"])
@pytest.mark.parametrize("order, curved", [(1, False), (2, False), (1, True), (2, True)])
def test_closed_box_keeps_its_substrate(order, curved, scheme):
    err, _, _ = _box(order, curved, "conservative", box_flow, _bumpy, scheme)
    assert err.max() <= 1e-12, err


def test_closed_box_with_shock_capturing_keeps_its_substrate():
    """The crosswind term and SUPG are Σ_i-free (∇Σφ_i = 0): conservation is kept (P2, whose
    degree-5 rule has positive weights)."""
    err, _, _ = _box(2, True, "conservative", box_flow, _bumpy, shock_capturing=True)
    assert err.max() <= 1e-12, err


def test_the_convective_form_does_not_keep_it():
    """The same box in the non-conservative form loses or gains substrate at the level of its
    time-discretisation error (measured 3·10⁻⁴ relative): the box test can fail."""
    err, _, _ = _box(2, True, "convective", box_flow, _bumpy)
    assert err.max() > 1e-6, err


@pytest.mark.parametrize("scheme", ["bdf1", "bdf2"])
@pytest.mark.parametrize("order, curved", [(1, False), (2, True)])
def test_uniform_field_stays_uniform(order, curved, scheme):
    """The discrete GCL: c ≡ 1 with b = 0 under the motion (every node a fluid node, natural
    boundaries) stays 1, also across step changes."""
    _, dev, _ = _box(order, curved, "conservative", None, lambda x: np.ones(x.shape[1]), scheme)
    assert dev.max() <= 1e-12, dev


def test_uniform_field_with_flow_and_dirichlet_data_stays_uniform():
    """ale_mms.constant_check: constant convection, SUPG, crosswind, Dirichlet c = 1 around."""
    assert ale_mms.constant_check(n=6, steps=6, form="conservative") < 1e-12


def test_a_gcl_on_the_end_configuration_breaks_uniformity(monkeypatch):
    """The mesh-velocity flux evaluated on the new configuration instead of the path's midpoint
    (a BDF scheme without the GCL's time quadrature): c ≡ 1 no longer stays 1 (measured
    1.5·10⁻² here, against 10⁻¹⁴ with the midpoint)."""
    orig = at.ALETransport.gcl_operator
    monkeypatch.setattr(at.ALETransport, "gcl_operator",
                        lambda self, a, b, dt: orig(self, b - 0.5 * (b - a), b + 0.5 * (b - a), dt))
    _, dev, _ = _box(2, True, "conservative", None, lambda x: np.ones(x.shape[1]))
    assert dev.max() > 1e-6, dev


def test_a_wrong_mesh_velocity_breaks_uniformity(monkeypatch):
    """Half the mesh velocity in the flux (a deliberate bug): uniformity is lost, although the
    total is still kept (the flux form sums to zero whatever the velocity — which is why the
    uniform field, not the balance, guards the mesh velocity)."""
    orig = at.ALETransport.gcl_operator
    monkeypatch.setattr(at.ALETransport, "gcl_operator",
                        lambda self, a, b, dt: 0.5 * orig(self, a, b, dt))
    err, dev, _ = _box(2, True, "conservative", None, lambda x: np.ones(x.shape[1]))
    assert dev.max() > 1e-6, dev
    assert err.max() <= 1e-12, err


def test_a_convective_time_derivative_breaks_conservation(monkeypatch):
    """Σ_k a_k M^k c^k replaced by M^{n+1} Σ_k a_k c^k (every level's mass taken on the new
    configuration): the box no longer keeps its substrate."""
    monkeypatch.setattr(at.ALETransport, "galerkin_mass_times",
                        lambda self, x: self._cache_mass_now @ self.split(x)[0])
    orig_step = at.ALETransport.step

    def step(self, state, dt, displacement, velocity, *a, **k):
        self._cache_mass_now = self.problem_at(np.asarray(displacement).reshape(2, -1), None).M
        state.hist = None  # force the previous levels through galerkin_mass_times
        return orig_step(self, state, dt, displacement, velocity, *a, **k)

    monkeypatch.setattr(at.ALETransport, "step", step)
    err, _, _ = _box(2, True, "conservative", box_flow, _bumpy)
    assert err.max() > 1e-6, err


@pytest.mark.parametrize("motion", [ale_mms.Motion(), SwirlMotion()], ids=["one-direction", "swirl"])
def test_time_order_is_two_in_the_conservative_form(motion):
    """Also under the swirling motion, whose element areas are quadratic in time along each
    step (the GCL's time quadrature at work; measured 2.01, the convective form 1.94)."""
    s = ale_mms.time_study(dts=(0.04, 0.02, 0.01), n=4, t_end=0.4, form="conservative", motion=motion)
    assert abs(s["observed_order"] - 2.0) <= BAND, s


@pytest.mark.parametrize("order", [1, 2])
def test_space_order_in_the_conservative_form(order):
    """Δt = 1.25 ms to t = 0.05 (the conservative form's time error at Δt = 2.5 ms is 10 % of
    the finest P2 level's error, which would lower the observed order to 2.85)."""
    s = ale_mms.space_study(order, ns=(8, 16, 32), dt=1.25e-3, t_end=0.05, curved=True,
                            form="conservative")
    assert abs(s["observed_order"] - (order + 1)) <= BAND, s


def test_unknown_form_is_refused():
    with pytest.raises(ValueError, match="form"):
        at.ALETransport(ale_mms.square_mesh(2, False), order=1, form="upwind")


# ----------------------------------------------------------------------------- the streamer
def _coupled_rows(form, end="1e-3"):
    from test_coupled import COARSE

    from streamer.model import build_model
    from streamer.scene import load_scene

    m = build_model(load_scene("standard", COARSE + [f"numerics.time.end={end}",
                                                     f"numerics.transport.ale_form={form}"]))
    state = m.initial_state()
    return [m.sample(state)] + [m.sample(s) for s in m.steps(state)]


def test_the_moving_streamers_balance_closes_in_the_conservative_form():
    """inflow − outflow − uptake − d/dt ∫c on the kicked streamer (coarse meshes, five steps,
    BDF1 then BDF2) with the conservative form: at every step, the first included, to 10⁻⁴
    uptakes. What is left is the algebraic residual Newton leaves (tolerance 10⁻⁸ on the
    step, relative to c₀; measured ≤ 5·10⁻¹⁰ uptakes). This checks the bookkeeping, not the
    field: with the velocity interpolated from the FSI mesh the conservative field is not
    physical (ale_transport's module docstring)."""
    rows = _coupled_rows("conservative")
    assert len(rows) == 6
    for r in rows[1:]:
        assert abs(r["balance_relative"]) <= 1e-4, r["t"]
    # while the velocity the transport sees is not divergence free there (the defect the
    # convective form does not conserve is of the order of the uptake)
    assert max(abs(r["balance_divergence_relative"]) for r in rows[1:]) > 0.1


def test_the_moving_streamers_balance_sees_a_convective_time_derivative(monkeypatch):
    """The same run with every level's storage taken on the new configuration (the convective
    form's time derivative inside the conservative flux form): the balance is off."""
    monkeypatch.setattr(at.ALETransport, "bdf_coefficients",
                        staticmethod(lambda state, dt, scheme="bdf2": (1.0 / dt, -1.0 / dt, 0.0)))
    rows = _coupled_rows("conservative", end="6e-4")
    assert max(abs(r["balance_relative"]) for r in rows[2:]) > 1e-2


# ----------------------------------------------------------------------------- projection
def _straight_p2_square(n=6):
    from skfem import MeshTri
    from skfem.mesh import MeshTri2

    m = MeshTri.init_tensor(np.linspace(0, 1, n + 1), np.linspace(0, 1, n + 1))
    return MeshTri2.from_mesh(m).with_boundaries({"outlet": lambda x: np.isclose(x[0], 1.0)})


def test_projection_keeps_a_divergence_free_field():
    """u = (x² − y², −2xy) is P2 and divergence free: the projection leaves it as it is."""
    from streamer.physics import solenoidal as so
    from skfem import Basis
    from skfem.element import ElementTriP2

    mesh = _straight_p2_square()
    x = Basis(mesh, ElementTriP2()).doflocs
    u = np.array([x[0] ** 2 - x[1] ** 2, -2 * x[0] * x[1]])
    fluid = np.arange(mesh.t.shape[1])
    out = so.project_solenoidal(mesh, u, fluid, np.zeros(0, int), np.setdiff1d(
        mesh.boundary_facets(), mesh.boundaries["outlet"]), solver="scipy")
    b3 = Basis(mesh, so.velocity_element(), intorder=6)
    b2 = Basis(mesh, so.velocity_element(2), intorder=6)
    v3, v2 = b3.interpolate(out).value, b2.interpolate(so.interleave(u)).value
    assert np.abs(np.asarray(v3) - np.asarray(v2)).max() <= 1e-10


def test_projection_removes_the_weak_divergence_against_p2():
    """A P2 field with ∇·u ≠ 0: after the projection ∫ q ∇·ũ = 0 for every P2 q (to round-off),
    ũ = u on the fixed boundaries."""
    from streamer.physics import solenoidal as so
    from skfem import Basis
    from skfem.element import ElementTriP2

    mesh = _straight_p2_square()
    x = Basis(mesh, ElementTriP2()).doflocs
    u = np.array([1.0 + 0.3 * np.sin(3 * x[0]) * x[1], 0.2 * x[0] * x[1] ** 2])
    fluid = np.arange(mesh.t.shape[1])
    fixed = np.setdiff1d(mesh.boundary_facets(), mesh.boundaries["outlet"])
    before = so.weak_divergence(mesh, so.interleave(u), fluid, 2, 2)
    out = so.project_solenoidal(mesh, u, fluid, np.zeros(0, int), fixed, solver="scipy")
    after = so.weak_divergence(mesh, out, fluid, 3, 2)
    assert np.abs(before).max() > 1e-3
    assert np.abs(after).max() <= 1e-12
    b3 = Basis(mesh, so.velocity_element(), intorder=6)
    fixed_dofs = b3.get_dofs(fixed).all()
    # every element fixed: nothing free, the field's own P3 representation
    u3 = so.project_solenoidal(mesh, u, np.zeros(0, int), fluid, np.zeros(0, int), solver="scipy")
    np.testing.assert_allclose(out[fixed_dofs], u3[fixed_dofs], atol=1e-12)
