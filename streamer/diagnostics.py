"""Diagnostics: consistent boundary fluxes, uptake, effectiveness, global balance.

The flux through a boundary is taken *variationally*: the residual of the discrete equation,
tested with the basis functions of the boundary DOFs, is the weak form's boundary integral
∫_Γ D ∂c/∂n φ_i ds. It converges at the rate of the field itself (not one order lower like the
differentiated ∂c_h/∂n) and it satisfies the discrete global balance exactly.

Global balance with convection (:func:`global_balance`)
-------------------------------------------------------
What enters through the inlet, minus what leaves through the outlet (and the other boundaries),
minus the uptake. Each boundary's net flux into the domain is its convective part
−∮ c_h b_h·n ds (a boundary integral of the FE fields) plus its diffusive part, the residual
r_i = ∫ (b·∇c_h) φ_i + D∇c_h·∇φ_i + R(c_h)φ_i + (SUPG and crosswind terms) summed over the
boundary's DOFs (each DOF counted once, for the first boundary listed). Summing r over *all*
DOFs, the basis functions add up to 1, so every term tested with ∇φ_i drops — diffusion, the
whole SUPG part τ(...)b·∇φ_i, the crosswind term — and what is left is ∫ b·∇c_h + uptake
− sources. With ∫ b·∇c_h = ∮ c_h b·n − ∫ c_h ∇·b_h this gives the identity

    inflow − outflow − uptake = −∫ c_h ∇·b_h dx − Σ_{i off the boundaries} r_i,

so the balance closes to the algebraic residual of the solve (Newton's tolerance) exactly when
∫ c_h ∇·b_h = 0, and it fails, by an amount this module reports separately, where that is not
so: the convective form b·∇c conserves mass only for a divergence-free velocity. Two things the
identity also shows. (i) The SUPG terms must be in the boundary residual: they sum to zero over
all DOFs, not over the interior ones, so a Galerkin-only boundary flux leaves their inlet part
as an imbalance. (ii) A pointwise flux ∫ D ∂c_h/∂n ds is not the weak form's boundary term and
closes the balance only up to its own discretisation error. For Taylor–Hood velocities
∫ q ∇·u_h = 0 for every continuous P1 q: a P1 concentration on the same mesh is such a q and
its balance closes to round-off; a P2 concentration is not, and ∫ c_h ∇·u_h is then the
scheme's conservation defect (stage 3 reports it per mesh level).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Sequence

import numpy as np
from skfem import BilinearForm, FacetBasis, asm
from skfem.helpers import dot, grad


def boundary_nodal_flux(problem, c: np.ndarray, boundary: str, dcdt: np.ndarray | None = None,
                        t: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """(DOFs, nodal fluxes [mol s⁻¹ per unit depth]) *into* the domain through ``boundary``."""
    r = problem.residual(c, t)
    if dcdt is not None:
        r = r + problem.mass_matrix() @ dcdt
    dofs = problem.basis.get_dofs(boundary).all()
    return dofs, r[dofs]


def boundary_flux(problem, c, boundary, dcdt=None, t=0.0) -> float:
    """Total flux into the domain through ``boundary`` [mol s⁻¹ (per m of depth in 2D,
    per m² of surface in 1D)]."""
    return float(np.sum(boundary_nodal_flux(problem, c, boundary, dcdt, t)[1]))


def boundary_measure(mesh, boundary: str) -> float:
    """Length (2D) of a boundary [m]; 1.0 for a point boundary in 1D."""
    if mesh.dim() == 1:
        return float(len(mesh.boundaries[boundary]))
    fb = FacetBasis(mesh, _p1(mesh), facets=mesh.boundaries[boundary])
    return float(np.sum(fb.dx))


def local_flux_density(problem, c, boundary, dcdt=None, t=0.0) -> tuple[np.ndarray, np.ndarray]:
    """Flux density j(s) [mol m⁻² s⁻¹] at the boundary DOFs: M_Γ j = nodal fluxes.

    Solving with the boundary mass matrix turns the nodal fluxes (integrals against φ_i) into a
    pointwise density in the same finite-element space (2D only).
    """
    from scipy.sparse.linalg import spsolve

    dofs, q = boundary_nodal_flux(problem, c, boundary, dcdt, t)
    fb = FacetBasis(problem.mesh, problem.element, facets=problem.mesh.boundaries[boundary],
                    intorder=2 * problem.order + 1)
    Mg = asm(BilinearForm(lambda u, v, w: u * v), fb).tocsr()[dofs][:, dofs]
    return dofs, spsolve(Mg.tocsc(), q)


def quadrature_values(basis, c: np.ndarray) -> np.ndarray:
    """The scalar FE field with DOFs ``c`` at the quadrature points of ``basis`` (a cell or facet
    basis): array (elements or facets, points). Equal to ``basis.interpolate(c).value``, by one
    sparse product with an operator built once per basis and kept on it (the diagnostics
    evaluate the same bases every step, and a replayed phase's every period)."""
    op = basis.__dict__.get("_quadrature_values_operator")
    if op is None:
        import scipy.sparse as sp

        phi = np.stack([np.asarray(basis.basis[i][0].value) for i in range(basis.Nbfun)])
        n_el, n_qp = phi.shape[1:]
        rows = np.broadcast_to(np.arange(n_el * n_qp).reshape(1, n_el, n_qp), phi.shape)
        cols = np.broadcast_to(np.asarray(basis.element_dofs)[:, :, None], phi.shape)
        op = (sp.csr_matrix((phi.ravel(), (rows.ravel(), cols.ravel())),
                            shape=(n_el * n_qp, basis.N)), (n_el, n_qp))
        basis.__dict__["_quadrature_values_operator"] = op
    Q, shape = op
    return (Q @ np.asarray(c, dtype=float)).reshape(shape)


def uptake(problem, c: np.ndarray) -> float:
    """Total uptake ∫_Ω χ R(c) dx [mol s⁻¹ (per m depth in 2D, per m² in 1D)], with the same
    quadrature as the discrete equation (so the balance is exact at convergence)."""
    if not problem.kinetics.active:
        return 0.0
    if problem.lumped_reaction:
        return float(problem._lumped @ problem.kinetics(c))
    cq = quadrature_values(problem.basis, c)
    return float(np.sum(problem._chi * problem.kinetics(cq) * problem.basis.dx))


def reactive_measure(problem) -> float:
    """Area (2D) / length (1D) of the reactive elements [m² or m]."""
    return float(np.sum(problem._chi * problem.basis.dx))


def field_minimum(problem, c: np.ndarray) -> float:
    """Minimum of c over the DOFs [mol m⁻³]."""
    return float(np.min(c))


def _p1(mesh):
    from .physics.transport import lagrange_element

    return lagrange_element(mesh, 1)


# ----------------------------------------------------------------------------- Sherwood numbers
def interface_nodal_flux(problem, c: np.ndarray, interface_facets: np.ndarray,
                         biofilm_elements: np.ndarray, dcdt: np.ndarray | None = None,
                         t: float = 0.0, residual: np.ndarray | None = None
                         ) -> tuple[np.ndarray, np.ndarray]:
    """(DOFs, nodal fluxes [mol m⁻¹ s⁻¹]) *into the biofilm* across the fluid–biofilm interface.

    Variationally consistent: q_i = r_B,i − r_i, with r the residual of the whole problem and
    r_B that of the biofilm elements only (diffusion + uptake), both tested with the interface
    basis function φ_i. At a converged free interface node r_i = 0 and q_i = r_B,i (what the
    biofilm takes up through φ_i's share of Γ); on a Dirichlet (fixed-concentration) surface
    q_i = −r_F,i, the fluid-side flux. Summed over Γ, q equals the total uptake.

    Unsteady (``dcdt`` [mol m⁻³ s⁻¹], the nodal time derivative): both residuals include their
    storage term (the biofilm's Galerkin mass; the whole problem's mass with its SUPG part), so
    q is what enters the biofilm, part of which it stores.

    ``residual``: the whole problem's discrete residual at ``c`` on every DOF, when the scheme
    that solved it is not ``problem``'s own (the conservative moving-mesh form keeps it).
    """
    basis = problem.basis
    dofs = basis.get_dofs(interface_facets).all()
    KB, MB = _biofilm_operators(problem, biofilm_elements)
    rB = KB @ c + problem.reaction(c, jacobian=False)[0]
    r = None if residual is None else np.asarray(residual)
    if r is None:
        r = problem.residual(c, t, dcdt)
        if dcdt is not None:
            r = r + problem.mass_matrix() @ dcdt
    if dcdt is not None:
        rB = rB + MB @ dcdt
    return dofs, rB[dofs] - r[dofs]


def _cache(problem) -> dict:
    """Operators of a problem that the diagnostics reuse (a replayed phase's problem is sampled
    every period: its facet bases and biofilm matrices are built once)."""
    return problem.__dict__.setdefault("_op_cache", {})


def _biofilm_operators(problem, biofilm_elements: np.ndarray):
    """(diffusion, mass) matrices of the biofilm elements only (full DOF numbering)."""
    from skfem import Basis

    key = ("biofilm_operators", hash(np.asarray(biofilm_elements).tobytes()))
    cache = _cache(problem)
    if key not in cache:
        bB = Basis(problem.mesh, problem.element, quadrature=problem.basis.quadrature,
                   elements=biofilm_elements)

        @BilinearForm
        def diffusion(u, v, w):
            return w["D"] * dot(grad(u), grad(v))

        cache[key] = (asm(diffusion, bB, D=problem._D[biofilm_elements]).tocsr(),
                      asm(BilinearForm(lambda u, v, w: u * v), bB).tocsr())
    return cache[key]


def facet_mass(problem, facets: np.ndarray) -> "object":
    """Boundary mass matrix ∫_Γ u v ds on ``facets`` (full DOF numbering, CSR)."""
    key = ("facet_mass", hash(np.asarray(facets).tobytes()))
    cache = _cache(problem)
    if key not in cache:
        fb = FacetBasis(problem.mesh, problem.element, facets=facets, intorder=2 * problem.order + 2)
        cache[key] = asm(BilinearForm(lambda u, v, w: u * v), fb).tocsr()
    return cache[key]


def sherwood(problem, c: np.ndarray, surfaces: dict[str, np.ndarray], biofilm_elements: np.ndarray,
             length: float, diffusivity: float, c_bulk: float, dcdt: np.ndarray | None = None,
             t: float = 0.0, residual: np.ndarray | None = None) -> dict:
    """Local and mean Sherwood numbers on the biofilm surface (paper Eqs. 4–6).

    Sh(s) = L0 j(s) / (D (c0 − c(s))), with j the consistent flux density into the biofilm
    (nodal fluxes → density with the boundary mass matrix), and Sh̄ = ∫ Sh ds / ∫ ds on each
    named surface and on their union.

    Parameters
    ----------
    surfaces : name → facet indices (e.g. {"head": Γ_H, "tail": Γ_FSI})
    biofilm_elements : indices of the biofilm elements
    length : L0 [m] (the head diameter d); diffusivity : D [m² s⁻¹]; c_bulk : c0 [mol m⁻³]
    dcdt : nodal ∂c/∂t of an unsteady solution (the flux then comes from the unsteady residual)

    Returns
    -------
    dict with ``Sh_mean`` (over all surfaces), ``Sh_<name>`` per surface, ``uptake_interface``
    (Σ q [mol m⁻¹ s⁻¹]), ``perimeter`` [m] and, per DOF of Γ, ``dofs``, ``j`` [mol m⁻² s⁻¹],
    ``c_surface`` [mol m⁻³] and ``Sh``.
    """
    from scipy.sparse.linalg import spsolve

    facets = np.unique(np.concatenate([np.asarray(f) for f in surfaces.values() if len(f)]))
    dofs, q = interface_nodal_flux(problem, c, facets, biofilm_elements, dcdt, t, residual)
    Mg = facet_mass(problem, facets)
    j = spsolve(Mg[dofs][:, dofs].tocsc(), q)
    cs = c[dofs]
    Sh = length * j / (diffusivity * (c_bulk - cs))
    out = {"dofs": dofs, "j": j, "c_surface": cs, "Sh": Sh, "uptake_interface": float(q.sum())}
    full = np.zeros(problem.ndofs)
    full[dofs] = Sh
    ones = np.zeros(problem.ndofs)
    ones[dofs] = 1.0
    out["perimeter"] = float(ones @ (Mg @ ones))
    out["Sh_mean"] = float(ones @ (Mg @ full)) / out["perimeter"]
    for name, f in surfaces.items():
        if len(f) == 0:
            continue
        M = facet_mass(problem, np.asarray(f))
        out[f"Sh_{name}"] = float(ones @ (M @ full)) / float(ones @ (M @ ones))
    return out


def perimeter_coordinate(mesh, facets: np.ndarray, points: np.ndarray, start: np.ndarray,
                         clockwise: bool = True) -> np.ndarray:
    """Arc length s [m] along a closed facet loop, from the vertex nearest ``start``.

    ``points`` (2, n) are positions on the loop (DOF locations); each gets the s of its nearest
    point on the chained polygon of facet vertices. ``clockwise``: the paper's direction in
    Fig. 5 (from the front stagnation point over the top of the head towards the tip).
    """
    f = mesh.facets[:, facets]
    nbr: dict[int, list[int]] = {}
    for a, b in f.T:
        nbr.setdefault(int(a), []).append(int(b))
        nbr.setdefault(int(b), []).append(int(a))
    verts = np.array(sorted(nbr))
    v0 = int(verts[np.argmin(np.linalg.norm(mesh.p[:, verts] - start[:, None], axis=0))])
    # first step: the neighbour that goes up (clockwise from the front point = increasing y)
    cand = nbr[v0]
    up = max(cand, key=lambda v: mesh.p[1, v]) if clockwise else min(cand, key=lambda v: mesh.p[1, v])
    loop = [v0, up]
    while True:
        nxt = [v for v in nbr[loop[-1]] if v != loop[-2]]
        if not nxt or nxt[0] == v0:
            break
        loop.append(nxt[0])
        if len(loop) > len(verts) + 1:
            raise ValueError("perimeter_coordinate: the facets do not form one closed loop")
    P = mesh.p[:, loop + [v0]]
    seg = np.diff(P, axis=1)
    L = np.linalg.norm(seg, axis=0)
    s0 = np.concatenate([[0.0], np.cumsum(L)])
    # project every point on every segment, keep the nearest
    d = points[:, :, None] - P[:, None, :-1]  # (2, n, m)
    t = np.clip(np.einsum("inm,im->nm", d, seg) / np.maximum(L**2, 1e-300), 0.0, 1.0)
    proj = P[:, None, :-1] + t[None] * seg[:, None, :]
    dist = np.linalg.norm(points[:, :, None] - proj, axis=0)
    k = np.argmin(dist, axis=1)
    return s0[k] + t[np.arange(points.shape[1]), k] * L[k]


# ----------------------------------------------------------------------------- wall shear
def wall_shear(flow, facets: np.ndarray, intorder: int = 4) -> dict:
    """Tangential wall shear stress τ_w = μ t·(∇u) ν on a no-slip body boundary [Pa].

    Evaluated on the fluid side of ``facets`` (an interface oriented towards the body, as
    :func:`streamer.geometry.build_mesh` tags Γ), at the facet quadrature points: ν is the unit
    normal into the fluid and t = (ν_y, −ν_x) the tangent of a clockwise walk round the body (from
    the front stagnation point over the top). Where the flow along the top runs downstream,
    τ_w > 0; a sign change marks separation (+ → −) or reattachment (− → +).

    Parameters
    ----------
    flow : a :class:`streamer.physics.flow.FlowSolution` (P2 velocity on the whole mesh, μ)
    facets : the body's boundary facets (an ``OrientedBoundary`` whose orientation selects the
        body's elements)

    Returns
    -------
    dict with ``x`` (2, n) points [m], ``tau`` (n,) [Pa], ``normal`` (2, n) (ν, into the fluid)
    and ``weights`` (n,) [m] (quadrature weights: ∫_Γ g ds ≈ Σ g·weights), flattened over facets
    and quadrature points.
    """
    from skfem import ElementTriP2, ElementVector

    fb = FacetBasis(flow.mesh, ElementVector(ElementTriP2()), facets=facets, side=1, intorder=intorder)
    G = fb.interpolate(flow.u).grad  # (2, 2, nf, nq): ∂u_i/∂x_j
    nu = np.asarray(fb.normals)  # out of the body's element = into the fluid
    t = np.array([nu[1], -nu[0]])
    tau = flow.mu * np.einsum("inq,ijnq,jnq->nq", t, G, nu)
    x = np.asarray(fb.global_coordinates())
    return {"x": x.reshape(2, -1), "tau": tau.ravel(), "normal": nu.reshape(2, -1),
            "weights": np.asarray(fb.dx).ravel()}


def sign_changes(s: np.ndarray, values: np.ndarray) -> list[tuple[float, str]]:
    """Where ``values`` (sampled at increasing ``s``) change sign, by linear interpolation.

    Returns a list of ``(s_0, kind)`` with kind ``"+-"`` (positive before, negative after) or
    ``"-+"``; exact zeros are skipped over (a change is counted between the nonzero samples on
    either side).
    """
    s = np.asarray(s, dtype=float)
    v = np.asarray(values, dtype=float)
    nz = np.nonzero(v != 0.0)[0]
    out = []
    for i, j in zip(nz[:-1], nz[1:]):
        if (v[i] > 0) != (v[j] > 0):
            s0 = s[i] + (s[j] - s[i]) * v[i] / (v[i] - v[j])
            out.append((float(s0), "+-" if v[i] > 0 else "-+"))
    return out


# ----------------------------------------------------------------------------- global balance
@dataclass(frozen=True)
class GlobalBalance:
    """Global substrate balance of a steady convection–diffusion–uptake solution.

    All fluxes [mol s⁻¹ per m of depth in 2D], positive *into* the domain.

    Attributes
    ----------
    boundary_flux : net flux into the domain through each boundary (convective + diffusive)
    convective : its convective part −∮ c_h b_h·n ds
    diffusive : its diffusive part (residual-based, variationally consistent)
    uptake : what the domain consumes (∫ χ R(c_h), or the flux into a fixed-concentration sink)
    source : ∫ f (manufactured sources; 0 otherwise)
    imbalance : Σ boundary_flux + source − uptake − storage_rate (inlet − outlet − uptake − dS/dt)
    relative : imbalance / uptake
    divergence_term : −∫ c_h ∇·b_h dx, the part of the imbalance the convective form does not
        conserve (module docstring)
    solver_term : −Σ r_i over the DOFs off the boundaries and sinks (the algebraic residual)
    """

    boundary_flux: dict[str, float]
    convective: dict[str, float]
    diffusive: dict[str, float]
    uptake: float
    source: float
    imbalance: float
    relative: float
    divergence_term: float
    solver_term: float

    def as_dict(self) -> dict:
        """Plain dict (JSON-friendly), with the units."""
        return asdict(self) | {"units": "mol m^-1 s^-1"}


def global_balance(problem, c: np.ndarray, velocity: np.ndarray, boundaries: Sequence[str],
                   uptake_total: float | None = None, sink_dofs: np.ndarray | None = None,
                   velocity_element=None, t: float = 0.0, dcdt: np.ndarray | None = None,
                   storage_rate: float = 0.0, residual: np.ndarray | None = None) -> GlobalBalance:
    """Inlet − outlet − uptake of a steady solution, each a consistent integral (2D).

    Parameters
    ----------
    problem : the :class:`~streamer.physics.transport.TransportProblem` that ``c`` solves
    c : nodal concentrations [mol m⁻³]
    velocity : DOFs of the velocity field b_h [m s⁻¹] the problem was assembled with (a vector
        finite-element field on the same mesh, ``velocity_element``: P2 by default, as the flow)
    boundaries : every boundary of the domain, the inflow first (a DOF on two of them counts
        for the first)
    uptake_total : what the domain consumes [mol m⁻¹ s⁻¹]; default ∫ χ R(c_h) (:func:`uptake`)
    sink_dofs : DOFs inside the domain where a Dirichlet condition takes substrate out (a
        fixed-concentration surface); their residual is the sink, not a solver error
    velocity_element : the skfem element of ``velocity`` (default ``ElementVector(ElementTriP2())``)
    t : time of the source term
    dcdt : nodal ∂c/∂t of an unsteady solution: the consistent boundary fluxes then come from
        the unsteady residual (storage included)
    storage_rate : d/dt ∫_Ω c dx [mol m⁻¹ s⁻¹], subtracted from the imbalance (unsteady)
    residual : the discrete residual at ``c`` on every DOF of the scheme that solved it, when
        that is not ``problem``'s own (the conservative moving-mesh form, whose summed residual
        is the balance): the consistent boundary fluxes come from it

    Returns
    -------
    GlobalBalance
    """
    from skfem.element import ElementTriP2, ElementVector

    elem = velocity_element or ElementVector(ElementTriP2())
    mesh = problem.mesh
    if residual is not None:
        r = np.asarray(residual, dtype=float)
    else:
        r = problem.residual(c, t, dcdt)
        if dcdt is not None:
            r = r + problem.mass_matrix() @ dcdt
    seen = np.zeros(problem.ndofs, dtype=bool)
    conv, diff, total = {}, {}, {}
    cache = _cache(problem)
    # what depends on the velocity alone (b·n on each boundary, ∇·b): kept for the last velocity
    # seen, which a replayed phase sees again every period
    vkey = hash(np.asarray(velocity, dtype=float).tobytes())
    if cache.get("balance_velocity_key") != (vkey, type(elem).__name__):
        cache["balance_velocity_key"] = (vkey, type(elem).__name__)
        cache["balance_velocity"] = {}
    vcache = cache["balance_velocity"]
    for name in boundaries:
        facets = np.asarray(mesh.boundaries[name])
        key = ("balance_facets", name, type(elem).__name__)
        if key not in cache:
            fb = FacetBasis(mesh, problem.element, facets=facets, intorder=2 * problem.order + 4)
            cache[key] = (fb, fb.with_element(elem))
        fb, fbv = cache[key]
        if name not in vcache:
            bq = np.asarray(fbv.interpolate(velocity))
            vcache[name] = np.einsum("ieq,ieq->eq", bq, fb.normals) * fb.dx
        cq = quadrature_values(fb, c)
        conv[name] = -float(np.sum(cq * vcache[name]))
        d = problem.basis.get_dofs(facets).all()
        d = d[~seen[d]]
        seen[d] = True
        diff[name] = float(r[d].sum())
        total[name] = conv[name] + diff[name]
    if sink_dofs is not None:
        seen[np.asarray(sink_dofs)] = True
    U = uptake(problem, c) if uptake_total is None else float(uptake_total)
    S = float(problem.load(t).sum())
    imbalance = sum(total.values()) + S - U - storage_rate
    if "divergence" not in vcache:  # (the vector basis is not kept: ~12 × the scalar's memory)
        g = problem.basis.with_element(elem).interpolate(velocity).grad
        vcache["divergence"] = np.asarray(g[0, 0] + g[1, 1]) * problem.basis.dx
    cq = quadrature_values(problem.basis, c)
    div_term = -float(np.sum(cq * vcache["divergence"]))
    return GlobalBalance(boundary_flux=total, convective=conv, diffusive=diff, uptake=U, source=S,
                         imbalance=imbalance, relative=imbalance / U if U else float("nan"),
                         divergence_term=div_term, solver_term=-float(r[~seen].sum()))
