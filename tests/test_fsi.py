"""Stage 4a: the monolithic ALE FSI residual, its exact Jacobian, BDF2 stepping, Turek–Hron starts."""

from __future__ import annotations

import numpy as np
import pytest

from streamer.geometry import StreamerGeometry, build_mesh
from streamer.physics.fsi import FluidModel, FSIProblem, InletProfile, SolidModel
from streamer.scene import load_scene
from streamer.solvers.newton import NewtonSolver
from streamer.solvers.stepping import State, StepFailure, time_steps

TH = StreamerGeometry.turek_hron()
REF = {"CSM1": (-7.187e-3, -66.10e-3), "FSI1": {"ux": 0.0227e-3, "uy": 0.8209e-3, "drag": 14.295, "lift": 0.7638}}


@pytest.fixture(scope="module")
def th_mesh():
    return build_mesh(TH, interface_size=0.01, biofilm_size=0.01, far_size=0.05, order=2)


@pytest.fixture(scope="module")
def th_coarse():
    return build_mesh(TH, interface_size=0.02, biofilm_size=0.02, far_size=0.08, order=2)


def _random_state(pr: FSIProblem, seed=0, scale=1e-4):
    rng = np.random.default_rng(seed)
    x = scale * rng.standard_normal(pr.ndofs)
    return pr.apply_dirichlet(x, 0.5)


def _taylor_ratios(pr, x, hist):
    """Remainders |R(x+εδ) − R(x) − ε J δ| for ε, ε/2, ε/4 (free rows, free directions)."""
    rng = np.random.default_rng(3)
    d = np.zeros(pr.ndofs)
    d[pr.free] = 1e-4 * rng.standard_normal(pr.free.size)  # the size of x's random part
    R0, J = pr.residual_and_jacobian(x, 0.5, hist)
    rem = []
    for eps in (0.02, 0.01, 0.005):
        R1 = pr.residual(x + eps * d, 0.5, hist)
        lin = R1[pr.free] - R0[pr.free]
        rem.append((np.linalg.norm(lin - eps * (J @ d[pr.free])), np.linalg.norm(lin)))
    return rem


@pytest.mark.parametrize("moving", [True, False])
def test_closed_form_fluid_derivatives_equal_complex_steps(th_coarse, moving):
    """Every entry of the hand-derived fluid derivatives equals its complex-step derivative.

    At random data (F far from I, nonzero history), pointwise; then the assembled Jacobians.
    Complex steps are exact to round-off (no subtraction), so the two agree to ~1e-13.
    """
    solid = SolidModel.from_shear(1000.0, 0.5e6, 0.4) if moving else None
    pr = FSIProblem(th_coarse, FluidModel(1000.0, 1.0), solid, InletProfile("parabolic", 1.0, 2.0))
    g = pr.groups[0]
    assert g.name == "fluid" and g.derivatives is not None
    rng = np.random.default_rng(11)
    Z = 0.2 * rng.standard_normal((len(pr.fields), 3) + g.dx.shape)
    H = pr._H(g, {"c0": 1.7, "xh": rng.standard_normal(pr.ndofs)})
    R_cs, D_cs = pr._pointwise_jacobian(g, Z, H, exact=True)
    R_cf, D_cf = pr._pointwise_jacobian(g, Z, H)
    np.testing.assert_allclose(R_cf, R_cs, rtol=0, atol=1e-13 * np.abs(R_cs).max())
    nonzero = {k for k, d in D_cs.items() if np.any(d != 0)}
    assert len(nonzero) > 10  # not a vacuous comparison
    for k in nonzero:
        assert k in D_cf, f"closed form lacks the entry {k}"
    for k, d in D_cs.items():
        got = np.broadcast_to(D_cf.get(k, 0.0), d.shape)
        np.testing.assert_allclose(got, d, rtol=0, atol=1e-12 * max(1.0, np.abs(d).max()), err_msg=str(k))
    # the assembled matrices: closed form against complex steps through the same assembly
    x = _random_state(pr)
    hist = {"c0": 50.0, "xh": 1e-2 * rng.standard_normal(pr.ndofs)}
    J_cf = pr.residual_and_jacobian(x, 0.5, hist)[1]
    g.derivatives = None
    J_cs = pr.residual_and_jacobian(x, 0.5, hist)[1]
    assert abs(J_cf - J_cs).max() <= 1e-12 * abs(J_cs).max()


@pytest.mark.parametrize("case", ["fsi-svk", "fsi-neo-hookean", "fsi-do-nothing", "cfd-rigid",
                                  "cfd-do-nothing", "csm"])
def test_jacobian_taylor(th_coarse, case):
    """The assembled Jacobian is the derivative of the discrete residual: remainder O(ε²)."""
    fluid = FluidModel(1000.0, 1.0) if case != "csm" else None
    law = "neo-hookean" if case == "fsi-neo-hookean" else "svk"
    solid = None if case.startswith("cfd") else SolidModel.from_shear(1000.0, 0.5e6, 0.4, law=law,
                                                                       gravity=(0.0, -2.0))
    outlet = "do-nothing" if case.endswith("do-nothing") else "traction-free"
    pr = FSIProblem(th_coarse, fluid, solid, InletProfile("parabolic", 1.0, 2.0), outlet=outlet)
    x = _random_state(pr)
    rng = np.random.default_rng(7)
    hist = {"c0": 50.0, "xh": 1e-2 * rng.standard_normal(pr.ndofs)}
    rem = _taylor_ratios(pr, x, hist)
    # second order: halving ε divides the remainder by 4 (design order 2 ± 0.15)
    orders = [np.log2(rem[i][0] / rem[i + 1][0]) for i in range(2)]
    assert all(abs(p - 2.0) < 0.15 for p in orders), (orders, rem)
    # and the remainder is small against the change itself (a wrong Jacobian gives a ratio ≈ 1)
    assert rem[-1][0] < 0.1 * rem[-1][1]


def _static_solve(pr):
    pr.static = True
    nw = NewtonSolver(tol=1e-10, maxit=25)
    x0 = pr.apply_dirichlet(np.zeros(pr.ndofs), None)
    x, rep = nw.solve(lambda x, j: pr.residual_and_jacobian(x, None, None, jacobian=j), x0, pr.free,
                      pr.step_norm)
    assert rep.converged, rep
    return x


def test_do_nothing_outlet_passes_poiseuille_flow_and_traction_free_does_not():
    """Poiseuille flow in an empty channel (Re 20): the parabola is in the P2 space, so with the
    do-nothing outlet (μ ∂v/∂n − p n = 0, which it satisfies) the discrete solution is the exact one
    to round-off. σ n = 0 asks for a zero shear stress μ ∂u/∂y that the parabola does not have:
    the flow bends near the outlet (far above round-off)."""
    from verification.outlet_condition import channel_mesh, poiseuille

    mesh = channel_mesh(nx=17, ny=7)
    dn, tf = (poiseuille(o, 0.2, mesh) for o in ("do-nothing", "traction-free"))
    assert dn["max_deviation"] < 1e-12 and dn["reach_m"] == 0.0, dn
    assert tf["max_deviation"] > 1e-3 and tf["reach_m"] > 0.0, tf


def test_an_unknown_outlet_condition_is_refused():
    from verification.outlet_condition import channel_mesh

    with pytest.raises(ValueError, match="outlet = 'open'"):
        FSIProblem(channel_mesh(5, 3), FluidModel(1000.0, 1.0), None, InletProfile("parabolic", 0.2), outlet="open")


def test_the_outlet_study_writes_its_table(tmp_path, capsys):
    from verification import outlet_condition

    outlet_condition.main(["--quick", "--out", str(tmp_path)])
    text = (tmp_path / "outlet.md").read_text()
    assert text.startswith("<!-- generated by python -m verification.outlet_condition --quick")
    assert "| 200 | do-nothing |" in text and "| 200 | traction-free |" in text
    assert (tmp_path / "outlet.png").stat().st_size > 0


def test_csm1_coarse(th_mesh):
    """Turek–Hron CSM1 (flag under gravity, steady): tip displacement within 5 % on a coarse mesh."""
    pr = FSIProblem(th_mesh, None, SolidModel.from_shear(1000.0, 0.5e6, 0.4, gravity=(0.0, -2.0)))
    x = _static_solve(pr)
    uA = pr.split(x)["u"][:, pr.nearest_dof((0.6, 0.2))]
    assert np.allclose(uA, REF["CSM1"], rtol=0.05), uA


def test_a_start_below_atol_takes_no_newton_step(th_coarse):
    """A state already converged (residual at most ``atol``) comes back unchanged, with no solve;
    the same start with ``atol = 0`` is solved as before (the FSI model's steady start polishes
    the stage-3 flow this way: a solve of a round-off residual is noise)."""
    pr = FSIProblem(th_coarse, FluidModel(1000.0, 1.0), SolidModel.from_shear(1000.0, 0.5e6, 0.4),
                    InletProfile("parabolic", 0.2))
    x = _static_solve(pr)
    pr.static = True
    fun = lambda x, j: pr.residual_and_jacobian(x, None, None, jacobian=j)  # noqa: E731
    r0 = float(np.max(np.abs(fun(x, False)[0][pr.free])))
    y, rep = NewtonSolver(tol=1e-10, atol=2 * r0).solve(fun, x, pr.free, pr.step_norm)
    assert rep.converged and rep.iterations == 0 and rep.factorizations == 0
    np.testing.assert_array_equal(y, x)
    y, rep = NewtonSolver(tol=1e-10, atol=0.5 * r0).solve(fun, x, pr.free, pr.step_norm)
    assert rep.iterations >= 1


def test_fsi1_coarse(th_mesh):
    """Turek–Hron FSI1 (steady FSI, Re 20): displacement and forces within 5 % on a coarse mesh."""
    pr = FSIProblem(th_mesh, FluidModel(1000.0, 1.0), SolidModel.from_shear(1000.0, 0.5e6, 0.4),
                    InletProfile("parabolic", 0.2))
    x = _static_solve(pr)
    uA = pr.split(x)["u"][:, pr.nearest_dof((0.6, 0.2))]
    drag, lift = pr.forces(x)
    r = REF["FSI1"]
    assert abs(uA[0] / r["ux"] - 1) < 0.05 and abs(uA[1] / r["uy"] - 1) < 0.05, uA
    assert abs(drag / r["drag"] - 1) < 0.05 and abs(lift / r["lift"] - 1) < 0.05, (drag, lift)
    assert pr.min_det(x)["fluid"] > 0.5


def test_a_mesh_motion_radius_fixes_the_far_mesh_and_keeps_fsi1(th_mesh):
    """``mesh_motion_radius``: fluid nodes farther than R from the flag hold their place (their
    displacement unknowns leave the system), the Jacobian of the smaller system is still exact,
    and FSI1's steady answer stays within the same 5 % of the benchmark as with the whole mesh
    moving (the extension is a numerical device: the continuous solution does not depend on it)."""
    args = (th_mesh, FluidModel(1000.0, 1.0), SolidModel.from_shear(1000.0, 0.5e6, 0.4),
            InletProfile("parabolic", 0.2))
    whole, near = FSIProblem(*args), FSIProblem(*args, mesh_motion_radius=0.1)
    assert near.free.size < whole.free.size
    assert [g.name for g in near.groups] == ["fluid", "fluid-fixed", "solid"]
    # where the mesh is held fixed the fluid is assembled in its fixed-mesh form: at a state with
    # the far mesh at rest, the residual and Jacobian at the free dofs are the whole-mesh ones
    xr = _random_state(near)
    hist = {"c0": 50.0, "xh": near.apply_dirichlet(
        1e-2 * np.random.default_rng(7).standard_normal(near.ndofs), 0.5)}
    Rn, Jn = near.residual_and_jacobian(xr, 0.5, hist)
    Rw, Jw = whole.residual_and_jacobian(xr, 0.5, hist)
    keep = np.flatnonzero(np.isin(whole.free, near.free))
    assert np.allclose(Rn[near.free], Rw[near.free], rtol=1e-12, atol=1e-12 * np.abs(Rw).max())
    diff = Jn - Jw[keep][:, keep]
    assert abs(diff).max() <= 1e-12 * abs(Jw).max()
    x = _static_solve(near)
    u = near.split(x)["u"]
    from scipy.spatial import cKDTree

    tail = th_mesh.p[:, np.unique(th_mesh.t[:3, th_mesh.subdomains["tail"]])].T
    far = cKDTree(tail).query(near.doflocs.T)[0] > 0.1
    assert far.any() and np.all(u[:, far] == 0.0)
    assert np.abs(u[:, ~far]).max() > 0  # the mesh near the flag moves
    uA = u[:, near.nearest_dof((0.6, 0.2))]
    drag, lift = near.forces(x)
    r = REF["FSI1"]
    assert abs(uA[0] / r["ux"] - 1) < 0.05 and abs(uA[1] / r["uy"] - 1) < 0.05, uA
    assert abs(drag / r["drag"] - 1) < 0.05 and abs(lift / r["lift"] - 1) < 0.05, (drag, lift)
    assert near.min_det(x)["fluid"] > 0.5
    rem = _taylor_ratios(near, xr, hist)
    orders = [np.log2(rem[i][0] / rem[i + 1][0]) for i in range(2)]
    assert all(abs(p - 2.0) < 0.15 for p in orders), (orders, rem)


@pytest.mark.parametrize("radius", [-1.0, float("nan"), float("inf")])
def test_a_bad_mesh_motion_radius_is_refused(th_coarse, radius):
    from streamer.scene import SceneError

    with pytest.raises(ValueError, match="mesh_motion_radius"):
        FSIProblem(th_coarse, FluidModel(1000.0, 1.0), SolidModel.from_shear(1000.0, 0.5e6, 0.4),
                   mesh_motion_radius=radius)
    with pytest.raises(SceneError, match=r"numerics\.fsi\.mesh_motion_radius = .* is not allowed"):
        load_scene("standard", [f"numerics.fsi.mesh_motion_radius={radius}"])


def test_rigid_matches_steady_navier_stokes(th_coarse):
    """The fixed-mesh limit of the FSI residual is the stage-3 steady Navier–Stokes solver:
    two independent implementations give the same drag and lift on the same mesh (CFD1)."""
    from streamer.physics.flow import forces, solve_steady_ns

    pr = FSIProblem(th_coarse, FluidModel(1000.0, 1.0), None, InletProfile("parabolic", 0.2))
    x = _static_solve(pr)
    fs = solve_steady_ns(th_coarse, 1000.0, 1.0, inlet=("parabolic", 0.2), walls="no-slip",
                         reynolds_continuation=False, tol=1e-12, viscous_form="symmetric", intorder=4)
    d_ref, l_ref = forces(fs, ["head_surface", "tail_surface"])
    d, l = pr.forces(x)
    assert abs(d / d_ref - 1) < 1e-8 and abs(l / l_ref - 1) < 1e-7, (d, d_ref, l, l_ref)


def _csm_dynamic(mesh, dt, t_end, ramp=0.0, scheme="bdf2", rho_inf=0.5):
    """The flag from rest under gravity (switched on over ``ramp`` seconds)."""
    pr = FSIProblem(mesh, None, SolidModel.from_shear(1000.0, 0.5e6, 0.4, gravity=(0.0, -2.0),
                                                      gravity_ramp=ramp))
    st = State(0.0, np.zeros(pr.ndofs), dt)
    nw = NewtonSolver(tol=1e-10)
    for st in time_steps(pr, st, t_end, dt, newton=nw, scheme=scheme, rho_inf=rho_inf):
        pass
    return pr, st


@pytest.mark.parametrize("scheme, rho_inf", [("bdf2", None), ("generalized-alpha", 0.5),
                                             ("generalized-alpha", 0.0)])
def test_second_order_in_time(th_coarse, scheme, rho_inf):
    """Gravity switched on smoothly over 0.4 s (a smooth solution, so Δt is in the asymptotic
    range): the displacement at t = 0.4 s converges at order 2 ± 0.15 in Δt, measured in the
    max norm against a Δt/16 reference on the same mesh."""
    dts = [0.01, 0.005, 0.0025]
    xs = []
    for dt in dts + [0.01 / 16]:
        pr, st = _csm_dynamic(th_coarse, dt, 0.4, ramp=0.4, scheme=scheme, rho_inf=rho_inf)
        xs.append(pr.split(st.x)["u"])
    err = np.array([np.abs(x - xs[-1]).max() for x in xs[:-1]])
    p = np.polyfit(np.log(dts), np.log(err), 1)[0]
    rates = np.log2(err[:-1] / err[1:])
    assert abs(p - 2.0) < 0.15 and np.all(np.abs(rates - 2.0) < 0.15), (p, rates, err)


@pytest.mark.parametrize("scheme", ["bdf2", "generalized-alpha"])
def test_restart_equals_straight_run(th_coarse, scheme):
    """N steps, a checkpoint round trip of the state, N more steps = 2N straight steps."""
    pr, straight = _csm_dynamic(th_coarse, 0.01, 0.1, scheme=scheme)
    pr1, half = _csm_dynamic(th_coarse, 0.01, 0.05, scheme=scheme)
    resumed = State.from_arrays(half.to_arrays())
    for resumed in time_steps(pr1, resumed, 0.1, 0.01, newton=NewtonSolver(tol=1e-11),
                              scheme=scheme):
        pass
    assert resumed.step == straight.step
    scale = np.abs(straight.x).max()
    assert np.abs(resumed.x - straight.x).max() <= 1e-9 * scale


def test_fsi2_start_stays_stable(th_coarse):
    """FSI2 (heavy flag, Re 100) from rest with the inflow ramp: 0.4 s of steps, every Newton
    solve converges, the mesh stays valid and the flag starts to deflect downstream."""
    pr = FSIProblem(th_coarse, FluidModel(1000.0, 1.0), SolidModel.from_shear(10000.0, 0.5e6, 0.4),
                    InletProfile("parabolic", 1.0, 2.0))
    st = State(0.0, np.zeros(pr.ndofs), 0.01)
    dets = []
    for st in time_steps(pr, st, 0.4, 0.01, dt_min=0.01):
        dets.append(st.info["min_det_fluid"])
        assert st.info["converged"] and np.all(np.isfinite(st.x))
    assert min(dets) > 0.5
    assert np.abs(pr.split(st.x)["u"]).max() > 0  # the flag did move
    drag, _ = pr.forces(st.x)  # the fluid pushes the body downstream
    assert drag > 0


def test_step_failure_keeps_last_good_state(th_coarse):
    """A Newton solve that cannot converge ends in StepFailure with the diagnosis and the state."""
    pr = FSIProblem(th_coarse, FluidModel(1000.0, 1.0), SolidModel.from_shear(1000.0, 0.5e6, 0.4),
                    InletProfile("parabolic", 1.0, 0.0))
    st = State(0.0, np.zeros(pr.ndofs), 0.05)
    nw = NewtonSolver(maxit=1)  # one iteration can never meet the tolerance from rest
    with pytest.raises(StepFailure) as e:
        for st in time_steps(pr, st, 0.1, 0.05, dt_min=0.02, newton=nw):
            pass
    assert e.value.state.t == 0.0 and "last good state" in str(e.value)
    assert e.value.diagnosis["dt_tried"] == [0.05, 0.025]


def test_det_f_guard_stops_before_inversion(th_coarse):
    """A step whose mesh map would fall below the det F limit is retried and then refused, with a
    diagnosis that names the time, the element, where it is and the mechanism."""
    pr = FSIProblem(th_coarse, FluidModel(1000.0, 1.0), SolidModel.from_shear(1000.0, 0.5e6, 0.4),
                    InletProfile("parabolic", 1.0, 0.0), min_det=0.99999999)
    st = State(0.0, np.zeros(pr.ndofs), 0.01)
    with pytest.raises(StepFailure) as e:
        for st in time_steps(pr, st, 0.05, 0.01, dt_min=0.005):
            pass
    msg = str(e.value)
    assert "det F" in msg and "element" in msg and "(x, y)" in msg and "t = 0 s" in msg
    assert "mesh-motion extension" in msg or "solid is compressed" in msg
    assert e.value.state.t == 0.0  # the last good state is kept


def test_predictor_is_exact_for_a_quadratic_path_and_falls_back_to_linear():
    """x(t) = a + b t + c t²: with its slope at t_n the predictor lands on x(t_n + Δt) exactly
    (any steps); without a slope (a resumed old checkpoint) it extrapolates linearly."""
    from streamer.solvers.stepping import predict

    a, b, c = np.array([1.0, -2.0]), np.array([0.5, 3.0]), np.array([-4.0, 7.0])
    x = lambda t: a + b * t + c * t * t  # noqa: E731
    t_prev, t_n, dt = 0.3, 0.35, 0.08
    st = State(t_n, x(t_n), t_n - t_prev, 5, (t_prev, x(t_prev)))
    st.hist = {"c0": 2.0, "xh": (b + 2 * c * t_n) - 2.0 * x(t_n)}  # c0 x + xh = the slope
    np.testing.assert_allclose(predict(st, dt), x(t_n + dt), rtol=0, atol=1e-12)
    st.hist = None
    lin = x(t_n) + (x(t_n) - x(t_prev)) * dt / (t_n - t_prev)
    np.testing.assert_allclose(predict(st, dt), lin, rtol=0, atol=1e-12)
    assert np.abs(lin - x(t_n + dt)).max() > 1e-3  # the linear guess is not exact here


def test_a_checkpointed_state_keeps_its_slope():
    st = State(0.2, np.arange(3.0), 0.01, 4, (0.19, np.zeros(3)))
    st.hist = {"c0": 150.0, "xh": np.array([1.0, -1.0, 2.0])}
    back = State.from_arrays(st.to_arrays())
    slope = lambda s: s.hist["c0"] * s.x + s.hist["xh"]  # noqa: E731
    np.testing.assert_array_equal(slope(back), slope(st))


def _extended_min_det(by: str, chi: float, tip: float) -> float:
    """Smallest det(I + ∇u) of the coarse FSI2 mesh with the flag bent as a cantilever to ``tip``
    and the fluid mesh moved by the stiffened extension (``verification.mesh_motion``)."""
    from verification.mesh_motion import COARSE, CantileverExtension

    return CantileverExtension(COARSE, by, chi).min_det(tip)


def test_distance_stiffening_carries_the_fsi2_deflection_that_area_stiffening_cannot():
    """At Turek–Hron FSI2's tip amplitude (0.0816 m) the default stiffening (small elements
    stiffer) inverts elements at the flag's tip corners; stiffening by nearness to the flag
    (the FSI2 scene's choice) keeps every element above the runs' det F limit."""
    tip = 0.0816
    assert _extended_min_det("area", 1.0, tip) < 0
    fsi2 = load_scene("turek-hron-fsi2").numerics
    assert fsi2.mesh_stiffening_by == "distance"
    assert _extended_min_det("distance", fsi2.mesh_stiffening, tip) > fsi2.min_det
