"""Steady incompressible Navier–Stokes with Taylor–Hood P2/P1 elements and Newton's method.

Problem (in the fluid subdomain Ω_F, the biofilm is rigid)::

    ρ (u·∇)u − ∇·σ = 0,   ∇·u = 0,   σ = −p I + μ ∇u          ("laplace" form, default)
                                   or σ = −p I + μ (∇u + ∇uᵀ)   ("symmetric" form)

Boundary conditions: Dirichlet inflow (uniform or parabolic with a given *mean* velocity),
no-slip on the body boundaries, walls either no-slip or slip (u_y = 0 with zero tangential
traction, natural), and a natural outlet condition that also fixes the pressure level: the
"laplace" form leaves the do-nothing condition μ ∂u/∂n − p n = 0, the "symmetric" form the
traction-free σ n = 0 (:func:`viscous_form_of` maps a scene's ``boundaries.outlet`` to the form).

Discretisation on the *whole* mesh: the unknowns are the P2 velocity and P1 pressure degrees of
freedom of the full mesh (fluid and biofilm), but the forms are integrated over the fluid elements
only; every degree of freedom that no fluid element touches (the biofilm interior) is fixed to zero.
So the velocity is directly a P2 field on the whole mesh that vanishes in the biofilm, which the
transport solver can interpolate on its own basis (:func:`velocity_on`, :func:`velocity_at`).

Newton's method uses the exact Jacobian of the convective term,
``C(u₀) δ = ρ [(δ·∇)u₀ + (u₀·∇)δ]``; because ``C(u)u = 2 ρ (u·∇)u`` the residual is
``F(x) = S x + ½ C(u) u`` with the Stokes matrix ``S``, so one assembly per iterate serves both.
Continuation in the velocity scale s (Re ∝ s) goes from Stokes to the target with a step that grows
after easy steps and shrinks after a failed Newton solve.

Forces on a body by the volume (residual) method: the momentum residual tested with the function
that is 1 in x (or y) at the body's velocity nodes and 0 elsewhere (John 2004), i.e. minus the sum of
the residual rows of those Dirichlet nodes.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
import scipy.sparse as sp
import skfem
from skfem import BilinearForm, ElementTriP1, ElementTriP2, ElementVector, LinearForm
from skfem.helpers import ddot, div, dot, grad, mul, sym_grad

from streamer import linalg

log = logging.getLogger(__name__)

__all__ = [
    "FlowSolution",
    "SteadyNavierStokes",
    "solve_steady_ns",
    "viscous_form_of",
    "forces",
    "velocity_on",
    "velocity_at",
    "pressure_at",
    "FlowConvergenceError",
]

INLET_PROFILES = ("uniform", "parabolic")
WALLS = ("slip", "no-slip")


class FlowConvergenceError(RuntimeError):
    """Newton/continuation failed; ``history`` holds what was tried."""

    def __init__(self, message: str, history: list[dict]):
        super().__init__(message)
        self.history = history


@dataclass
class FlowSolution:
    """A converged steady flow.

    Attributes
    ----------
    mesh : the whole mesh (fluid and biofilm)
    basis_u, basis_p : P2-vector and P1 bases restricted to the fluid elements (global numbering of
        the whole mesh)
    u : velocity dofs [m/s] of ``ElementVector(ElementTriP2())`` on the whole mesh, zero in the biofilm
    p : pressure dofs [Pa] of ``ElementTriP1()`` on the whole mesh (zero where no fluid element is)
    rho, mu : density [kg/m³] and dynamic viscosity [Pa s]
    history : one dict per continuation step (scale, Re, converged, iterations, residual norms,
        step norms)
    n_unknowns : number of free unknowns of the Newton system
    timings : accumulated seconds of "assembly", "factorization" and "total"
    problem : the :class:`SteadyNavierStokes` that produced it (for forces and residuals)
    """

    mesh: skfem.Mesh
    basis_u: skfem.CellBasis
    basis_p: skfem.CellBasis
    u: np.ndarray
    p: np.ndarray
    rho: float
    mu: float
    history: list[dict]
    n_unknowns: int
    timings: dict[str, float]
    problem: "SteadyNavierStokes" = field(repr=False)

    @property
    def x(self) -> np.ndarray:
        """The block vector (u, p)."""
        return np.concatenate([self.u, self.p])

    @property
    def reynolds(self) -> float | None:
        """Re of the last continuation step (with the problem's characteristic length)."""
        return self.history[-1]["Re"] if self.history else None


class SteadyNavierStokes:
    """Taylor–Hood discretisation of the steady Navier–Stokes problem on a tagged mesh.

    Parameters
    ----------
    mesh : MeshTri or MeshTri2 with ``boundaries`` (and ``subdomains`` if it has a biofilm)
    rho : density [kg/m³]; mu : dynamic viscosity [Pa s]
    inlet : (profile, U_mean) with profile "uniform" or "parabolic" and U_mean [m/s] the mean
        inflow velocity (the parabola's maximum is 1.5 U_mean)
    walls : "slip" (u_y = 0) or "no-slip" on ``wall_boundaries``
    no_slip_boundaries : names of the body boundaries (u = 0); names missing from the mesh or empty
        are skipped
    outlet : name of the do-nothing boundary
    inlet_boundary, wall_boundaries : names of the inflow and wall boundaries
    fluid : name of the fluid subdomain; ``None`` or absent → all elements
    viscous_form : "laplace" (μ∇u:∇v) or "symmetric" (2μ D(u):D(v))
    length : characteristic length [m] for the Reynolds number Re = ρ U L/μ; ``None`` → the height
        of the bounding box of the body boundaries (the head diameter), or the channel height
    intorder : quadrature order (default 5: exact for the convective form on affine P2)
    """

    def __init__(
        self,
        mesh: skfem.Mesh,
        rho: float,
        mu: float,
        inlet: tuple[str, float] = ("uniform", 1.0),
        walls: str = "slip",
        no_slip_boundaries: Sequence[str] = ("head_surface", "tail_surface"),
        outlet: str = "outlet",
        *,
        inlet_boundary: str = "inlet",
        wall_boundaries: Sequence[str] = ("bottom", "top"),
        fluid: str | None = "fluid",
        viscous_form: str = "laplace",
        length: float | None = None,
        intorder: int = 5,
    ) -> None:
        if not (rho > 0 and np.isfinite(rho)):
            raise ValueError(f"flow: rho = {rho!r} is not allowed: must be a positive density [kg/m^3]")
        if not (mu > 0 and np.isfinite(mu)):
            raise ValueError(f"flow: mu = {mu!r} is not allowed: must be a positive viscosity [Pa s]")
        profile, U = inlet
        if profile not in INLET_PROFILES:
            raise ValueError(f"flow: inlet profile = {profile!r} is not allowed: one of {INLET_PROFILES}")
        if not np.isfinite(U):
            raise ValueError(f"flow: inlet velocity = {U!r} is not allowed: must be finite [m/s]")
        if walls not in WALLS:
            raise ValueError(f"flow: walls = {walls!r} is not allowed: one of {WALLS}")
        if viscous_form not in ("laplace", "symmetric"):
            raise ValueError(f"flow: viscous_form = {viscous_form!r} is not allowed: 'laplace' or 'symmetric'")
        bnd = mesh.boundaries or {}
        for name in (inlet_boundary, outlet, *wall_boundaries):
            if name not in bnd:
                raise ValueError(f"flow: boundary {name!r} is not in the mesh (it has {sorted(bnd)})")
        self.mesh = mesh
        self.rho, self.mu = float(rho), float(mu)
        self.profile, self.U = profile, float(U)
        self.walls = walls
        self.outlet = outlet
        self.viscous_form = viscous_form
        self.body = tuple(n for n in no_slip_boundaries if n in bnd and len(bnd[n]) > 0)

        subs = mesh.subdomains or {}
        if fluid is not None and fluid in subs:
            self.fluid_elements = np.asarray(subs[fluid], dtype=np.int64)
        else:
            self.fluid_elements = np.arange(mesh.nelements)
        t0 = time.perf_counter()
        self.basis_u = skfem.Basis(mesh, ElementVector(ElementTriP2()), intorder=intorder,
                                   elements=self.fluid_elements)
        self.basis_p = self.basis_u.with_element(ElementTriP1())
        self.Nu, self.Np = self.basis_u.N, self.basis_p.N

        # ---- Dirichlet data (at velocity scale 1) and inactive dofs
        ub = self.basis_u
        yv = ub.doflocs[1]
        ymin = float(np.min(mesh.doflocs[1]))
        ymax = float(np.max(mesh.doflocs[1]))
        H = ymax - ymin
        g = np.zeros(self.Nu)
        fixed: list[np.ndarray] = []
        din = ub.get_dofs(bnd[inlet_boundary])
        ix, iy = din.all("u^1"), din.all("u^2")
        if profile == "uniform":
            g[ix] = self.U
        else:
            eta = (yv[ix] - ymin) / H
            g[ix] = 6.0 * self.U * eta * (1.0 - eta)
        fixed += [ix, iy]
        wall_dofs = ub.get_dofs(np.concatenate([np.asarray(bnd[w]) for w in wall_boundaries]))
        fixed.append(wall_dofs.all("u^2"))
        if walls == "no-slip":
            fixed.append(wall_dofs.all("u^1"))
        body_x, body_y = [], []
        for name in self.body:
            d = ub.get_dofs(bnd[name])
            body_x.append(d.all("u^1"))
            body_y.append(d.all("u^2"))
        self.body_dofs = {name: (bx, by) for name, bx, by in zip(self.body, body_x, body_y)}
        fixed += body_x + body_y
        # body values override inlet values where they meet (none in practice)
        for bx, by in zip(body_x, body_y):
            g[bx] = 0.0
            g[by] = 0.0
        used_u = np.unique(ub.element_dofs)
        used_p = np.unique(self.basis_p.element_dofs)
        inactive_u = np.setdiff1d(np.arange(self.Nu), used_u)
        inactive_p = np.setdiff1d(np.arange(self.Np), used_p)
        D = np.unique(np.concatenate(fixed + [inactive_u, self.Nu + inactive_p]))
        self.dirichlet = D
        self.free = np.setdiff1d(np.arange(self.Nu + self.Np), D)
        self.g = np.concatenate([g, np.zeros(self.Np)])
        self.g[self.Nu + inactive_p] = 0.0
        self.g[inactive_u] = 0.0

        if length is None:
            if self.body:
                f = np.concatenate([np.asarray(bnd[n]) for n in self.body])
                yb = mesh.doflocs[1, mesh.facets[:, f].ravel()]
                length = float(yb.max() - yb.min())
            else:
                length = H
        self.length = float(length)

        # ---- Stokes matrix
        mu_ = self.mu
        if viscous_form == "laplace":
            visc = BilinearForm(lambda u, v, w: mu_ * ddot(grad(u), grad(v)))
        else:
            visc = BilinearForm(lambda u, v, w: 2.0 * mu_ * ddot(sym_grad(u), sym_grad(v)))
        A = visc.assemble(ub)
        B = BilinearForm(lambda u, q, w: div(u) * q).assemble(ub, self.basis_p)
        self.S = sp.bmat([[A, -B.T], [-B, None]], format="csr")
        rho_ = self.rho

        @BilinearForm
        def conv(du, v, w):
            return rho_ * dot(mul(grad(w["u0"]), du) + mul(grad(du), w["u0"]), v)

        @LinearForm
        def conv_residual(v, w):  # ρ (u·∇)u tested with v: ½ C(u) u, without assembling C(u)
            return rho_ * dot(mul(grad(w["u0"]), w["u0"]), v)

        self._conv = conv  # the forms: the definition the fast kernel below is tested against
        self._conv_residual = conv_residual
        self._kernel = _P2Convection(ub, self.rho)
        self.timings = {"assembly": time.perf_counter() - t0, "factorization": 0.0}
        self._cache: tuple[np.ndarray, sp.csr_matrix] | None = None
        self._pattern: dict | None = None  # the free rows/columns' Jacobian pattern (lazily)
        self._factorizers: dict[str, linalg.Factorizer] = {}

    # ------------------------------------------------------------------ pieces
    @property
    def n_unknowns(self) -> int:
        """Number of free unknowns."""
        return int(self.free.size)

    def reynolds(self, scale: float = 1.0) -> float:
        """Re = ρ (s U) L / μ at velocity scale ``s``."""
        return self.rho * abs(scale * self.U) * self.length / self.mu

    def convection_matrix(self, u: np.ndarray) -> sp.csr_matrix:
        """C(u) with C(u) δ = ρ[(δ·∇)u + (u·∇)δ] (the Jacobian of the convective term)."""
        t0 = time.perf_counter()
        C = self._kernel.matrix(u)
        self.timings["assembly"] += time.perf_counter() - t0
        return C

    def _conv_cached(self, x: np.ndarray) -> sp.csr_matrix:
        u = x[: self.Nu]
        if self._cache is not None and np.array_equal(self._cache[0], u):
            return self._cache[1]
        C = self.convection_matrix(u)
        self._cache = (u.copy(), C)
        return C

    def residual(self, x: np.ndarray) -> np.ndarray:
        """F(x) = S x + (½ C(u) u, 0) over all dofs (Dirichlet rows included); the convective
        part is assembled as the vector ρ ∫ (u·∇)u · v (an order of magnitude cheaper than C(u),
        which only a Jacobian needs)."""
        t0 = time.perf_counter()
        u = x[: self.Nu]
        F = self.S @ x
        F[: self.Nu] += self._kernel.vector(u)
        self.timings["assembly"] += time.perf_counter() - t0
        return F

    def jacobian(self, x: np.ndarray) -> sp.csr_matrix:
        """Exact Jacobian dF/dx = S + [[C(u), 0], [0, 0]]."""
        C = self._conv_cached(x)
        return (self.S + sp.block_diag([C, sp.csr_matrix((self.Np, self.Np))], format="csr")).tocsr()

    def _free_pattern(self) -> dict:
        """The sparsity pattern of the Jacobian's free rows and columns (the union of the
        Stokes matrix's and the convection matrix's), with the place of each of their entries in
        it: every Jacobian — and the Stokes matrix — is then written straight into one pattern
        (no sparse sums or slicing per iterate), and Pardiso analyses that pattern once."""
        if self._pattern is not None:
            return self._pattern
        f, n = self.free, self.Nu + self.Np
        g2f = np.full(n, -1, dtype=np.int64)
        g2f[f] = np.arange(f.size)
        nf = f.size

        def keys(A: sp.csr_matrix):
            A = A.tocsr()
            rows = np.repeat(np.arange(A.shape[0]), np.diff(A.indptr))
            r, c = g2f[rows], g2f[A.indices]
            keep = (r >= 0) & (c >= 0)
            return r[keep] * nf + c[keep], keep

        kern = self._kernel
        C0 = sp.csr_matrix((np.ones(kern._nnz), kern._indices, kern._indptr), shape=(self.Nu, self.Nu))
        kS, keepS = keys(self.S)
        kC, keepC = keys(C0)
        ones = sp.csr_matrix(abs(self.S[f][:, f]))
        ones.data[:] = 1.0
        cf = sp.block_diag([C0, sp.csr_matrix((self.Np, self.Np))], format="csr")[f][:, f]
        P = (ones + cf).tocsr()  # positive entries: nothing cancels, the union of both patterns
        P.sort_indices()
        union = _csr_keys(P)
        pat = {"indices": P.indices, "indptr": P.indptr, "shape": (nf, nf), "keepC": keepC,
               "posC": np.searchsorted(union, kC)}
        dataS = np.zeros(union.size)
        dataS[np.searchsorted(union, kS)] = self.S.tocsr().data[keepS]
        pat["dataS"] = dataS
        self._pattern = pat
        return pat

    def free_jacobian(self, x: np.ndarray | None) -> sp.csr_matrix:
        """The Jacobian's free rows and columns, on the fixed pattern of :meth:`_free_pattern`
        (``x = None``: the Stokes matrix on that pattern)."""
        pat = self._free_pattern()
        data = pat["dataS"].copy()
        if x is not None:
            C = self._conv_cached(x)
            data[pat["posC"]] += C.data[pat["keepC"]]
        return sp.csr_matrix((data, pat["indices"], pat["indptr"]), shape=pat["shape"])

    def factorizer(self, solver: str = "auto") -> linalg.Factorizer:
        """The problem's one factoriser per linear solver: the Stokes start and every Newton
        step share its analysis of the free pattern."""
        if solver not in self._factorizers:
            self._factorizers[solver] = linalg.Factorizer(solver, 0, 1e-5)
        return self._factorizers[solver]

    def boundary_values(self, scale: float = 1.0) -> np.ndarray:
        """Dirichlet values (block vector) at velocity scale ``scale``."""
        return scale * self.g

    def lift_bc(self, x: np.ndarray, scale: float) -> np.ndarray:
        """Copy of ``x`` with its Dirichlet entries set to the data at ``scale``."""
        y = np.array(x, dtype=float)
        y[self.dirichlet] = scale * self.g[self.dirichlet]
        return y

    def stokes(self, scale: float = 1.0, solver: str = "auto") -> np.ndarray:
        """Stokes solution (no convection) at velocity scale ``scale``."""
        x = self.lift_bc(np.zeros(self.Nu + self.Np), scale)
        F = self.S @ x
        t0 = time.perf_counter()
        x[self.free] -= self.factorizer(solver)(self.free_jacobian(None))(F[self.free])
        self.timings["factorization"] += time.perf_counter() - t0
        return x

    def _norms(self, dx: np.ndarray, x: np.ndarray) -> float:
        """Relative step: max(|δu|∞/|u|∞, |δp|∞/max(|p|∞, ρ|u|∞², μ|u|∞/L))."""
        Nu = self.Nu
        us = max(float(np.max(np.abs(x[:Nu]))), 1e-300)
        ps = max(float(np.max(np.abs(x[Nu:]))) if self.Np else 0.0, self.rho * us**2,
                 self.mu * us / self.length, 1e-300)
        return max(float(np.max(np.abs(dx[:Nu]))) / us,
                   float(np.max(np.abs(dx[Nu:]))) / ps if self.Np else 0.0)

    def newton(self, x0: np.ndarray, scale: float, tol: float = 1e-10, maxit: int = 15,
               solver: str = "auto", reuse: bool = True, reuse_below: float = 1e-2,
               monitor=None) -> tuple[np.ndarray, dict]:
        """Newton's method at velocity scale ``scale`` from ``x0`` (its BC entries are reset).

        The project's one Newton (:class:`streamer.solvers.newton.NewtonSolver`) with
        backtracking (at most 5 halvings of a step that does not lower the residual's max
        norm) and, with ``reuse``, chord steps (one back-solve instead of a factorisation) once
        the relative step is below ``reuse_below`` and while the residual falls at least 10× per
        step. Converged when the relative step (see ``_norms``) drops below ``tol``, or when
        quadratic convergence predicts the next one below it. Returns the last iterate and a
        record dict (``converged``, ``iterations``, ``factorizations``, ``residual_norms``,
        ``step_norms``).
        """
        from ..solvers.newton import NewtonSolver

        f = self.free
        nw = NewtonSolver(solver, tol=tol, maxit=maxit, reuse=reuse, policy="ratio",
                          reuse_ratio=0.1, reuse_below=reuse_below, line_search=5,
                          stall_tol=0.0, factorizer=self.factorizer(solver))

        def fun(x, jac):
            return self.residual(x), (self.free_jacobian(x) if jac else None)

        x, rep = nw.solve(fun, self.lift_bc(x0, scale), f, self._norms, monitor=monitor)
        self.timings["factorization"] += nw.stats["factorization_s"] + nw.stats["backsolve_s"]
        log.debug("NS newton s=%.4g: %s, steps %s", scale, rep.converged, rep.step_norms)
        rec = {"scale": float(scale), "Re": self.reynolds(scale), "converged": rep.converged,
               "iterations": rep.iterations, "factorizations": rep.factorizations,
               "residual_norms": rep.residual_norms, "step_norms": rep.step_norms}
        return x, rec


def _csr_keys(A: sp.csr_matrix) -> np.ndarray:
    """row · ncols + column of every stored entry of a CSR matrix with sorted indices (so in
    ascending order: positions in it are found with ``searchsorted``)."""
    rows = np.repeat(np.arange(A.shape[0], dtype=np.int64), np.diff(A.indptr))
    return rows * A.shape[1] + A.indices


class _P2Convection:
    """The convective term on P2 vector fields, batched over the elements (numpy, no forms).

    The same integrals as the forms ``conv`` and ``conv_residual`` of
    :class:`SteadyNavierStokes` (the suite checks the two agree to round-off), written for the
    one element they serve: with the scalar P2 shape functions N_a at the quadrature points, the
    vector basis function (a, c) = N_a e_c (skfem's local index 2a + c, global dof 2·n_a + c),
    u₀ = Σ u_(b,d) N_b e_d and the weights W = ρ dx,

        C[(a,c), (b,d)] = Σ_q W N_a (N_b ∂_d u₀_c + δ_cd u₀·∇N_b)     (Jacobian of ρ(u·∇)u)
        r[(a,c)]        = Σ_q W N_a (∇u₀ u₀)_c                        (the residual's term)

    The shape values, gradients, weights and the sparsity pattern (with the position of each
    element entry in the CSR data) depend only on the mesh: they are computed once here.
    """

    def __init__(self, basis_u: skfem.CellBasis, rho: float):
        bs = basis_u.with_element(ElementTriP2())
        self.N = np.array([bs.basis[a][0].value for a in range(6)])  # (6, nel, nq)
        self.dN = np.array([bs.basis[a][0].grad for a in range(6)])  # (6, 2, nel, nq)
        self.W = rho * np.asarray(bs.dx)  # (nel, nq)
        self.NW = self.N * self.W
        self.dofs = np.asarray(basis_u.element_dofs).T  # (nel, 12), local index 2a + c
        self.n = basis_u.N
        if not np.array_equal(self.dofs[:, 0::2], 2 * np.asarray(bs.element_dofs).T):
            raise RuntimeError("flow: unexpected P2 vector dof layout (expected 2·n + c)")
        nel = self.dofs.shape[0]
        rows = np.repeat(self.dofs, 12, axis=1).ravel()  # entry (e, i, j) → (dofs[e,i], dofs[e,j])
        cols = np.tile(self.dofs, (1, 12)).ravel()
        P = sp.csr_matrix((np.ones(rows.size), (rows, cols)), shape=(self.n, self.n))  # sums duplicates
        P.sort_indices()
        self._indices, self._indptr, self._nnz = P.indices, P.indptr, P.nnz
        self._slot = np.searchsorted(_csr_keys(P), rows.astype(np.int64) * self.n + cols)
        self._nel = nel

    def _fields(self, u: np.ndarray):
        ue = u[self.dofs]  # (nel, 12)
        ux, uy = ue[:, 0::2], ue[:, 1::2]  # (nel, 6) per component
        U = np.stack([np.einsum("ea,aeq->eq", ux, self.N), np.einsum("ea,aeq->eq", uy, self.N)])
        G = np.stack([np.einsum("ea,adeq->deq", ux, self.dN),  # G[c, d] = ∂_d u₀_c
                      np.einsum("ea,adeq->deq", uy, self.dN)])
        return U, G

    def matrix(self, u: np.ndarray) -> sp.csr_matrix:
        """C(u) (the Jacobian of ρ(u·∇)u), CSR on the vector P2 dofs."""
        U, G = self._fields(u)
        nel = self._nel
        NNW = np.einsum("aeq,beq->eabq", self.NW, self.N)  # (nel, 6, 6, nq)
        adv = np.einsum("deq,bdeq->beq", U, self.dN)  # u₀·∇N_b
        K = np.zeros((nel, 6, 2, 6, 2))
        K += np.einsum("eabq,cdeq->eacbd", NNW, G)
        diag = np.einsum("aeq,beq->eab", self.NW, adv)
        K[:, :, 0, :, 0] += diag
        K[:, :, 1, :, 1] += diag
        data = np.bincount(self._slot, weights=K.ravel(), minlength=self._nnz)
        return sp.csr_matrix((data, self._indices, self._indptr), shape=(self.n, self.n))

    def vector(self, u: np.ndarray) -> np.ndarray:
        """ρ ∫ (u·∇)u · v for every vector P2 test function."""
        U, G = self._fields(u)
        conv = np.einsum("cdeq,deq->ceq", G, U)  # (∇u₀ u₀)_c
        r = np.einsum("aeq,ceq->eac", self.NW, conv).reshape(self._nel, 12)
        return np.bincount(self.dofs.ravel(), weights=r.ravel(), minlength=self.n)


def viscous_form_of(outlet: str) -> str:
    """The viscous form whose natural outflow condition is ``outlet`` ("traction-free": σ n = 0
    with the Cauchy stress; "do-nothing": μ ∂u/∂n − p n = 0)."""
    forms = {"traction-free": "symmetric", "do-nothing": "laplace"}
    if outlet not in forms:
        raise ValueError(f"flow: outlet = {outlet!r} is not allowed: 'traction-free' or 'do-nothing'")
    return forms[outlet]


def solve_steady_ns(
    mesh: skfem.Mesh,
    rho: float,
    mu: float,
    inlet: tuple[str, float] = ("uniform", 1.0),
    walls: str = "slip",
    no_slip_boundaries: Sequence[str] = ("head_surface", "tail_surface"),
    outlet: str = "outlet",
    reynolds_continuation: bool = True,
    solver: str = "auto",
    tol: float = 1e-10,
    progress: bool = False,
    *,
    re_start: float = 20.0,
    growth: float = 2.0,
    max_steps: int = 40,
    maxit: int = 15,
    intermediate_tol: float = 1e-5,
    initial: FlowSolution | np.ndarray | None = None,
    direct_first: bool = True,
    direct_maxit: int = 8,
    reuse_factorization: bool = True,
    **problem_kwargs,
) -> FlowSolution:
    """Stationary Navier–Stokes solution by Newton's method with continuation in Re.

    Parameters
    ----------
    mesh, rho [kg/m³], mu [Pa s], inlet, walls, no_slip_boundaries, outlet :
        see :class:`SteadyNavierStokes`
    reynolds_continuation : continue in the velocity scale s from Re = ``re_start`` to the target
        (s ← s·growth after a converged step, the growth is square-rooted after a failed one);
        ``False``: one Newton solve from the Stokes solution
    solver : linear solver ("auto" | "pardiso" | "scipy"), see :mod:`streamer.linalg`
    tol : Newton's relative step tolerance
    progress : show a live status line (:class:`streamer.progress.waiting`): the Reynolds
        number of the current Newton solve, its iteration and residual
    re_start : Reynolds number of the first Navier–Stokes step
    growth : initial factor between continuation scales (> 1)
    max_steps : maximum number of continuation attempts
    maxit : maximum Newton iterations per step
    intermediate_tol : Newton tolerance of the continuation steps below the target
    initial : a previous solution (or block vector) on the same mesh to start from at the target
    direct_first : first try Newton straight from the Stokes solution at the target Re (at most
        ``direct_maxit`` iterations), and continue in Re only if that fails
    reuse_factorization : chord steps near the solution (see :meth:`SteadyNavierStokes.newton`);
        ``False`` gives pure Newton (quadratic convergence, one factorisation per step)
    **problem_kwargs : forwarded to :class:`SteadyNavierStokes` (``fluid``, ``viscous_form``,
        ``length``, ``inlet_boundary``, ``wall_boundaries``, ``intorder``)

    Returns
    -------
    FlowSolution

    Raises
    ------
    FlowConvergenceError if the continuation cannot reach the target.
    """
    from ..progress import waiting

    t_start = time.perf_counter()
    prob = SteadyNavierStokes(mesh, rho, mu, inlet, walls, no_slip_boundaries, outlet, **problem_kwargs)
    if not growth > 1.0:
        raise ValueError(f"flow: growth = {growth!r} is not allowed: must exceed 1")
    with waiting(f"steady flow to Re = {prob.reynolds(1.0):.4g} ({prob.n_unknowns} unknowns)",
                 quiet=not progress) as status:
        return _continuation(prob, mesh, status, t_start, reynolds_continuation, solver, tol, re_start,
                             growth, max_steps, maxit, intermediate_tol, initial, direct_first,
                             direct_maxit, reuse_factorization)


def _continuation(prob, mesh, status, t_start, reynolds_continuation, solver, tol, re_start,
                  growth, max_steps, maxit, intermediate_tol, initial, direct_first, direct_maxit,
                  reuse_factorization) -> FlowSolution:
    """:func:`solve_steady_ns` after its problem is built; ``status`` shows each Newton solve."""
    history: list[dict] = []

    def newton_at(x0, scale, tol_, maxit_):
        if status.quiet:  # no display: the plain call
            return prob.newton(x0, scale, tol_, maxit_, solver, reuse_factorization)
        re_ = prob.reynolds(scale)

        def monitor(it, residual, step):
            status.postfix(f"Newton at Re = {re_:.4g}: iteration {it}, residual {residual:.2e}, "
                           f"step {step:.1e} (tolerance {tol_:.0e})")

        status.postfix(f"Newton at Re = {re_:.4g}")
        return prob.newton(x0, scale, tol_, maxit_, solver, reuse_factorization, monitor=monitor)

    def finish(x: np.ndarray) -> FlowSolution:
        prob.timings["total"] = time.perf_counter() - t_start
        return FlowSolution(mesh=mesh, basis_u=prob.basis_u, basis_p=prob.basis_p, u=x[: prob.Nu].copy(),
                            p=x[prob.Nu:].copy(), rho=prob.rho, mu=prob.mu, history=history,
                            n_unknowns=prob.n_unknowns, timings=dict(prob.timings), problem=prob)

    if initial is not None:
        x0 = initial.x if isinstance(initial, FlowSolution) else np.asarray(initial, dtype=float)
        x, rec = newton_at(x0, 1.0, tol, maxit)
        history.append(rec)
        if rec["converged"]:
            return finish(x)
        log.info("flow: Newton from the given initial state failed; continuing from Stokes")

    status.postfix("Stokes solve")
    x_stokes = prob.stokes(1.0, solver)
    history.append({"scale": 0.0, "Re": 0.0, "converged": True, "iterations": 1,
                    "residual_norms": [], "step_norms": [], "stokes": True})
    re_target = prob.reynolds(1.0)
    if reynolds_continuation and re_target > re_start and direct_first:
        # one Newton solve straight from Stokes is often enough (6 factorisations at Re = 133
        # against 12 with continuation); a failure costs at most ``direct_maxit`` of them
        x, rec = newton_at(x_stokes, 1.0, tol, direct_maxit)
        rec["direct"] = True
        history.append(rec)
        if rec["converged"]:
            return finish(x)
        log.info("flow: direct Newton at Re = %.4g failed; continuing in Re", re_target)
    if not reynolds_continuation or re_target <= re_start:
        x, rec = newton_at(x_stokes, 1.0, tol, maxit)
        history.append(rec)
        if not rec["converged"]:
            raise FlowConvergenceError(f"Newton did not converge at Re = {re_target:.4g} from the Stokes "
                                       "solution; enable reynolds_continuation", history)
        return finish(x)

    s_done, x_done = 0.0, x_stokes  # at s = 0 the Stokes field at scale 1 stands for x/s
    s_try = re_start / re_target
    g = float(growth)
    for _ in range(max_steps):
        guess = x_done * (s_try if s_done == 0.0 else s_try / s_done)
        # intermediate steps only provide initial guesses: a looser tolerance does
        x, rec = newton_at(guess, s_try, tol if s_try >= 1.0 else max(tol, intermediate_tol),
                           maxit)
        history.append(rec)
        if rec["converged"]:
            s_done, x_done = s_try, x
            if s_done >= 1.0:
                return finish(x_done)
            if rec["iterations"] <= 4:
                g = min(g * g, 4.0) if g < 4.0 else g
            s_try = min(1.0, s_done * g)
        else:
            g = float(np.sqrt(g))
            if g < 1.005:
                break
            # from Stokes: halve the first Reynolds number; otherwise a shorter step
            s_try = 0.5 * s_try if s_done == 0.0 else min(1.0, s_done * g)
            log.info("flow: Newton failed at Re=%.4g; retry at Re=%.4g", rec["Re"], prob.reynolds(s_try))
    raise FlowConvergenceError(f"continuation stopped at Re = {prob.reynolds(s_done):.4g} "
                               f"(target {re_target:.4g})", history)


# ---------------------------------------------------------------------- post-processing
def forces(solution: FlowSolution, boundary_names: Sequence[str] | str) -> tuple[float, float]:
    """Drag and lift [N/m] that the fluid exerts on the named no-slip boundaries.

    Volume (residual) method: minus the momentum residual tested with v = e_x (drag) or e_y (lift)
    at the velocity nodes of those boundaries and zero at every other node.
    """
    prob = solution.problem
    if isinstance(boundary_names, str):
        boundary_names = (boundary_names,)
    R = prob.residual(solution.x)[: prob.Nu]
    bnd = solution.mesh.boundaries
    dx, dy = [], []
    for name in boundary_names:
        if name not in bnd:
            raise ValueError(f"forces: boundary {name!r} is not in the mesh (it has {sorted(bnd)})")
        d = prob.basis_u.get_dofs(bnd[name])
        dx.append(d.all("u^1"))
        dy.append(d.all("u^2"))
    ix = np.unique(np.concatenate(dx)) if dx else np.zeros(0, int)
    iy = np.unique(np.concatenate(dy)) if dy else np.zeros(0, int)
    return -float(R[ix].sum()), -float(R[iy].sum())


def velocity_on(solution: FlowSolution, basis: skfem.CellBasis) -> np.ndarray:
    """The velocity as nodal values for ``basis`` on the same mesh.

    ``ElementVector(ElementTriP2())`` → the velocity dofs themselves; ``ElementTriP2()`` or
    ``ElementTriP1()`` (scalar) → array (2, basis.N) of (u_x, u_y) nodal values;
    ``ElementVector(ElementTriP1())`` → interleaved vector dofs. Zero in the biofilm.
    """
    if basis.mesh is not solution.mesh and basis.mesh.nelements != solution.mesh.nelements:
        raise ValueError("velocity_on: the basis lives on another mesh")
    u = solution.u
    ux, uy = u[0::2], u[1::2]  # scalar P2 numbering (vertices, then edges)
    e = basis.elem
    if isinstance(e, ElementVector):
        inner = e.elem
        if isinstance(inner, ElementTriP2):
            return u.copy()
        if isinstance(inner, ElementTriP1):
            nv = basis.mesh.nvertices
            out = np.empty(2 * nv)
            out[0::2], out[1::2] = ux[:nv], uy[:nv]
            return out
    elif isinstance(e, ElementTriP2):
        return np.vstack([ux, uy])
    elif isinstance(e, ElementTriP1):
        nv = basis.mesh.nvertices
        return np.vstack([ux[:nv], uy[:nv]])
    raise ValueError(f"velocity_on: element {type(e).__name__} is not supported (P1/P2, scalar or vector)")


def velocity_at(solution: FlowSolution, basis: skfem.CellBasis) -> np.ndarray:
    """Velocity [m/s] at the quadrature points of ``basis`` (same mesh), shape (2, nelems, nqp).

    Exact (no projection): the P2 field is evaluated with ``basis``'s quadrature and elements.
    """
    vb = basis.with_element(ElementVector(ElementTriP2()))
    return np.array(vb.interpolate(solution.u), dtype=float)


def pressure_at(solution: FlowSolution, points: np.ndarray) -> np.ndarray:
    """Pressure [Pa] at ``points`` (shape (2, n)), P1 interpolation on the straight-sided triangles.

    A point that coincides with a mesh vertex gets that vertex's value.
    """
    pts = np.atleast_2d(np.asarray(points, dtype=float))
    if pts.shape[0] != 2:
        pts = pts.T
    mesh = solution.mesh
    nv = mesh.nvertices
    P = mesh.doflocs[:, :nv]
    m1 = skfem.MeshTri(np.ascontiguousarray(P), np.ascontiguousarray(mesh.t[:3]))
    out = np.empty(pts.shape[1])
    d2 = ((P[:, :, None] - pts[:, None, :]) ** 2).sum(0)
    near = np.argmin(d2, axis=0)
    scale = float(np.ptp(P, axis=1).max())
    on_vertex = np.sqrt(d2[near, np.arange(pts.shape[1])]) <= 1e-12 * scale
    out[on_vertex] = solution.p[near[on_vertex]]
    rest = ~on_vertex
    if np.any(rest):
        probe = skfem.Basis(m1, ElementTriP1()).probes(pts[:, rest])
        out[rest] = probe @ solution.p[:nv]
    return out
