"""Linear stability (streamer.stability): eigenvalues of M dx/dt = L x about a steady state.

(a) problems whose eigenvalues are known exactly (a differential-algebraic saddle-point system,
the P1 Laplacian's generalised eigenproblem); the mass matrix taken from the time terms equals the
residual's own dependence on the time derivative; (b) a confined cylinder above its critical
Reynolds number: the eigenvalue is the growth rate and frequency a time run from a small kick
shows; (c) the Hopf point of the confined cylinder at blockage 0.2 against Sahin & Owens (2004).
"""

import numpy as np
import pytest
import scipy.sparse as sp

from streamer import stability as st


def _saddle_point(m=40, p=10, seed=0):
    """M = diag(I_m, 0_p), L = [[A, Bᵀ], [B, 0]]: an index-2 DAE like incompressible flow. Its
    finite eigenvalues are those of A compressed to ker B: with an orthogonal Q whose first m − p
    columns span ker B and A = Q T Qᵀ (T block upper triangular), the eigenvalues of T's leading
    (m − p) block, chosen here."""
    rng = np.random.default_rng(seed)
    Q, _ = np.linalg.qr(rng.standard_normal((m, m)))
    k = m - p
    wanted = []
    T = np.triu(rng.standard_normal((m, m)), 1) * 0.3  # upper triangular: block triangular too
    for j in range(0, k, 2):  # 2×2 diagonal blocks [[γ, −ω], [ω, γ]]: σ = γ ± iω
        g, w = 1.0 - 0.5 * j, 3.0 + j
        T[j:j + 2, j:j + 2] = [[g, -w], [w, g]]
        wanted += [complex(g, w), complex(g, -w)]
    T[k:, k:] += np.diag(rng.uniform(1, 2, p))
    A = Q @ T @ Q.T
    B = Q[:, k:].T
    L = sp.bmat([[sp.csr_matrix(A), sp.csr_matrix(B.T)], [sp.csr_matrix(B), None]], format="csr")
    M = sp.block_diag([sp.identity(m), sp.csr_matrix((p, p))], format="csr")
    return L, M, np.array(sorted(wanted, key=lambda s: -s.real))


def test_a_saddle_point_dae_has_the_eigenvalues_of_its_constrained_part():
    L, M, wanted = _saddle_point()
    ep = st.leading_eigenpairs(L, M, shift=0.5, k=8)
    # the 8 nearest 0.5 of the chosen ones (distance |σ − 0.5|)
    near = wanted[np.argsort(np.abs(wanted - 0.5))[:8]]
    got = np.sort_complex(ep.values)
    assert np.allclose(got, np.sort_complex(near), rtol=0, atol=1e-9), (got, near)
    assert np.all(ep.relative_residuals < 1e-10)
    # the infinite eigenvalues (M v = 0) never appear: all returned ones are finite and wanted
    assert np.all(np.isfinite(ep.values))
    i = ep.leading()
    assert ep.values[i].imag > 0 and ep.values[i].real == pytest.approx(max(near.real))


def test_the_p1_laplacian_generalised_eigenvalues_are_the_discrete_formula():
    """−K v = σ M v for u'' on (0, 1), u(0) = u(1) = 0, n interior P1 nodes (h = 1/(n+1)):
    σ_k = −(6/h²)(1 − cos kπh)/(2 + cos kπh), exactly (the discrete sine modes)."""
    n = 60
    h = 1.0 / (n + 1)
    K = sp.diags([-np.ones(n - 1), 2 * np.ones(n), -np.ones(n - 1)], [-1, 0, 1]) / h
    M = sp.diags([np.ones(n - 1), 4 * np.ones(n), np.ones(n - 1)], [-1, 0, 1]) * (h / 6)
    ep = st.leading_eigenpairs(-K, M, shift=0.0, k=5)
    kk = np.arange(1, 6)
    exact = -(6 / h**2) * (1 - np.cos(kk * np.pi * h)) / (2 + np.cos(kk * np.pi * h))
    assert np.allclose(np.sort(ep.values.real)[::-1], exact, rtol=1e-11)
    assert np.max(np.abs(ep.values.imag)) < 1e-9 * np.max(np.abs(exact))
    assert ep.growth_rates[0] == pytest.approx(exact[0], rel=1e-11)  # sorted by growth rate


def test_bdf_multiplier_is_the_scheme_applied_to_the_scalar_mode():
    """z of BDF2 satisfies the scheme's recurrence on x' = σ x exactly, and log z/Δt → σ as Δt²."""
    sigma, dt = complex(-0.3, 5.0), 0.02
    z = st.bdf_multiplier(sigma, dt)
    assert abs((3 * z * z - 4 * z + 1) / (2 * dt) - sigma * z * z) < 1e-12
    e1 = abs(st.discrete_eigenvalue(sigma, dt) - sigma)
    e2 = abs(st.discrete_eigenvalue(sigma, dt / 2) - sigma)
    assert e1 / e2 == pytest.approx(4.0, rel=0.02)
    assert st.bdf_multiplier(sigma, dt, "bdf1") == pytest.approx(1 / (1 - sigma * dt))


def test_fit_modes_recovers_a_sum_of_damped_oscillations():
    dt = 0.01
    t = np.arange(400) * dt
    y = 1e-3 * np.exp(0.7 * t) * np.cos(11.0 * t + 0.3) + 5e-3 * np.exp(-2.0 * t) * np.cos(4.0 * t)
    s = st.fit_modes(y, dt, order=4)
    assert np.min(np.abs(s - complex(0.7, 11.0))) < 1e-8
    assert np.min(np.abs(s - complex(-2.0, 4.0))) < 1e-8


# ---------------------------------------------------------------------- the mass matrix
@pytest.fixture(scope="module")
def th_coarse():
    from streamer.geometry import StreamerGeometry, build_mesh

    return build_mesh(StreamerGeometry.turek_hron(), interface_size=0.02, biofilm_size=0.02,
                      far_size=0.08, order=2)


@pytest.mark.parametrize("moving", [False, True])
def test_the_mass_matrix_is_the_residuals_dependence_on_the_time_derivative(th_coarse, moving):
    """M d = R(x, ẋ = d) − R(x, ẋ = 0) on the free rows, for any state x (the time derivative
    enters the residual linearly): the matrix taken from the Jacobian is the time terms'."""
    from streamer.physics.fsi import FluidModel, FSIProblem, InletProfile, SolidModel

    solid = SolidModel.from_shear(1000.0, 0.5e6, 0.4) if moving else None
    pr = FSIProblem(th_coarse, FluidModel(1000.0, 1.0), solid, InletProfile("parabolic", 1.0))
    rng = np.random.default_rng(3)
    x = pr.apply_dirichlet(np.zeros(pr.ndofs), None)
    x[pr.free] = 0.3 * rng.standard_normal(pr.free.size)
    if moving:  # a small displacement, so that the mesh map is valid (J > 0) and F ≠ I matters
        x[2 * pr.N2: 4 * pr.N2] *= 1e-3
    L, M = st.fsi_operators(pr, x)
    d = np.zeros(pr.ndofs)
    d[pr.free] = rng.standard_normal(pr.free.size)
    r0 = pr.residual(x, None, {"c0": 0.0, "xh": np.zeros(pr.ndofs)})
    r1 = pr.residual(x, None, {"c0": 0.0, "xh": d})
    want = (r1 - r0)[pr.free]
    got = M @ d[pr.free]
    # round-off of the residual difference: ε times the size of the terms that cancel
    scale = np.max(np.abs(r0)) + np.max(np.abs(r1))
    assert np.max(np.abs(got - want)) <= 1e-12 * scale + 1e-10 * np.max(np.abs(want))
    assert np.max(np.abs(want)) > 1e3 * 1e-12 * scale  # the check is not trivially met
    if moving:  # the ALE term −ρ J ∇v F⁻¹ ∂_t u couples the velocity rows to the displacement
        u_cols = np.isin(pr.free, np.arange(2 * pr.N2, 4 * pr.N2))
        assert abs(M[:, u_cols]).max() > 0


def test_the_navier_stokes_mass_matrix_is_the_fsi_rigid_one(th_coarse):
    """The stage-3 steady solver's ρ ∫ u·v (assembled as a form) equals the mass matrix the
    rigid-body time terms give on the same mesh and unknowns (two implementations)."""
    from streamer.physics.flow import SteadyNavierStokes
    from streamer.physics.fsi import FluidModel, FSIProblem, InletProfile

    pr = FSIProblem(th_coarse, FluidModel(1000.0, 1.0), None, InletProfile("parabolic", 0.2))
    ns = SteadyNavierStokes(th_coarse, 1000.0, 1.0, inlet=("parabolic", 0.2), walls="no-slip",
                            viscous_form="symmetric", intorder=4)
    x = pr.apply_dirichlet(np.zeros(pr.ndofs), None)
    _, Mf = st.fsi_operators(pr, x)
    _, Mn = st.navier_stokes_operators(ns, ns.lift_bc(np.zeros(ns.Nu + ns.Np), 1.0))
    common = np.intersect1d(pr.free, ns.free)
    a = np.searchsorted(pr.free, common)
    b = np.searchsorted(ns.free, common)
    D = (Mf[a][:, a] - Mn[b][:, b]).tocoo()
    assert common.size > 0.9 * pr.free.size
    assert np.max(np.abs(D.data), initial=0.0) <= 1e-10 * abs(Mn).max()


# ---------------------------------------------------------------------- the cylinder
def test_the_eigenvalue_is_the_growth_a_time_run_from_a_kick_shows():
    """A confined cylinder (blockage 0.2, Re 90 > Re_c ≈ 69): its steady flow, kicked by 1e-6 of the
    inflow speed, grows in a BDF2 run at the rate and frequency of the leading eigenvalue. A
    run with step Δt sees the mode through the scheme: log z/Δt with z the BDF2 multiplier of σ
    (:func:`discrete_eigenvalue`), which must match the fit up to the transients and the
    nonlinearity (both ≪ 1e-3 at this amplitude); σ itself differs from the fit by the scheme's
    own error, O((|σ|Δt)²)."""
    from verification.stability_study import confined_cylinder, kick_run, leading_mode, steady_state

    pr = confined_cylinder(re_max=90.0, h=0.8, upstream=4.0, downstream=12.0)
    x = steady_state(pr)
    ep = leading_mode(pr, x, shift=1j * 2 * np.pi * 0.16)
    sigma = ep.values[ep.leading()]
    assert sigma.real > 0  # above the Hopf point
    run = kick_run(pr, x, sigma, steps_per_period=50, periods=12)
    fit, dt = run["fitted"], run["dt"]
    pred = st.discrete_eigenvalue(sigma, dt)
    assert abs(fit - pred) < 1e-3 * abs(sigma), (fit, pred, sigma)
    scheme_error = abs(pred - sigma)
    assert abs(fit - sigma) < 1.5 * scheme_error + 1e-3 * abs(sigma)
    # "within a few %": growth rate and frequency of the run against the eigenvalue's
    assert abs(fit.real / sigma.real - 1) < 0.03 and abs(fit.imag / sigma.imag - 1) < 0.01


def test_the_hopf_point_of_the_confined_cylinder_is_sahin_and_owens():
    """Blockage D/H = 0.2, Poiseuille inflow, no-slip walls: the steady symmetric flow loses
    stability at Re_c = U_max D/ν = 69.4 (Sahin & Owens 2004, Phys. Fluids 16, 1305, their
    linear stability analysis). Mesh h = 0.5 D
    far, 4 D upstream, 12 D downstream: 69.34 here; the study's refinement (h = 0.5, 0.35, 0.25:
    69.34, 69.24, 69.21; 8 D / 30 D: +0.13) puts our mesh and domain error below 0.4 %, so 1 %
    leaves room for the reference's own (unstated) discretisation error only."""
    from verification.stability_study import hopf_confined_cylinder

    res = hopf_confined_cylinder(h=0.5, upstream=4.0, downstream=12.0)
    assert abs(res["re_c"] / 69.4 - 1) < 0.01, res
    # the critical mode is the oscillating wake mode: St = f D / U_max ≈ 0.157 at this blockage
    assert 0.14 < res["strouhal_max"] < 0.17, res


def test_the_coupled_eigenvalue_is_the_growth_of_a_kicked_fsi_run():
    """The coupled ALE FSI problem (the standard streamer at u0 = 0.4 m/s on a coarse 80 µm mesh,
    linearised about its static equilibrium): its one unstable mode (f ≈ 194 Hz) is what a BDF2
    run of the nonlinear FSI problem from a kick of 1e-6 u0 grows at, once seen through the scheme
    (:func:`discrete_eigenvalue`): growth within 1 % of γ, frequency within 1e-5. So the raw
    difference between the run's growth and γ is the scheme's own damping (BDF2 at 50 steps per
    period: −0.75 1/s of γ ≈ 11 1/s, i.e. −7 %; the frequency −0.5 %) and nothing else."""
    from verification.stability_study import kick_run, streamer_case

    model, x = streamer_case("fsi", 8e-5, 0.4)
    pr = model.problem
    L, M = st.fsi_operators(pr, x)
    ep = st.leading_eigenpairs(L, M, shift=1j * 2 * np.pi * 195.0, k=4)
    sigma = ep.values[ep.leading()]
    assert sigma.real > 0 and 150 < sigma.imag / (2 * np.pi) < 250, sigma
    run = kick_run(pr, x, sigma, steps_per_period=50, periods=12)
    fit, pred = run["fitted"], st.discrete_eigenvalue(sigma, run["dt"])
    assert abs(fit.real - pred.real) < 0.01 * sigma.real, (fit, pred, sigma)
    assert abs(fit.imag / pred.imag - 1) < 1e-5, (fit, pred)


def test_the_stage3_navier_stokes_operators_give_the_fsi_rigid_spectrum(th_coarse):
    """Two implementations of the linearised fixed-mesh flow — the stage-3 steady solver's exact
    Newton Jacobian with its ρ ∫ u·v, and the FSI residual's rigid limit with the mass of its time
    terms — have the same leading eigenvalues about the same steady flow (CFD1, Re 20)."""
    from streamer.physics.flow import solve_steady_ns
    from streamer.physics.fsi import FluidModel, FSIProblem, InletProfile
    from verification.stability_study import steady_state

    pr = FSIProblem(th_coarse, FluidModel(1000.0, 1.0), None, InletProfile("parabolic", 0.2))
    x = steady_state(pr)
    fs = solve_steady_ns(th_coarse, 1000.0, 1.0, inlet=("parabolic", 0.2), walls="no-slip",
                         reynolds_continuation=False, tol=1e-12, viscous_form="symmetric", intorder=4)
    a = st.leading_eigenpairs(*st.fsi_operators(pr, x), shift=0.0, k=6)
    b = st.leading_eigenpairs(*st.navier_stokes_operators(fs.problem, fs.x), shift=0.0, k=6)
    assert np.all(a.growth_rates < 0)  # CFD1 is steady
    assert np.allclose(np.sort_complex(a.values), np.sort_complex(b.values), rtol=1e-7, atol=0), (a.values, b.values)
