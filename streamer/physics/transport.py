"""Scalar transport on a scikit-fem mesh: diffusion, convection (SUPG) and uptake.

The equation, on the whole mesh (fluid and biofilm share one continuous field c [mol m^-3]):

    ∂c/∂t + b·∇c − ∇·(D ∇c) + χ R(c) = f

with D [m² s⁻¹] per element, χ the indicator of the reactive (biofilm) elements, R the uptake
law of :mod:`streamer.physics.kinetics`, b [m s⁻¹] an optional velocity field and f an
optional source (manufactured solutions). Dirichlet data on named boundaries; every other
boundary is natural (zero diffusive flux).

Discretisation
--------------
* Lagrange P1 or P2 (1D intervals or 2D triangles).
* SUPG where a velocity is given: test functions v + τ b·∇v applied to the *whole* residual
  (time derivative, diffusion — including −D Δc_h for P2 — reaction and source), so the method
  stays consistent. τ = h_b/(2|b|) (coth Pe_h − 1/Pe_h), Pe_h = |b| h_b /(2 D), with the
  streamline length h_b = 2|b| / Σ_i |b·∇λ_i| (λ_i the element's barycentric coordinates)
  divided by the polynomial degree.
* Reaction: exact quadrature for P2; for P1 the reaction mass is lumped (nodal quadrature) by
  default, which with the C¹ negative extension of R keeps c ≥ 0 on meshes whose stiffness
  matrix is an M-matrix (all 1D meshes, non-obtuse triangulations).
* Newton with the exact derivative of R (one step when R is linear).
* Optional discontinuity capturing (``shock_capturing=True``, 2D, where a velocity is given),
  see below.

Discontinuity capturing (crosswind)
-----------------------------------
SUPG is not monotone: at a sharp internal layer (a discontinuity carried by the flow, the wake
behind a body) it over/undershoots by ~10 % of the data range. The residual-based crosswind
dissipation of Codina (1993, CMAME 110:325) is added to the residual:

    Σ_K ∫_K ν_K ∇c_h · (I − b̂⊗b̂) ∇v dx,      b̂ = b/|b|  (the term is 0 where b = 0)

    ν_K = L( ½ C h⊥ ‖R_h‖_K / ‖∇c_h‖_K ),    L(x) = ν_max tanh(s(x − D)/ν_max),

with R_h = ∂c_h/∂t + b·∇c_h − DΔc_h + χR(c_h) − f the full strong residual, ‖·‖_K the
root-mean-square over the element (``dc_mode="element"``, default; ``"pointwise"`` uses the
values at each quadrature point instead), h⊥ = 2|b|/Σ_i|b⊥·∇λ_i| the element's width across
the flow, C = ``dc_constant``. Choices, and why:

* *Consistency.* ν vanishes with R_h: |R| is smoothed as √(R² + ε_R²) − ε_R, which is exactly
  0 at R = 0, and |∇c| as √(|∇c|² + ε_g²) > 0, with ε_g = κ c_ref/h⊥, ε_R = |b| ε_g
  (κ = ``dc_eps`` = 3·10⁻³, c_ref = ``dc_scale`` or the largest Dirichlet datum): differences
  below a few 10⁻³ of the data range over an element do not count. Every quantity in ν is a
  ratio of like quantities or scales with h⊥ and |b| (no absolute floor in m, s or mol m⁻³),
  so a scene scaled in every length (u0/λ, k/λ²) gives the same discrete equation
  (tests/test_dc_similarity.py). For smooth solutions
  ν = O(h^{p+1}) (P1: plus the O(D) of the Δc_h it cannot represent, which the limiter removes)
  and the MMS orders of SUPG are kept.
* *Codina's limiter* s(ν_raw − D): only the part of ν_raw above the physical D is added (none
  where the mesh resolves the layer); s is the C¹ ramp of width δ = D + r ν_max
  (r = ``dc_ramp``, 0 by default; the steady solver may raise it temporarily, see
  :func:`streamer.solvers.steady.solve_steady`). The smooth cap ν ≤ ν_max = |b| h⊥ (twice
  full crosswind upwinding) only bites where reaction or source dominate R at a small gradient.
* *κ = 3·10⁻³, not 10⁻³* (the value before issue 26): with 10⁻³ the term is a near-kink in
  |∇c_h| and Newton's convergence on the channel meshes depended on the mesh's round-off: the
  static streamer converged directly on the shipped mesh but not on a gmsh mesh of the same
  sizes meshed in units of d (41 586 triangles; stuck at r = 1/64 after the continuation), nor
  with 10 µm on Γ (plain Newton stalled, the continuation stopped at r = 1/4, Sh̄ 25.05 where
  the r = 0 root is 28.14). With 3·10⁻³ plain Newton converges directly on all of these (8 – 11
  iterations); with 10⁻² too (7), but the P1 step inflow then keeps 1.03 % over/undershoot
  (> the 1 % acceptance) and the flow-aligned case 5.8 %: κ must stay below the tolerance the
  term is to meet. The shipped static Sh̄₀ moves from 24.793 (κ = 10⁻³) to 24.514 (plain SUPG
  on the same mesh: 23.900).
* *Element means* (not point values) make ν one smooth function per element: the P2 residual
  changes sign inside an element, which makes the pointwise |R| kink and Newton stall.
* *Crosswind only*: SUPG already puts τ|b|² of diffusion along the streamlines.
* *Length and constant*: h⊥ is the element width (not divided by the degree: a P2 element must
  spread the jump over its own width, the first element behind a discontinuous inflow trace
  is where P2 overshoots), C = 0.7 — Codina's value for linear elements.

The price: the term also acts in *unresolved* boundary layers (R_h is large there although
nothing oscillates) and thickens them. On the static streamer (P2) the surface concentration,
hence Sh, is sensitive to that: with κ = 10⁻³, Sh̄ +31 % with 20 µm on Γ, +11 % with 10 µm
(uptake < 1 %); P1 with 20 µm: uptake +4.5 %, Sh̄ +48 %. On the paper's 5 µm mesh, against
plain SUPG's 23.900: +3.7 % with κ = 10⁻³ (24.793), +2.6 % with the default 3·10⁻³ (24.514).
Mesh studies of Sh should be read with this in mind (or run with the term off).

The term makes the problem nonlinear for any kinetics. Its exact Jacobian (∂ν/∂c included) is
assembled, vectorised, by :meth:`TransportProblem.jacobian`; the steady solver does Newton
from the plain SUPG solution. Known limit: ν follows the *residual*, so a crosswind wiggle
that is already constant along the streamlines (a layer aligned with the flow, generated at
the inflow) is not damped further downstream; at θ = 0 and π/4 the step-inflow case keeps
3–5 % (from 10–14 %).
"""

from __future__ import annotations

import logging
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Callable, Mapping

import numpy as np
import scipy.sparse as sp
from skfem import Basis, BilinearForm, LinearForm, asm
from skfem.element import ElementLineP1, ElementLineP2, ElementTriP1, ElementTriP2
from skfem.helpers import dot, grad
from skfem.mesh import MeshLine, MeshTri

from .kinetics import Kinetics

log = logging.getLogger(__name__)

Value = float | Callable[[np.ndarray], np.ndarray]


def lagrange_element(mesh, order: int):
    """The P1 / P2 Lagrange element that fits ``mesh`` (1D interval or 2D triangle)."""
    if order not in (1, 2):
        raise ValueError(f"element order must be 1 or 2, got {order}")
    if isinstance(mesh, MeshLine):
        return ElementLineP1() if order == 1 else ElementLineP2()
    if isinstance(mesh, MeshTri):
        return ElementTriP1() if order == 1 else ElementTriP2()
    raise TypeError(f"unsupported mesh type {type(mesh).__name__}")


def _basis_laplacians(basis: Basis) -> np.ndarray:
    """Δφ_i at the quadrature points, shape (n_local, n_elems, n_qp).

    Exact for P1/P2 on affine elements (the reference Hessian of a quadratic is constant and
    central differences of its linear gradient are exact); curved elements drop the second
    derivative of the mapping.
    """
    elem, X = basis.elem, basis.X
    invDF = basis.mapping.invDF(X, basis.tind)  # (dim, dim, nel, nqp)
    dim = X.shape[0]
    eps = 1e-3
    out = np.zeros((len(basis.basis), invDF.shape[2], invDF.shape[3]))
    for i in range(len(basis.basis)):
        href = np.zeros((dim, dim, X.shape[1]))
        for k in range(dim):
            dX = np.zeros_like(X)
            dX[k] = eps
            _, dp = elem.lbasis(X + dX, i)
            _, dm = elem.lbasis(X - dX, i)
            href[:, k] = (dp - dm) / (2 * eps)
        # hess_ab = Σ_ik invDF[i,a] href[i,k] invDF[k,b];  Δ = Σ_a hess_aa
        out[i] = np.einsum("iaeq,ikq,kaeq->eq", invDF, href, invDF)
    return out


@dataclass
class TransportProblem:
    """A steady or transient scalar transport problem, assembled once.

    Parameters
    ----------
    mesh : skfem MeshLine or MeshTri (MeshTri2 for curved boundaries)
    order : Lagrange degree, 1 or 2
    diffusivity : D [m² s⁻¹], a scalar or one value per element
    kinetics : uptake law R(c); ``None`` for none
    reactive : element indices where R acts (``None``: everywhere)
    velocity : b [m s⁻¹]: a callable of the physical coordinates x (shape (dim, ...)) or an
        array (dim, n_elems, n_qp) at this problem's quadrature points; ``None`` for no convection
    supg : stabilise convection (ignored without velocity)
    dirichlet : boundary name → value [mol m⁻³] (number or callable of x, and of t if
        ``time_dependent_dirichlet``)
    source : f(x, t) [mol m⁻³ s⁻¹] or ``None``
    lumped_reaction : lump the reaction mass ("auto": for P1 only)
    solver : linear solver, see :mod:`streamer.linalg`
    intorder : quadrature degree (default 2·order + 1)
    shock_capturing : add the crosswind discontinuity-capturing term (2D, with a velocity only;
        the problem becomes nonlinear; see the module docstring). Off by default here — the
        scene key ``numerics.shock_capturing`` (default true) switches it on for channel scenes
    dc_constant : C of ν_K = ½ C h⊥ |R_h| / |∇c_h| [-]
    dc_scale : concentration scale c_ref [mol m⁻³] of the regularisation (default: the largest
        |Dirichlet datum| at t = 0, or 1)
    dc_eps : κ, relative regularisation of |∇c| and |R| (ε_g = κ c_ref/h⊥) [-]; 3·10⁻³ (the
        module docstring says why)
    dc_mode : "element" (ν from element RMS values, default) or "pointwise"
    dc_ramp : r, width of the limiter's C¹ ramp δ = D + r ν_max [-]
    basis : a prebuilt skfem basis of ``mesh`` with this element (default: built here)
    """

    mesh: object
    order: int = 1
    diffusivity: float | np.ndarray = 1.0
    kinetics: Kinetics | None = None
    reactive: np.ndarray | None = None
    velocity: Callable | np.ndarray | None = None
    supg: bool = True
    dirichlet: Mapping[str, Value] = field(default_factory=dict)
    source: Callable[[np.ndarray, float], np.ndarray] | None = None
    lumped_reaction: bool | str = "auto"
    solver: str = "auto"
    intorder: int | None = None
    time_dependent_dirichlet: bool = False
    shock_capturing: bool = False
    dc_constant: float = 0.7
    dc_scale: float | None = None
    dc_eps: float = 3e-3
    dc_mode: str = "element"
    dc_ramp: float = 0.0
    #: an already built basis of this mesh, element and quadrature (a caller that needs one
    #: anyway, e.g. the moving-mesh transport, passes it instead of building it twice)
    basis: Basis | None = None

    def __post_init__(self) -> None:
        self.element = lagrange_element(self.mesh, self.order)
        if self.basis is None:
            self.basis = Basis(self.mesh, self.element, intorder=self.intorder or 2 * self.order + 1)
        elif self.basis.mesh is not self.mesh or type(self.basis.elem) is not type(self.element):
            raise ValueError("TransportProblem: the given basis is not of this mesh and element")
        nel = self.mesh.t.shape[1]
        D = np.broadcast_to(np.asarray(self.diffusivity, dtype=float), (nel,))
        if np.any(D <= 0):
            raise ValueError("diffusivity must be > 0 on every element")
        self._D = np.repeat(D[:, None], self.basis.X.shape[1], axis=1)
        self.kinetics = self.kinetics or Kinetics("none")
        chi = np.zeros(nel)
        chi[np.arange(nel) if self.reactive is None else np.asarray(self.reactive)] = 1.0
        self._chi = np.repeat(chi[:, None], self.basis.X.shape[1], axis=1)
        if self.lumped_reaction == "auto":
            self.lumped_reaction = self.order == 1
        self.assembled: list[str] = []  # names of the operators built (what the scene called for)
        self._assemble()
        self._dirichlet_dofs()
        self._setup_shock_capturing(self._b)

    # ------------------------------------------------------------------ assembly
    @property
    def ndofs(self) -> int:
        return self.basis.N

    def _velocity_at_qp(self) -> np.ndarray | None:
        if self.velocity is None:
            return None
        if callable(self.velocity):
            return np.asarray(self.velocity(np.array(self.basis.global_coordinates())), dtype=float)
        b = np.asarray(self.velocity, dtype=float)
        expect = (self.mesh.dim(),) + self.basis.X.shape[1:]
        if b.shape != (self.mesh.dim(), self.mesh.t.shape[1], self.basis.X.shape[1]):
            raise ValueError(f"velocity array must have shape {expect} (dim, elems, qp)")
        return b

    def _streamline_peclet(self, b: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(|b|, h_b, Pe_h) at the quadrature points: streamline element length h_b [m]
        (divided by the degree) and mesh Péclet number Pe_h = |b| h_b / (2 D)."""
        p1 = Basis(self.mesh, lagrange_element(self.mesh, 1), quadrature=self.basis.quadrature)
        bnorm = np.sqrt(np.sum(b**2, axis=0))
        s = sum(np.abs(np.einsum("ieq,ieq->eq", b, phi[0].grad)) for phi in p1.basis)
        with np.errstate(divide="ignore", invalid="ignore"):
            h = np.where(s > 0, 2 * bnorm / s, 0.0) / self.order
        pe = bnorm * h / (2 * self._D)
        self.mesh_peclet = float(pe.max()) if pe.size else 0.0
        return bnorm, h, pe

    def _tau(self, b: np.ndarray) -> np.ndarray:
        """SUPG parameter τ = h_b/(2|b|) (coth Pe_h − 1/Pe_h) [s] at the quadrature points."""
        bnorm, h, pe = self._streamline_peclet(b)
        with np.errstate(divide="ignore", invalid="ignore"):
            pe_safe = np.maximum(pe, 1e-6)
            xi = np.where(pe > 1e-6, 1.0 / np.tanh(pe_safe) - 1.0 / pe_safe, pe / 3)
            return np.where(bnorm > 0, h / (2 * bnorm) * xi, 0.0)

    def _assemble(self) -> None:
        basis = self.basis
        D = self._D

        @BilinearForm
        def diffusion(u, v, w):
            return w["D"] * dot(grad(u), grad(v))

        @BilinearForm
        def mass(u, v, w):
            return u * v

        self.A = asm(diffusion, basis, D=D)
        self.M = asm(mass, basis)
        self.assembled += ["diffusion", "mass"]
        b = self._velocity_at_qp()
        self._b = b
        self._tau_qp = None
        self.M_supg = None
        self.mesh_peclet = 0.0
        if b is not None:

            @BilinearForm
            def convection(u, v, w):
                return dot(w["b"], grad(u)) * v

            self.A = self.A + asm(convection, basis, b=b)
            self.assembled.append("convection")
            self._streamline_peclet(b)
            if self.supg:
                tau = self._tau(b)
                self._tau_qp = tau

                @BilinearForm
                def supg_conv(u, v, w):
                    return w["tau"] * dot(w["b"], grad(u)) * dot(w["b"], grad(v))

                @BilinearForm
                def supg_mass(u, v, w):
                    return w["tau"] * u * dot(w["b"], grad(v))

                self.A = self.A + asm(supg_conv, basis, b=b, tau=tau)
                self.M_supg = asm(supg_mass, basis, b=b, tau=tau)
                if self.order > 1:
                    self.A = self.A + self._supg_diffusion(b, tau)
                self.assembled.append("supg")
        self.A = self.A.tocsr()
        if self.kinetics.active:
            self.assembled.append("reaction")
            if self.lumped_reaction:
                chi_mass = asm(BilinearForm(lambda u, v, w: w["chi"] * u * v), basis, chi=self._chi)
                self._lumped = np.asarray(chi_mass.sum(axis=1)).ravel()

    def _supg_diffusion(self, b: np.ndarray, tau: np.ndarray) -> sp.csr_matrix:
        """The −D Δu · τ b·∇v part of the SUPG residual (non-zero for P2)."""
        basis = self.basis
        lap = _basis_laplacians(basis)  # (nloc, nel, nqp)
        bgrad = np.array([np.einsum("ieq,ieq->eq", b, phi[0].grad) for phi in basis.basis])
        dx = basis.dx
        # S[i, j] = Σ_q dx τ (−D Δφ_j) (b·∇φ_i)
        loc = np.einsum("ieq,jeq,eq->ije", bgrad, -self._D * lap, tau * dx)
        dofs = basis.element_dofs  # (nloc, nel)
        rows = np.broadcast_to(dofs[:, None, :], loc.shape).ravel()
        cols = np.broadcast_to(dofs[None, :, :], loc.shape).ravel()
        return sp.coo_matrix((loc.ravel(), (rows, cols)), shape=(basis.N, basis.N)).tocsr()

    def _dirichlet_dofs(self) -> None:
        dofs = []
        for name in self.dirichlet:
            if name not in (self.mesh.boundaries or {}):
                raise KeyError(f"mesh has no boundary named {name!r}")
            dofs.append(self.basis.get_dofs(name).all())
        self.D_dofs = np.unique(np.concatenate(dofs)) if dofs else np.zeros(0, dtype=int)
        self.free = np.setdiff1d(np.arange(self.ndofs), self.D_dofs)

    def dirichlet_values(self, t: float = 0.0) -> np.ndarray:
        """Vector with the Dirichlet data at its boundary DOFs (zeros elsewhere)."""
        x = np.zeros(self.ndofs)
        for name, value in self.dirichlet.items():
            d = self.basis.get_dofs(name).all()
            if callable(value):
                pts = self.basis.doflocs[:, d]
                x[d] = value(pts, t) if self.time_dependent_dirichlet else value(pts)
            else:
                x[d] = float(value)
        return x

    # ------------------------------------------------------------------ operators
    def load(self, t: float = 0.0) -> np.ndarray:
        """∫ f (v + τ b·∇v) [mol s⁻¹]."""
        if self.source is None:
            return np.zeros(self.ndofs)
        xq = np.array(self.basis.global_coordinates())
        fq = np.asarray(self.source(xq, t), dtype=float) * np.ones(xq.shape[1:])
        if self._tau_qp is None:
            return asm(LinearForm(lambda v, w: w["f"] * v), self.basis, f=fq)
        return asm(
            LinearForm(lambda v, w: w["f"] * (v + w["tau"] * dot(w["b"], grad(v)))),
            self.basis, f=fq, tau=self._tau_qp, b=self._b,
        )

    def reaction(self, c: np.ndarray, jacobian: bool = True):
        """Reaction residual vector and (optionally) its Jacobian matrix."""
        kin = self.kinetics
        if not kin.active:
            return np.zeros(self.ndofs), (sp.csr_matrix((self.ndofs, self.ndofs)) if jacobian else None)
        if self.lumped_reaction:
            r = self._lumped * kin(c)
            J = sp.diags(self._lumped * kin.derivative(c)) if jacobian else None
            if self._tau_qp is not None:  # SUPG part of the reaction, always by quadrature
                r2, J2 = self._reaction_quadrature(c, jacobian, supg_only=True)
                r = r + r2
                J = J + J2 if jacobian else None
            return r, J
        return self._reaction_quadrature(c, jacobian, supg_only=False)

    def _reaction_operators(self, supg_only: bool):
        """Sparse (B, T) on the reactive elements' quadrature points: (B c)_q = c_h(x_q) and
        T R = ∫ R (test function), the test function v, v + τ b·∇v or (``supg_only``) τ b·∇v;
        built once per problem, so a reaction residual is two sparse products."""
        key = ("reaction_ops", supg_only)
        cache = self.__dict__.setdefault("_op_cache", {})
        if key in cache:
            return cache[key]
        basis = self.basis
        el = np.flatnonzero(self._chi[:, 0] > 0)
        nq = basis.X.shape[1]
        rows = np.arange(el.size)[:, None] * nq + np.arange(nq)[None, :]  # (nel_r, nq)
        phi = np.array([np.asarray(b[0])[el] for b in basis.basis])  # (nloc, nel_r, nq)
        dofs = basis.element_dofs[:, el]  # (nloc, nel_r)
        M = el.size * nq
        r_idx = np.broadcast_to(rows[None], phi.shape).ravel()
        c_idx = np.broadcast_to(dofs[:, :, None], phi.shape).ravel()
        B = sp.csr_matrix((phi.ravel(), (r_idx, c_idx)), shape=(M, self.ndofs))
        dx = basis.dx[el]
        if self._tau_qp is None:
            test = phi
        else:
            bg = np.array([np.einsum("ieq,ieq->eq", self._b[:, el], b[0].grad[:, el]) for b in basis.basis])
            sup = self._tau_qp[el][None] * bg
            test = sup if supg_only else phi + sup
        T = sp.csr_matrix(((test * dx[None]).ravel(), (c_idx, r_idx)), shape=(self.ndofs, M))
        cache[key] = (B, T, el)
        return cache[key]

    def _reaction_quadrature(self, c, jacobian, supg_only):
        B, T, _ = self._reaction_operators(supg_only)
        cq = B @ c
        Rq = self.kinetics(cq)
        r = T @ Rq
        J = (T @ sp.diags(self.kinetics.derivative(cq)) @ B).tocsr() if jacobian else None
        return r, J

    def _reaction_quadrature_forms(self, c, jacobian, supg_only):
        """The same by skfem forms (the reference for the sparse operators' test)."""
        cq = np.array(self.basis.interpolate(c))
        Rq = self._chi * self.kinetics(cq)
        dRq = self._chi * self.kinetics.derivative(cq)
        if self._tau_qp is None:
            wv = lambda v, w: v  # noqa: E731
        elif supg_only:
            wv = lambda v, w: w["tau"] * dot(w["b"], grad(v))  # noqa: E731
        else:
            wv = lambda v, w: v + w["tau"] * dot(w["b"], grad(v))  # noqa: E731
        extra = {} if self._tau_qp is None else {"tau": self._tau_qp, "b": self._b}
        r = asm(LinearForm(lambda v, w: w["R"] * wv(v, w)), self.basis, R=Rq, **extra)
        J = None
        if jacobian:
            J = asm(BilinearForm(lambda u, v, w: w["dR"] * u * wv(v, w)), self.basis, dR=dRq, **extra)
        return r, J

    def mass_matrix(self) -> sp.csr_matrix:
        """Time-derivative operator (Galerkin mass plus its SUPG part)."""
        return (self.M if self.M_supg is None else self.M + self.M_supg).tocsr()

    def residual(self, c: np.ndarray, t: float = 0.0, dcdt: np.ndarray | None = None) -> np.ndarray:
        """Steady residual A c + R(c) − f (+ the shock-capturing term) on every DOF (no boundary
        condition applied).

        ``dcdt`` [mol m⁻³ s⁻¹]: nodal time derivative, used only inside the strong residual of
        the shock-capturing term (transient runs); the mass term itself is the caller's.
        """
        r = self.A @ c + self.reaction(c, jacobian=False)[0] - self.load(t)
        self._last_t = t
        if self.shock_capturing_active:
            r = r + self._dc_assemble(c, t, dcdt, 0.0, jacobian=False)[0]
        return r

    def jacobian(self, c: np.ndarray, t: float | None = None, dcdt: np.ndarray | None = None,
                 dcdt_dc: float = 0.0) -> sp.csr_matrix:
        """Exact derivative of :meth:`residual` with respect to c.

        ``t``: time of the source inside the shock-capturing residual (default: that of the
        last :meth:`residual` call, which is what Newton evaluates just before). ``dcdt_dc``
        [s⁻¹]: ∂(dcdt)/∂c, e.g. a0/Δt for BDF (with ``dcdt`` as in :meth:`residual`).
        """
        J = self.A + self.reaction(c)[1]
        if self.shock_capturing_active:
            tt = self._last_t if t is None else t
            J = J + self._dc_assemble(c, tt, dcdt, dcdt_dc, jacobian=True)[1]
        return J.tocsr()

    # ------------------------------------------------------------------ shock capturing
    @property
    def shock_capturing_active(self) -> bool:
        """True when the discontinuity-capturing term is part of the residual (nonlinear)."""
        return self._dc is not None and self._dc_enabled

    @property
    def linear(self) -> bool:
        """True when the residual is affine in c (one Newton step solves the problem)."""
        return (self.kinetics.linear or not self.kinetics.active) and not self.shock_capturing_active

    @contextmanager
    def shock_capturing_off(self):
        """Temporarily drop the shock-capturing term (plain SUPG), e.g. for a first guess."""
        saved = self._dc_enabled
        self._dc_enabled = False
        try:
            yield self
        finally:
            self._dc_enabled = saved

    def _setup_shock_capturing(self, b: np.ndarray | None) -> None:
        """Precompute the c-independent parts of the crosswind term (see the module docstring)."""
        self._dc = None
        self._dc_enabled = True
        self._last_t = 0.0
        if not self.shock_capturing or b is None:
            return
        if self.mesh.dim() != 2:
            log.debug("shock capturing: no crosswind direction in %dD, term not used", self.mesh.dim())
            return
        if self.dc_mode not in ("element", "pointwise"):
            raise ValueError(f"dc_mode must be 'element' or 'pointwise', got {self.dc_mode!r}")
        basis = self.basis
        bb = np.sum(b**2, axis=0)
        bnorm = np.sqrt(bb)
        if not np.any(bnorm > 0):
            return
        moving = bnorm > 0
        # crosswind projector I − b̂⊗b̂, zero where the fluid is at rest (no crosswind direction)
        P = (np.eye(2)[:, :, None, None] - b[:, None] * b[None, :] / np.where(moving, bb, 1.0)) * moving
        # crosswind element width h⊥ = 2|b| / Σ_i |b⊥·∇λ_i| (λ_i barycentric, b⊥ = b turned 90°)
        p1 = Basis(self.mesh, lagrange_element(self.mesh, 1), quadrature=basis.quadrature)
        bperp = np.stack([-b[1], b[0]])
        s = sum(np.abs(np.einsum("ieq,ieq->eq", bperp, phi[0].grad)) for phi in p1.basis)
        with np.errstate(divide="ignore", invalid="ignore"):
            h = np.where(s > 0, 2 * bnorm / s, 0.0)
        c_ref = self.dc_scale
        if c_ref is None:
            c_ref = float(np.max(np.abs(self.dirichlet_values(0.0)), initial=0.0)) or 1.0
        dx = basis.dx
        wq = dx / dx.sum(axis=1, keepdims=True)
        if self.dc_mode == "element":
            h = np.broadcast_to(np.sum(wq * h, axis=1, keepdims=True), dx.shape)
            bn = np.broadcast_to(np.sum(wq * bnorm, axis=1, keepdims=True), dx.shape)
            D = np.sum(wq * self._D, axis=1)
        else:
            bn, D = bnorm, self._D
        nu_max = bn * h  # twice the crosswind counterpart ½|b|h⊥ of full upwinding: a safety cap
        hsafe = np.where(h > 0, h, 1.0)
        eps_g = self.dc_eps * c_ref / hsafe  # |∇c| below κ c_ref / h⊥ does not count
        # nor a residual below |b| times that (floored: where b = 0, as in the biofilm, ν is
        # capped at 0 anyway, but |R|/ε_r must stay finite when R vanishes exactly there)
        eps_r = eps_g * np.maximum(bn, 1e-12 * max(float(np.max(bn)), 1e-300))
        if self.dc_mode == "element":
            h, nu_max, eps_g, eps_r = (np.ascontiguousarray(v[:, 0]) for v in (h, nu_max, eps_g, eps_r))
        self._dc = {
            "mode": self.dc_mode, "P": P, "b": b, "wq": wq, "D": D,
            "h": h, "nu_max": nu_max, "eps_g": eps_g, "eps_r": eps_r,
            "phi": np.array([np.asarray(phi[0]) for phi in basis.basis]),
            "dphi": np.array([phi[0].grad for phi in basis.basis]),
            "lap": _basis_laplacians(basis) if self.order > 1 else None,
        }
        self.assembled.append("shock-capturing")

    def _source_qp(self, t: float) -> np.ndarray | None:
        if self.source is None:
            return None
        xq = np.array(self.basis.global_coordinates())
        return np.asarray(self.source(xq, t), dtype=float) * np.ones(xq.shape[1:])

    def _dc_strong_residual(self, c, t, dcdt):
        """Strong residual R_h = ċ + b·∇c_h − DΔc_h + χR(c_h) − f [mol m⁻³ s⁻¹], ∇c_h and c_h
        at the quadrature points."""
        d = self._dc
        dofs = self.basis.element_dofs
        cl = c[dofs]
        cq = np.einsum("ie,ieq->eq", cl, d["phi"])
        g = np.einsum("ie,ideq->deq", cl, d["dphi"])
        R = np.einsum("deq,deq->eq", d["b"], g)
        if d["lap"] is not None:
            R = R - self._D * np.einsum("ie,ieq->eq", cl, d["lap"])
        if self.kinetics.active:
            R = R + self._chi * self.kinetics(cq)
        fq = self._source_qp(t)
        if fq is not None:
            R = R - fq
        if dcdt is not None:
            R = R + np.einsum("ie,ieq->eq", dcdt[dofs], d["phi"])
        return R, g, cq

    def _dc_limit(self, nraw, D, m, delta):
        """Limiter ν = m tanh(s(ν_raw − D)/m), s the C¹ ramp of width δ; returns ν and dν/dν_raw."""
        x = nraw - D
        dsafe = np.where(delta > 0, delta, 1.0)
        ramp = np.where(x <= 0, 0.0, np.where(x < delta, x**2 / (2 * dsafe), x - 0.5 * delta))
        dramp = np.where(x <= 0, 0.0, np.where(x < delta, x / dsafe, 1.0))
        msafe = np.where(m > 0, m, 1.0)
        th = np.tanh(ramp / msafe)
        nu = np.where(m > 0, msafe * th, 0.0)
        return nu, np.where(m > 0, (1.0 - th**2) * dramp, 0.0)

    def crosswind_viscosity(self, c: np.ndarray, t: float = 0.0, dcdt: np.ndarray | None = None,
                            derivatives: bool = False, dcdt_dc: float = 0.0):
        """Crosswind viscosity ν [m² s⁻¹] at the quadrature points, shape (n_elems, n_qp)
        (zeros when the term is inactive).

        Parameters
        ----------
        c : nodal concentrations [mol m⁻³]
        t : time of the source [s]
        dcdt : nodal ∂c/∂t [mol m⁻³ s⁻¹] for the strong residual (transient runs) or ``None``
        derivatives : also return the derivative of ν with respect to the local DOFs
        dcdt_dc : ∂(dcdt)/∂c [s⁻¹] (e.g. a0/Δt for BDF), used in the derivative

        Returns
        -------
        ν, or (ν, info) with info["dnu"] = ∂ν/∂c_j [m² s⁻¹ per mol m⁻³] per local DOF j, shape
        (n_local, n_elems, n_qp) (pointwise) or (n_local, n_elems) (element mode), and the
        strong residual "R" [mol m⁻³ s⁻¹] and gradient "grad" [mol m⁻⁴] at the quadrature points.
        """
        d = self._dc
        if d is None:
            return np.zeros(self.basis.dx.shape)
        R, g, cq = self._dc_strong_residual(c, t, dcdt)
        er, eg = d["eps_r"], d["eps_g"]
        k = 0.5 * self.dc_constant
        if d["mode"] == "element":
            wq = d["wq"]
            NR = np.sqrt(np.sum(wq * R**2, axis=1) + er**2)
            NG = np.sqrt(np.sum(wq * np.sum(g**2, axis=0), axis=1) + eg**2)
            nraw = k * d["h"] * (NR - er) / NG
            nu_e, dnu_draw = self._dc_limit(nraw, d["D"], d["nu_max"], d["D"] + self.dc_ramp * d["nu_max"])
            nu = np.broadcast_to(nu_e[:, None], R.shape)
        else:
            sq = np.sqrt(R**2 + er**2)
            gn = np.sqrt(np.sum(g**2, axis=0) + eg**2)
            nraw = k * d["h"] * (sq - er) / gn
            nu, dnu_draw = self._dc_limit(nraw, d["D"], d["nu_max"], d["D"] + self.dc_ramp * d["nu_max"])
        if not derivatives:
            return nu
        # ∂R_h/∂c_j = b·∇φ_j − D Δφ_j + (χ R'(c) + ∂ċ/∂c) φ_j
        dphi = d["dphi"]
        dR = np.einsum("deq,jdeq->jeq", d["b"], dphi)
        if d["lap"] is not None:
            dR = dR - self._D[None] * d["lap"]
        coef = self._chi * self.kinetics.derivative(cq) if self.kinetics.active else 0.0
        coef = coef + dcdt_dc
        dR = dR + d["phi"] * coef
        gdphi = np.einsum("aeq,jaeq->jeq", g, dphi)  # ∇c_h·∇φ_j
        if d["mode"] == "element":
            dNR = np.einsum("eq,jeq->je", wq * R, dR) / NR
            dNG = np.einsum("eq,jeq->je", wq, gdphi) / NG
            dnu = dnu_draw * (k * d["h"] * dNR / NG - nraw * dNG / NG)
        else:
            dnu = dnu_draw * k * d["h"] * ((R / sq) * dR / gn - (sq - er) * gdphi / gn**3)
        return nu, {"R": R, "grad": g, "dnu": dnu}

    def _dc_assemble(self, c, t, dcdt, dcdt_dc, jacobian: bool):
        """Residual ∫ ν ∇c·(I − b̂⊗b̂)∇v and, optionally, its exact Jacobian."""
        d = self._dc
        basis = self.basis
        nu, w = self.crosswind_viscosity(c, t, dcdt, derivatives=True, dcdt_dc=dcdt_dc)
        dx = basis.dx
        dphi = d["dphi"]
        Pg = np.einsum("abeq,beq->aeq", d["P"], w["grad"])
        Ai = np.einsum("aeq,iaeq->ieq", Pg, dphi)  # P∇c_h · ∇φ_i
        dofs = basis.element_dofs
        r = np.bincount(dofs.ravel(), weights=np.einsum("ieq,eq->ie", Ai, nu * dx).ravel(),
                        minlength=basis.N)
        if not jacobian:
            return r, None
        Pdphi = np.einsum("abeq,jbeq->jaeq", d["P"], dphi)
        loc = np.einsum("iaeq,jaeq,eq->ije", dphi, Pdphi, nu * dx)
        if d["mode"] == "element":
            loc += np.einsum("ie,je->ije", np.einsum("ieq,eq->ie", Ai, dx), w["dnu"])
        else:
            loc += np.einsum("ieq,jeq,eq->ije", Ai, w["dnu"], dx)
        rows = np.broadcast_to(dofs[:, None, :], loc.shape).ravel()
        cols = np.broadcast_to(dofs[None, :, :], loc.shape).ravel()
        J = sp.coo_matrix((loc.ravel(), (rows, cols)), shape=(basis.N, basis.N)).tocsr()
        return r, J
