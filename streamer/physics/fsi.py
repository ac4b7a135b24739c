"""Monolithic ALE fluid–structure interaction on a conforming mesh (Taylor–Hood P2/P2/P1).

Unknowns, all on the *reference* (undeformed) mesh: the velocity v (P2, vector) on fluid and
solid, the displacement u (P2, vector) — the solid's displacement and, in the fluid, the ALE mesh
displacement —, and the pressure p (P1, fluid only). The deformed position is x = X + u,
F = I + ∇u, J = det F. One residual holds every equation (Richter 2017, ch. 5; Wick 2011):

fluid Ω̂_F (ALE Navier–Stokes pulled back to the reference domain)::

    ∫ ρ_f J (∂_t v + ∇v F⁻¹ (v − ∂_t u))·φ + ∫ J σ_f F⁻ᵀ : ∇φ = 0,
    σ_f = −p I + μ (∇v F⁻¹ + F⁻ᵀ ∇vᵀ),          − ∫ J tr(∇v F⁻¹) q = 0,
    ∫ α_K ∇u : ∇ψ = 0                            (mesh motion, rows of fluid-only u dofs)

solid Ω̂_S (Lagrangian elastodynamics)::

    ∫ ρ_s (∂_t v − g)·φ + ∫ F S : ∇φ = 0,     ∫ (∂_t u − v)·ψ = 0,
    S = λ tr(E) I + 2 μ_s E, E = ½(FᵀF − I)      (St. Venant–Kirchhoff; neo-Hookean optional)

Shared interface nodes make v and u continuous (the kinematic condition); the momentum rows of an
interface node sum the fluid and solid integrals, which is the weak dynamic condition. The u rows
of interface nodes belong to the solid (its kinematics), so the mesh follows the structure. The
mesh-motion stiffness α_K = (|K|_min/|K|)^χ is the Jacobian-based stiffening of Stein, Tezduyar &
Benney (2003): small elements near the body are stiffer and keep their shape.

A rigid body (``solid=None``) drops u altogether: the same residual with F = I is the fixed-mesh
Navier–Stokes problem. ``fluid=None`` gives the pure structure problem (Turek–Hron CSM).

**Jacobian.** The residual is written as pointwise coefficients that multiply the test functions'
values and gradients. Their derivatives with respect to the trial fields' values and gradients
are written out by hand for the fluid (:func:`fluid_derivatives`) and computed by complex-step
differentiation (Squire & Trapp 1998) for the solid; complex steps have no subtractive
cancellation (with h = 1e-30 the derivative is exact to round-off), so they are also the
reference the hand-written ones are tested against. The element matrices then follow from the
chain rule with the shape functions (batched matrix products), so the Newton matrix is the exact
Jacobian of the discrete residual (Taylor test in the suite).

**Time.** Variable-step BDF2 (BDF1 on the first step) for ∂_t v and ∂_t u alike: A-stable,
second order, and — unlike plain Crank–Nicolson — free of the slow drift in long FSI runs
(Wick 2013). ``static=True`` drops all time derivatives (steady FSI, CSM1–2, FSI1).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np
import scipy.sparse as sp
import skfem
from skfem import BilinearForm, ElementTriP1, ElementTriP2

log = logging.getLogger(__name__)

__all__ = ["FluidModel", "SolidModel", "FSIProblem", "InletProfile"]

#: step of the complex-step derivative (any value ≪ the field scale; no cancellation)
COMPLEX_STEP = 1e-30
SOLID_LAWS = ("svk", "neo-hookean")


@dataclass(frozen=True)
class FluidModel:
    """Newtonian fluid: density ``rho`` [kg/m³] and dynamic viscosity ``mu`` [Pa s]."""

    rho: float
    mu: float

    def __post_init__(self):
        for name, val in (("rho", self.rho), ("mu", self.mu)):
            if not (np.isfinite(val) and val > 0):
                raise ValueError(f"fluid: {name} = {val!r} is not allowed: must be positive")


@dataclass(frozen=True)
class SolidModel:
    """Elastic solid: density [kg/m³], Young's modulus E [Pa], Poisson ratio ν ∈ (−1, ½).

    ``law``: "svk" (St. Venant–Kirchhoff, Turek–Hron's law) or "neo-hookean"
    (P = μ(F − F⁻ᵀ) + λ ln J F⁻ᵀ). ``gravity``: body force per unit mass [m/s²] (CSM tests),
    switched on over ``gravity_ramp`` [s].
    """

    rho: float
    youngs_modulus: float
    poisson_ratio: float
    law: str = "svk"
    gravity: tuple[float, float] = (0.0, 0.0)
    gravity_ramp: float = 0.0

    def gravity_at(self, t: float | None) -> tuple[float, float]:
        """Body force [m/s²] at time t: switched on smoothly, (1 − cos(π t/T))/2 over
        T = ``gravity_ramp`` [s] (0: at once, as Turek–Hron's CSM3)."""
        f = InletProfile("uniform", 1.0, self.gravity_ramp).factor(t)
        return (f * self.gravity[0], f * self.gravity[1])

    def __post_init__(self):
        if not (np.isfinite(self.rho) and self.rho > 0):
            raise ValueError(f"solid: density = {self.rho!r} is not allowed: must be positive [kg/m^3]")
        if not (np.isfinite(self.youngs_modulus) and self.youngs_modulus > 0):
            raise ValueError(f"solid: youngs_modulus = {self.youngs_modulus!r} is not allowed: must be positive [Pa]")
        if not (-1.0 < self.poisson_ratio < 0.5):
            raise ValueError(f"solid: poisson_ratio = {self.poisson_ratio!r} is not allowed: must be in (-1, 0.5)")
        if self.law not in SOLID_LAWS:
            raise ValueError(f"solid: law = {self.law!r} is not allowed: one of {SOLID_LAWS}")

    @property
    def shear_modulus(self) -> float:
        """μ_s = E / (2(1 + ν)) [Pa]."""
        return self.youngs_modulus / (2.0 * (1.0 + self.poisson_ratio))

    @property
    def lame_lambda(self) -> float:
        """λ_s = E ν / ((1 + ν)(1 − 2ν)) [Pa]."""
        nu = self.poisson_ratio
        return self.youngs_modulus * nu / ((1.0 + nu) * (1.0 - 2.0 * nu))

    @classmethod
    def from_shear(cls, rho: float, shear_modulus: float, poisson_ratio: float, **kw) -> "SolidModel":
        """From μ_s and ν (Turek–Hron give μ_s): E = 2 μ_s (1 + ν)."""
        return cls(rho, 2.0 * shear_modulus * (1.0 + poisson_ratio), poisson_ratio, **kw)


class PrescribedMotion:
    """The elastic solid's velocity prescribed from a recorded period, instead of elastodynamics.

    v(X, t) = ``scale`` · φ · V(X, φ t), V the trigonometric interpolant of the velocities in
    ``states`` (n equal phases of one ``period`` [s], phase 0 at t = 0; the problem's own block
    layout) and φ = ``frequency_scale``: the recorded motion ``scale`` times as wide and φ times
    as fast (period ``period`` / φ), so the displacement is ``scale`` · U(X, φ t) whatever φ. The
    solid's kinematic equation ∂u/∂t = v stays, so its displacement — and the fluid's mesh
    velocity on the interface — follow the prescribed velocity in the time scheme's own
    discrete sense (the liquid never flows through the moving wall). The solid's momentum
    equation is dropped: the flow answers a motion it does not cause.

    ``evenness`` γ reshapes the swing along the tail: every bound value, and the matching
    displacement, times w = (A_max / A)^γ, A the recorded transverse swing of its node (half its
    range over the period, given to :meth:`bind`) and A_max the largest, the tip's. A node then
    swings A_max^γ A^(1−γ): γ = 0 the recorded shape, γ → 1 the whole tail nearly as wide as the
    tip, which keeps its own swing; the root, where A → 0, still does not move.
    """

    def __init__(self, states: np.ndarray, period: float, scale: float = 1.0,
                 frequency_scale: float = 1.0, evenness: float = 0.0) -> None:
        states = np.asarray(states, dtype=float)
        if states.ndim != 2 or states.shape[0] < 3:
            raise ValueError(f"PrescribedMotion: expected states of shape (n >= 3, ndofs), got {states.shape}")
        if not (np.isfinite(period) and period > 0):
            raise ValueError(f"PrescribedMotion: period = {period!r} is not allowed: expected a time > 0 s")
        if not (np.isfinite(scale) and scale >= 0):
            raise ValueError(f"PrescribedMotion: scale = {scale!r} is not allowed: expected a factor >= 0")
        if not (np.isfinite(frequency_scale) and frequency_scale > 0):
            raise ValueError(f"PrescribedMotion: frequency_scale = {frequency_scale!r} is not allowed: "
                             "expected a factor > 0")
        if not (np.isfinite(evenness) and 0 <= evenness < 1):
            raise ValueError(f"PrescribedMotion: evenness = {evenness!r} is not allowed: expected 0 <= evenness < 1")
        self.states, self.scale, self.frequency_scale = states, float(scale), float(frequency_scale)
        self.evenness = float(evenness)
        #: the reshaping factor of each bound index, the displacements it applies to, and the
        #: recorded swing [m] it was computed from (each set by :meth:`bind` when given)
        self.weights: np.ndarray | None = None
        self.displacement_indices: np.ndarray | None = None
        self.swing: np.ndarray | None = None
        #: the imposed period [s]: the recorded one over the frequency scale
        self.period = float(period) / self.frequency_scale
        #: the global indices whose values are prescribed (set by :meth:`bind`)
        self.indices: np.ndarray | None = None
        self._coef: np.ndarray | None = None
        self._states_coef: np.ndarray | None = None  # of every unknown (state), computed once

    def bind(self, idx: np.ndarray, swing: np.ndarray | None = None,
             displacement_idx: np.ndarray | None = None) -> None:
        """Interpolate the recorded values at the global indices ``idx`` (the solid's velocities).
        With ``evenness`` > 0: ``swing``, the transverse swing [m] of each index's node, and
        ``displacement_idx``, the displacement of the same node and component."""
        self.indices = np.asarray(idx, dtype=np.int64)
        self.weights = np.ones(self.indices.size)
        if displacement_idx is not None:
            self.displacement_indices = np.asarray(displacement_idx, dtype=np.int64)
        if swing is not None:
            self.swing = np.asarray(swing, dtype=float)
        if self.evenness > 0:
            if self.swing is None or displacement_idx is None:
                raise ValueError("PrescribedMotion.bind: evenness > 0 needs each node's swing and its "
                                 "displacement indices")
            swing = self.swing
            if swing.shape != self.indices.shape or self.displacement_indices.shape != self.indices.shape:
                raise ValueError("PrescribedMotion.bind: swing and displacement_idx must match idx in shape")
            top = float(swing.max()) if swing.size else 0.0
            if not top > 0:
                raise ValueError("PrescribedMotion.bind: the recording's tail does not swing; evenness "
                                 "has nothing to reshape")
            self.weights = (top / np.maximum(swing, 1e-12 * top)) ** self.evenness
        self._coef = (np.fft.rfft(self.states[:, self.indices], axis=0) / self.states.shape[0]) * self.weights

    def _interpolate(self, coef: np.ndarray, t: float, derivative: bool = False) -> np.ndarray:
        """The real trigonometric interpolant of the phases (rfft coefficients ``coef``) at t, or
        its time derivative (without the Nyquist term, whose derivative vanishes at the phases)."""
        n = self.states.shape[0]
        k = np.arange(coef.shape[0])
        nyquist = 2 * k == n
        w = np.where((k == 0) | nyquist, 1.0, 2.0)
        phase = np.exp(2j * np.pi * k * float(t) / self.period)
        if derivative:
            w = np.where(nyquist, 0.0, w) * (2j * np.pi * k / self.period)
        return np.real((w * phase) @ coef)

    def values(self, t: float) -> np.ndarray:
        """scale · φ · V(φ t) [m s⁻¹] at the bound indices."""
        if self._coef is None:
            raise ValueError("PrescribedMotion.values: no indices bound yet (bind() them first)")
        return self.scale * self.frequency_scale * self._interpolate(self._coef, t)

    def state(self, t: float, u_block: slice) -> tuple[np.ndarray, np.ndarray]:
        """The recorded state at t and its time derivative, interpolated (the recording's phase
        φ t), with the displacement block ``u_block`` times the scale and the bound velocities
        times scale · φ (the liquid as recorded): a start that the time scheme continues without
        a first-order step."""
        if self.indices is None:
            raise ValueError("PrescribedMotion.state: no indices bound yet (bind() them first)")
        if self._states_coef is None:
            self._states_coef = np.fft.rfft(self.states, axis=0) / self.states.shape[0]
        coef = self._states_coef
        x, xdot = self._interpolate(coef, t), self._interpolate(coef, t, derivative=True)
        for y in (x, xdot):
            y[u_block] *= self.scale
            y[self.indices] *= self.scale * self.frequency_scale * self.weights
            if self.displacement_indices is not None:
                y[self.displacement_indices] *= self.weights
        return x, xdot


@dataclass(frozen=True)
class InletProfile:
    """Inflow u_x(y, t) = ramp(t) · U_mean · shape(y): ``profile`` "parabolic" (max 1.5 U_mean) or
    "uniform"; ramp(t) = (1 − cos(π t / T_r))/2 for t < T_r = ``ramp`` [s], 1 afterwards (Turek–Hron)."""

    profile: str = "parabolic"
    mean_velocity: float = 1.0
    ramp: float = 0.0

    def factor(self, t: float | None) -> float:
        """The ramp factor at time ``t`` (``None``: steady, 1)."""
        if t is None or self.ramp <= 0 or t >= self.ramp:
            return 1.0
        return 0.5 * (1.0 - np.cos(np.pi * max(t, 0.0) / self.ramp))


# ---------------------------------------------------------------------- pointwise physics
def _inv2(F):
    """(F⁻¹, J) of a field of 2×2 matrices F[i, j, ...] (complex-step safe)."""
    J = F[0, 0] * F[1, 1] - F[0, 1] * F[1, 0]
    Finv = np.array([[F[1, 1], -F[0, 1]], [-F[1, 0], F[0, 0]]]) / J
    return Finv, J


def _eye_like(a):
    I = np.zeros((2, 2) + a.shape, dtype=a.dtype)
    I[0, 0] = 1.0
    I[1, 1] = 1.0
    return I


def fluid_coefficients(Z, H, moving: bool):
    """Pointwise residual coefficients of the ALE fluid (see the module docstring).

    Z[field, α] : field values (α = 0) and reference gradients (α = 1, 2) at the quadrature points
    (fields vx, vy[, ux, uy], p). H: ``rho``, ``mu``, ``c0`` (BDF weight of the new level, 0 when
    static), ``vh``/``uh`` (history part of ∂_t v, ∂_t u), ``alpha`` (mesh stiffness per element).
    Returns R[test field, α] of the same shape.
    """
    v = Z[0:2, 0]
    gv = Z[0:2, 1:3]
    R = np.zeros_like(Z)
    rho, mu, c0 = H["rho"], H["mu"], H["c0"]
    vdot = c0 * v + H["vh"]
    if moving:
        u, gu = Z[2:4, 0], Z[2:4, 1:3]
        p = Z[4, 0]
        F = _eye_like(u[0]) + gu
        Finv, J = _inv2(F)
        w = c0 * u + H["uh"]  # mesh velocity ∂_t u
        gvx = np.einsum("ik...,kj...->ij...", gv, Finv)  # spatial velocity gradient ∇_x v
    else:
        p = Z[2, 0]
        J = 1.0
        Finv = None
        w = 0.0
        gvx = gv
    conv = np.einsum("ij...,j...->i...", gvx, v - w)
    R[0:2, 0] = rho * J * (vdot + conv)
    sigma = mu * (gvx + np.swapaxes(gvx, 0, 1))
    sigma[0, 0] -= p
    sigma[1, 1] -= p
    if moving:
        R[0:2, 1:3] = J * np.einsum("ik...,jk...->ij...", sigma, Finv)
        R[4, 0] = -J * (gvx[0, 0] + gvx[1, 1])
        R[2:4, 1:3] = H["alpha"] * gu
    else:
        R[0:2, 1:3] = sigma
        R[2, 0] = -(gvx[0, 0] + gvx[1, 1])
    return R


def fluid_derivatives(Z, H, moving: bool):
    """(R, dR) of the ALE fluid in closed form: ``dR[(tf, α, f, β)] = ∂R[tf, α]/∂Z[f, β]``.

    The same coefficients as :func:`fluid_coefficients` (R is computed by it), differentiated by
    hand, which costs a few real array operations per entry instead of one complex evaluation
    of all coefficients per input. Entries that are zero are absent; the values are arrays
    broadcastable to the quadrature points' shape (nel, nq). With index notation (i, j, a, b in
    {0, 1}), A = F⁻¹, L = ∇v A, the convective velocity c = v − ∂_t u, σ = μ(L + Lᵀ) − p I::

        dJ/dH_ab = J A_ba,  dA_kj/dH_ab = −A_ka A_bj,  dL_ij/dG_ab = δ_ia A_bj,  dL_ij/dH_ab = −L_ia A_bj

    with G = ∇_X v and H = ∇_X u. ``tests/test_fsi.py`` checks every entry against complex-step
    differentiation of :func:`fluid_coefficients`.
    """
    R = fluid_coefficients(Z, H, moving)
    v, G = Z[0:2, 0], Z[0:2, 1:3]
    rho, mu, c0 = H["rho"], H["mu"], H["c0"]
    vdot = c0 * v + H["vh"]
    if moving:
        u, Hm = Z[2:4, 0], Z[2:4, 1:3]
        F = _eye_like(u[0]) + Hm
        A, J = _inv2(F)
        c = v - (c0 * u + H["uh"])
        L = np.einsum("ik...,kj...->ij...", G, A)
        ip = 4
    else:
        A = np.eye(2)  # scalars: F = I
        J = 1.0
        c = v
        L = G
        ip = 2
    sigma = mu * (L + np.swapaxes(L, 0, 1))
    sigma[0, 0] -= Z[ip, 0]
    sigma[1, 1] -= Z[ip, 0]
    rJ = rho * J
    Ac = [A[b, 0] * c[0] + A[b, 1] * c[1] for b in range(2)]  # (A c)_b
    AAt = [[A[b, 0] * A[j, 0] + A[b, 1] * A[j, 1] for j in range(2)] for b in range(2)]
    D = {}
    for i in range(2):
        for m in range(2):  # ∂/∂v_m
            D[(i, 0, m, 0)] = rJ * (L[i, m] + c0) if i == m else rJ * L[i, m]
            if moving:  # ∂/∂u_m through the mesh velocity
                D[(i, 0, 2 + m, 0)] = -c0 * rJ * L[i, m]
    for a in range(2):
        for b in range(2):  # ∂/∂G_ab
            D[(a, 0, a, 1 + b)] = rJ * Ac[b]
            for i in range(2):
                for j in range(2):
                    val = A[b, i] * A[j, a]
                    if i == a:
                        val = val + AAt[b][j]
                    D[(i, 1 + j, a, 1 + b)] = (J * mu) * val
            D[(ip, 0, a, 1 + b)] = -J * A[b, a]
    for i in range(2):
        for j in range(2):  # ∂/∂p
            D[(i, 1 + j, ip, 0)] = -J * A[j, i]
    if not moving:
        return R, D
    sAt = [[sigma[i, 0] * A[j, 0] + sigma[i, 1] * A[j, 1] for j in range(2)] for i in range(2)]  # σAᵀ
    AL = [[A[j, 0] * L[0, a] + A[j, 1] * L[1, a] for a in range(2)] for j in range(2)]  # (A L)_ja
    trL = L[0, 0] + L[1, 1]
    M = [vdot[i] + L[i, 0] * c[0] + L[i, 1] * c[1] for i in range(2)]  # R[i, 0] = ρ J M_i
    for a in range(2):
        for b in range(2):  # ∂/∂H_ab
            key = (2 + a, 1 + b)
            JA = J * A[b, a]
            for i in range(2):
                D[(i, 0) + key] = rho * JA * M[i] - rJ * L[i, a] * Ac[b]
                for j in range(2):
                    D[(i, 1 + j) + key] = (JA * sAt[i][j] - J * A[j, a] * sAt[i][b]
                                           - (J * mu) * (L[i, a] * AAt[b][j] + A[b, i] * AL[j][a]))
            D[(ip, 0) + key] = J * AL[b][a] - JA * trL
            D[(2 + a, 1 + b) + key] = H["alpha"]  # mesh motion α ∇u
    return R, D


def solid_coefficients(Z, H):
    """Pointwise residual coefficients of the elastic solid (fields vx, vy, ux, uy, p; p unused).

    H: ``rho``, ``lam``, ``mu`` (Lamé), ``law``, ``gravity`` (gx, gy), ``c0``, ``vh``, ``uh``.
    """
    v, u, gu = Z[0:2, 0], Z[2:4, 0], Z[2:4, 1:3]
    R = np.zeros_like(Z)
    F = _eye_like(u[0]) + gu
    lam, mu = H["lam"], H["mu"]
    if H["law"] == "svk":
        E = 0.5 * (np.einsum("ki...,kj...->ij...", F, F) - _eye_like(u[0]))
        S = 2.0 * mu * E
        trE = E[0, 0] + E[1, 1]
        S[0, 0] += lam * trE
        S[1, 1] += lam * trE
        P = np.einsum("ik...,kj...->ij...", F, S)
    else:  # neo-Hookean, P = μ(F − F⁻ᵀ) + λ ln J F⁻ᵀ
        Finv, J = _inv2(F)
        FinvT = np.swapaxes(Finv, 0, 1)
        P = mu * (F - FinvT) + lam * np.log(J) * FinvT
    c0 = H["c0"]
    gx, gy = H["gravity"]
    R[0, 0] = H["rho"] * (c0 * v[0] + H["vh"][0] - gx)
    R[1, 0] = H["rho"] * (c0 * v[1] + H["vh"][1] - gy)
    R[0:2, 1:3] = P
    R[2:4, 0] = c0 * u + H["uh"] - v
    return R


# ---------------------------------------------------------------------- element groups
@dataclass
class _Group:
    """The elements of one physics (fluid or solid) with their shape functions at the quad points."""

    name: str
    elements: np.ndarray
    dofs2: np.ndarray  # (6, nel) scalar P2 dofs
    dofs1: np.ndarray  # (3, nel) scalar P1 dofs
    phi2: np.ndarray  # (3, 6, nel, nq): value, d/dx, d/dy of each P2 shape function
    phi1: np.ndarray  # (3, 3, nel, nq)
    dx: np.ndarray  # (nel, nq) quadrature weights × |det|
    coefficients: Callable
    #: closed-form (R, dR) like :func:`fluid_derivatives`; ``None``: complex-step differentiation
    derivatives: Callable | None = None
    inputs: list[tuple[int, int]] = field(default_factory=list)  # (field, α) the coefficients depend on
    couplings: dict = field(default_factory=dict)  # (tf, f) -> list of (α, β) structural non-zeros
    row_mask: dict = field(default_factory=dict)  # test field -> (6, nel) 0/1 mask of kept rows
    test_T: dict = field(default_factory=dict)  # (test field, α range) -> masked test functions, for matmul
    trial_T: dict = field(default_factory=dict)  # field -> (nel, nq, 3, nloc), for matmul
    #: the fields the group's coefficients read and its rows test (``None``: all)
    active_fields: tuple | None = None


#: names of the element groups that hold fluid (the ALE fluid, and the fluid where the mesh is
#: held fixed beyond ``mesh_motion_radius``)
FLUID_GROUPS = ("fluid", "fluid-fixed")

_FIXED_MESH = (0, 1, 4)  # vx, vy, p of a moving problem's fields (vx, vy, ux, uy, p)


def _fixed_mesh_fluid_coefficients(Z, H):
    """:func:`fluid_coefficients` of a moving problem's fluid where the mesh is held fixed
    (u = ∂_t u = 0): the fixed-mesh form on (vx, vy, p), no mesh-motion rows."""
    R3 = fluid_coefficients(Z[list(_FIXED_MESH)], H, moving=False)
    R = np.zeros_like(Z)
    R[list(_FIXED_MESH)] = R3
    return R


def _fixed_mesh_fluid_derivatives(Z, H):
    """:func:`fluid_derivatives` to go with :func:`_fixed_mesh_fluid_coefficients`."""
    R3, D3 = fluid_derivatives(Z[list(_FIXED_MESH)], H, moving=False)
    R = np.zeros_like(Z)
    R[list(_FIXED_MESH)] = R3
    return R, {(_FIXED_MESH[tf], a, _FIXED_MESH[f], b): d for (tf, a, f, b), d in D3.items()}


def _subgroup(g: "_Group", mask: np.ndarray, name: str) -> "_Group":
    """The elements ``mask`` of group ``g`` as a group of their own (shape functions sliced)."""
    return _Group(name=name, elements=g.elements[mask], dofs2=g.dofs2[:, mask], dofs1=g.dofs1[:, mask],
                  phi2=g.phi2[:, :, mask], phi1=g.phi1[:, :, mask], dx=g.dx[mask],
                  coefficients=g.coefficients, derivatives=g.derivatives, inputs=list(g.inputs))


def _shape_functions(basis: skfem.CellBasis) -> np.ndarray:
    """(3, nloc, nel, nq) values and gradients of the scalar basis functions."""
    out = np.empty((3, basis.Nbfun) + basis.dx.shape)
    for a, (df,) in enumerate(basis.basis):
        out[0, a] = np.asarray(df)  # the values (DiscreteField is the value array)
        out[1, a] = df.grad[0]
        out[2, a] = df.grad[1]
    return out


class FSIProblem:
    """The discrete residual, its exact Jacobian and the Dirichlet data of an FSI / CFD / CSM problem.

    Parameters
    ----------
    mesh : MeshTri2 (or MeshTri) with subdomains "fluid" and "tail" (the elastic part; "head" is
        rigid and clamped) and boundaries "inlet", "outlet", "bottom", "top", "head_surface",
        "tail_surface"
    fluid : :class:`FluidModel` or ``None`` (no fluid: structure alone)
    solid : :class:`SolidModel` or ``None`` (rigid tail: fixed mesh, no displacement unknowns)
    inlet : the inflow (ignored without fluid)
    walls : "no-slip" (Turek–Hron) or "slip" (u_y = 0)
    outlet : the natural condition on "outlet". "traction-free": σ n = 0 with the Cauchy stress
        σ = −p I + μ(∇v + ∇vᵀ) (COMSOL's "no viscous stress", p = 0: the paper's). "do-nothing":
        μ (∇v) n − p n = 0, the condition a gradient-form weak form leaves (Heywood, Rannacher & Turek
        1996); it passes a Poiseuille profile unchanged, which σ n = 0 does not (its tangential part
        μ ∂u/∂y ≠ 0). Imposed by the outlet term −∫ μ (∇v)ᵀ n · w ds, on the reference outlet: the
        mesh is fixed there, and its gradient at the outlet is neglected (exact on a fixed mesh)
    mesh_stiffening : exponent χ of the mesh stiffening (0: plain harmonic)
    stiffening_by : "area" — α_K = (|K|_min/|K|)^χ, small elements stiffer (Stein, Tezduyar &
        Benney 2003) — or "distance" — α_K = (ℓ/(d_K + ℓ))^χ with d_K the distance of K's
        centroid to the nearest solid node and ℓ = ``stiffening_length``: the elements near the
        structure stiffer, whatever their size, so that a large deflection is carried outwards
        instead of being absorbed by the small elements at a corner (Turek–Hron FSI2's flag tip)
    stiffening_length : ℓ [m] of ``stiffening_by = "distance"`` (the mesh size on the interface)
    mesh_motion_radius : R [m]: the mesh moves only within R of the elastic solid (its reference
        nodes); farther fluid nodes are held fixed, which removes their displacement unknowns
        (``None`` or 0: the whole fluid mesh moves, fixed on the outer boundary and the rigid body).
        The mesh motion is a numerical device, not physics: any extension that keeps the elements
        valid gives the same continuous solution; R trades unknowns against how far the tail's
        deflection is spread (det F), see :meth:`min_det`
    intorder : quadrature order (4: exact for the P2 mass terms on affine elements)
    min_det : :meth:`check` fails (the step is retried smaller) when det F drops below this
    solid_subdomain, rigid_subdomain, fluid_subdomain : subdomain names
    prescribed : :class:`PrescribedMotion` or ``None``: the elastic solid's velocity imposed (its
        momentum rows replaced by Dirichlet data; its kinematic rows kept), the flow answering it
    """

    def __init__(
        self,
        mesh: skfem.Mesh,
        fluid: FluidModel | None,
        solid: SolidModel | None,
        inlet: InletProfile = InletProfile(),
        *,
        walls: str = "no-slip",
        outlet: str = "traction-free",
        mesh_stiffening: float = 1.0,
        stiffening_by: str = "area",
        stiffening_length: float | None = None,
        mesh_motion_radius: float | None = None,
        intorder: int = 4,
        fluid_subdomain: str = "fluid",
        solid_subdomain: str = "tail",
        rigid_subdomain: str = "head",
        body_boundaries: Sequence[str] = ("head_surface", "tail_surface"),
        min_det: float = 0.05,
        prescribed: PrescribedMotion | None = None,
    ) -> None:
        if fluid is None and solid is None:
            raise ValueError("FSIProblem: neither fluid nor solid: nothing to solve")
        if walls not in ("slip", "no-slip"):
            raise ValueError(f"FSIProblem: walls = {walls!r} is not allowed: 'slip' or 'no-slip'")
        if outlet not in ("traction-free", "do-nothing"):
            raise ValueError(f"FSIProblem: outlet = {outlet!r} is not allowed: 'traction-free' or 'do-nothing'")
        if stiffening_by not in ("area", "distance"):
            raise ValueError(f"FSIProblem: stiffening_by = {stiffening_by!r} is not allowed: "
                             "'area' or 'distance'")
        if stiffening_by == "distance" and not (stiffening_length and stiffening_length > 0):
            raise ValueError(f"FSIProblem: stiffening_length = {stiffening_length!r} is not allowed "
                             "with stiffening_by = 'distance': expected a positive length [m]")
        if prescribed is not None and (fluid is None or solid is None):
            raise ValueError("FSIProblem: a prescribed motion needs a fluid and an elastic solid")
        if mesh_motion_radius is not None and not (np.isfinite(mesh_motion_radius) and mesh_motion_radius >= 0):
            raise ValueError(f"FSIProblem: mesh_motion_radius = {mesh_motion_radius!r} is not allowed: "
                             "expected a length >= 0 [m] (0 or None: the whole fluid mesh moves)")
        t0 = time.perf_counter()
        self.mesh, self.fluid, self.solid, self.inlet, self.walls = mesh, fluid, solid, inlet, walls
        self.outlet = outlet
        self.min_det_limit = float(min_det)
        self.moving = solid is not None
        subs = mesh.subdomains or {}
        bnd = mesh.boundaries or {}
        self.body_boundaries = tuple(b for b in body_boundaries if len(bnd.get(b, [])) > 0)
        # field layout: v interleaved (2i, 2i+1), then u interleaved, then p
        full2 = skfem.Basis(mesh, ElementTriP2(), intorder=intorder)
        self.N2 = full2.N
        self.N1 = mesh.nvertices
        self.doflocs = full2.doflocs
        self.fields = ["vx", "vy", "ux", "uy", "p"] if self.moving else ["vx", "vy", "p"]
        self.ip = len(self.fields) - 1
        nvec = 4 if self.moving else 2
        self.offsets = [0, 1, 2 * self.N2, 2 * self.N2 + 1, 4 * self.N2][: nvec] + [nvec * self.N2]
        self.ndofs = nvec * self.N2 + self.N1
        self.groups: list[_Group] = []
        self.static = False
        self._H_common: dict[str, dict] = {}

        solid_elems = np.asarray(subs.get(solid_subdomain, np.zeros(0, int)), dtype=np.int64)
        fluid_elems = np.asarray(subs.get(fluid_subdomain, np.arange(mesh.nelements)), dtype=np.int64)
        if solid is not None and solid_elems.size == 0:
            raise ValueError(f"FSIProblem: the mesh has no {solid_subdomain!r} elements for the solid")
        solid_dofs = np.unique(full2.element_dofs[:, solid_elems]) if solid is not None else np.zeros(0, int)
        solid_tree = None  # the solid's vertices, for distances from it (built when needed)
        if solid is not None and fluid is not None and (mesh_motion_radius or stiffening_by == "distance"):
            from scipy.spatial import cKDTree

            solid_tree = cKDTree(mesh.p[:, np.unique(mesh.t[:3, solid_elems])].T)
        far2 = None  # P2 nodes where the mesh is held fixed (beyond mesh_motion_radius of the solid)
        if solid_tree is not None and mesh_motion_radius:
            far2 = solid_tree.query(self.doflocs.T)[0] > mesh_motion_radius
        if fluid is not None:
            g = self._make_group("fluid", mesh, fluid_elems, intorder,
                                 lambda Z, H: fluid_coefficients(Z, H, self.moving))
            g.derivatives = lambda Z, H: fluid_derivatives(Z, H, self.moving)
            nf = len(self.fields)
            g.inputs = ([(0, 0), (0, 1), (0, 2), (1, 0), (1, 1), (1, 2)]
                        + ([(2, 0), (2, 1), (2, 2), (3, 0), (3, 1), (3, 2)] if self.moving else [])
                        + [(nf - 1, 0)])
            chi = float(mesh_stiffening)
            if stiffening_by == "distance" and solid is not None:
                centroids = mesh.p[:, mesh.t[:3, fluid_elems]].mean(axis=1).T
                dist = solid_tree.query(centroids)[0]
                alpha = (stiffening_length / (dist + stiffening_length)) ** chi
            else:
                areas = g.dx.sum(axis=1)
                alpha = (areas.min() / areas) ** chi
            self._H_common["fluid"] = {"rho": fluid.rho, "mu": fluid.mu, "alpha": alpha[:, None]}
            # elements whose every node is held fixed: the fluid on a fixed mesh there (F = I,
            # no mesh velocity, no mesh-motion rows), the same residual and Jacobian at the free
            # dofs as the ALE form with u = 0, at a third of the pointwise work
            fixed_el = far2[g.dofs2].all(axis=0) if far2 is not None else np.zeros(0, bool)
            if fixed_el.any():
                gf = _subgroup(g, fixed_el, "fluid-fixed")
                gf.coefficients = _fixed_mesh_fluid_coefficients
                gf.derivatives = _fixed_mesh_fluid_derivatives
                gf.inputs = [(0, 0), (0, 1), (0, 2), (1, 0), (1, 1), (1, 2), (4, 0)]
                gf.active_fields = _FIXED_MESH
                self._H_common["fluid-fixed"] = {"rho": fluid.rho, "mu": fluid.mu}
                g = _subgroup(g, ~fixed_el, "fluid")
                self._H_common["fluid"]["alpha"] = alpha[~fixed_el, None]
                self.groups.append(gf)
            if self.moving:  # interface u rows belong to the solid
                keep = ~np.isin(g.dofs2, solid_dofs)
                g.row_mask = {2: keep.astype(float), 3: keep.astype(float)}
            self.groups.insert(0, g)
        if solid is not None:
            g = self._make_group("solid", mesh, solid_elems, intorder, solid_coefficients)
            g.inputs = [(0, 0), (1, 0), (2, 0), (2, 1), (2, 2), (3, 0), (3, 1), (3, 2)]
            self._H_common["solid"] = {"rho": solid.rho, "lam": solid.lame_lambda, "mu": solid.shear_modulus,
                                       "law": solid.law, "gravity": tuple(solid.gravity)}
            self.groups.append(g)
        for g in self.groups:
            self._discover_couplings(g)

        # ---- Dirichlet dofs and data
        fixed: list[np.ndarray] = []
        self.inflow_dofs = np.zeros(0, int)
        self.inflow_shape = np.zeros(0)
        used2 = np.unique(np.concatenate([g.dofs2.ravel() for g in self.groups]))
        inactive2 = np.setdiff1d(np.arange(self.N2), used2)
        rigid = np.asarray(subs.get(rigid_subdomain, np.zeros(0, int)), dtype=np.int64)
        rigid2 = np.unique(full2.element_dofs[:, rigid]) if rigid.size else np.zeros(0, int)
        if fluid is None:
            vel_fixed = np.union1d(inactive2, rigid2)
        else:
            def bdofs(name):
                return full2.get_dofs(bnd[name]).all() if len(bnd.get(name, [])) else np.zeros(0, int)
            inlet_d = bdofs("inlet")
            walls_d = np.union1d(bdofs("bottom"), bdofs("top"))
            body_d = np.unique(np.concatenate([bdofs(b) for b in self.body_boundaries]
                                              + [np.zeros(0, int)]))
            if self.moving:  # the elastic interface moves; only the rigid part is no-slip
                body_d = np.setdiff1d(body_d, solid_dofs)
            vel_fixed = np.unique(np.concatenate([inactive2, rigid2, body_d, inlet_d]))
            fixed.append(self.index(1, walls_d))
            if walls == "no-slip":
                fixed.append(self.index(0, walls_d))
            y = self.doflocs[1, inlet_d]
            ymin, ymax = float(np.min(mesh.p[1])), float(np.max(mesh.p[1]))
            eta = (y - ymin) / (ymax - ymin)
            shape = 6.0 * eta * (1.0 - eta) if inlet.profile == "parabolic" else np.ones_like(eta)
            # a no-slip wall corner keeps zero inflow
            self.inflow_dofs = self.index(0, inlet_d)
            self.inflow_shape = shape * inlet.mean_velocity
            outer = np.unique(np.concatenate([inlet_d, walls_d, bdofs("outlet")]))
        fixed += [self.index(0, vel_fixed), self.index(1, vel_fixed)]
        if self.moving:
            # the mesh is fixed on the outer boundary and on the rigid head; it moves elsewhere
            u_fixed = vel_fixed if fluid is None else np.union1d(vel_fixed, outer)
            if far2 is not None:
                u_fixed = np.union1d(u_fixed, np.flatnonzero(far2))
            u_fixed = np.setdiff1d(u_fixed, np.setdiff1d(solid_dofs, rigid2))
            fixed += [self.index(2, u_fixed), self.index(3, u_fixed)]
        self.prescribed = prescribed
        if prescribed is not None:
            if prescribed.states.shape[1] != self.ndofs:
                raise ValueError(f"FSIProblem: the prescribed motion holds {prescribed.states.shape[1]} "
                                 f"unknowns per state, this problem {self.ndofs}: not this mesh")
            elastic = np.setdiff1d(solid_dofs, rigid2)
            idx = np.concatenate([self.index(0, elastic), self.index(1, elastic)])
            # each node's transverse swing over the recorded period (both components reshaped alike)
            swing = 0.5 * np.ptp(prescribed.states[:, self.index(3, elastic)], axis=0)
            prescribed.bind(idx, np.concatenate([swing, swing]),
                            np.concatenate([self.index(2, elastic), self.index(3, elastic)]))
            fixed.append(idx)
        used1 = (np.unique(np.concatenate([g.dofs1.ravel() for g in self.groups if g.name in FLUID_GROUPS]))
                 if fluid is not None else np.zeros(0, int))
        fixed.append(self.index(self.ip, np.setdiff1d(np.arange(self.N1), used1)))
        D = np.unique(np.concatenate(fixed))
        self.dirichlet = D
        self.free = np.setdiff1d(np.arange(self.ndofs), D)
        self.solid_dofs = solid_dofs
        self._build_pattern()
        self._outlet_matrix = None  # (with _outlet_pos, _outlet_vals: _build_outlet_term)
        self._mesh_block = None  # (rows, LU) of the mesh-motion equation (extend_mesh)
        if fluid is not None and outlet == "do-nothing" and len(bnd.get("outlet", [])):
            self._build_outlet_term(bnd["outlet"], intorder)
        self.timings = {"setup": time.perf_counter() - t0, "assembly": 0.0, "residual": 0.0,
                        "jacobian": 0.0, "residual_calls": 0, "jacobian_calls": 0}

    # ------------------------------------------------------------------ layout
    def index(self, f: int, dofs: np.ndarray) -> np.ndarray:
        """Global indices of scalar dofs ``dofs`` of field number ``f``."""
        dofs = np.asarray(dofs, dtype=np.int64)
        if f == self.ip:
            return self.offsets[-1] + dofs
        return self.offsets[f] + 2 * dofs

    def split(self, x: np.ndarray) -> dict[str, np.ndarray]:
        """Views of the block vector: "v", "u" (shape (2, N2)) and "p" (N1)."""
        out = {"v": np.vstack([x[0:2 * self.N2:2], x[1:2 * self.N2:2]])}
        if self.moving:
            s = 2 * self.N2
            out["u"] = np.vstack([x[s:2 * s:2], x[s + 1:2 * s:2]])
        out["p"] = x[self.offsets[-1]:]
        return out

    def velocity_vector(self, v: np.ndarray) -> np.ndarray:
        """A block vector that is ``v`` (shape (2, N2)) in its velocity and zero elsewhere."""
        x = np.zeros(self.ndofs)
        x[0:2 * self.N2:2], x[1:2 * self.N2:2] = v[0], v[1]
        return x

    def displacement_vector(self, u: np.ndarray) -> np.ndarray:
        """A block vector that is ``u`` (shape (2, N2)) in its displacement and zero elsewhere
        (a moving problem only)."""
        if not self.moving:
            raise ValueError("FSIProblem.displacement_vector: this problem has no displacement")
        x = np.zeros(self.ndofs)
        s = 2 * self.N2
        x[s:2 * s:2], x[s + 1:2 * s:2] = u[0], u[1]
        return x

    def _make_group(self, name, mesh, elements, intorder, coef) -> _Group:
        b2 = skfem.Basis(mesh, ElementTriP2(), intorder=intorder, elements=elements)
        b1 = b2.with_element(ElementTriP1())
        return _Group(name=name, elements=elements, dofs2=b2.element_dofs, dofs1=b1.element_dofs,
                      phi2=_shape_functions(b2), phi1=_shape_functions(b1), dx=np.asarray(b2.dx),
                      coefficients=coef)

    def _field_phi(self, g: _Group, f: int) -> tuple[np.ndarray, np.ndarray]:
        return (g.phi1, g.dofs1) if f == self.ip else (g.phi2, g.dofs2)

    def _test_phi(self, g: _Group, tf: int) -> tuple[np.ndarray, np.ndarray]:
        """Test functions of field ``tf`` (rows that belong to another physics masked out)."""
        phi, dofs = self._field_phi(g, tf)
        if tf in g.row_mask:  # built once per layout (``_test_layout`` caches), not kept
            phi = phi * g.row_mask[tf][None, :, :, None]
        return phi, dofs

    def _H(self, g: _Group, hist: dict | None, t: float | None = None) -> dict:
        H = dict(self._H_common[g.name])
        if g.name == "solid":
            H["gravity"] = self.solid.gravity_at(t)
        nel, nq = g.dx.shape
        if hist is None or self.static:
            H.update(c0=0.0, vh=np.zeros((2, nel, nq)), uh=np.zeros((2, nel, nq)))
        else:
            H["c0"] = hist["c0"]
            H["vh"] = self._values(g, hist["xh"], (0, 1))
            H["uh"] = (self._values(g, hist["xh"], (2, 3)) if self.moving and g.active_fields is None
                       else np.zeros((2, nel, nq)))
        return H

    def _values(self, g: _Group, x: np.ndarray, fields: Sequence[int]) -> np.ndarray:
        """Values of the given vector fields of block vector ``x`` at the quadrature points."""
        out = []
        for f in fields:
            phi, dofs = self._field_phi(g, f)
            out.append(np.einsum("aen,ae->en", phi[0], x[self.index(f, dofs)]))
        return np.array(out)

    def _Z(self, g: _Group, x: np.ndarray) -> np.ndarray:
        nf = len(self.fields)
        Z = np.empty((nf, 3) + g.dx.shape)
        nel, nq = g.dx.shape
        for f in range(nf):
            if g.active_fields is not None and f not in g.active_fields:
                Z[f] = 0.0
                continue
            _, dofs = self._field_phi(g, f)
            trial = self._trial_layout(g, f).reshape(nel, 3 * nq, -1)  # (nel, (q, s), b)
            local = x[self.index(f, dofs)].T[:, :, None]  # (nel, b, 1)
            Z[f] = np.matmul(trial, local).reshape(nel, nq, 3).transpose(2, 0, 1)
        return Z

    def _discover_couplings(self, g: _Group) -> None:
        """Structural non-zeros of ∂R[tf, α]/∂Z[f, β], from one complex-step pass at random data."""
        rng = np.random.default_rng(1)
        nf = len(self.fields)
        Z = 0.1 * rng.standard_normal((nf, 3) + g.dx.shape)
        hist = {"c0": 1.3, "xh": rng.standard_normal(self.ndofs)}
        H = self._H(g, hist)
        D = self._pointwise_jacobian(g, Z, H, exact=True)[1]
        g.couplings = {}
        for (tf, alpha, f, beta), d in D.items():
            if np.any(d != 0):
                g.couplings.setdefault((tf, f), []).append((alpha, beta))

    def _pointwise_jacobian(self, g: _Group, Z: np.ndarray, H: dict, exact: bool = False):
        """(R, {(tf, α, f, β): ∂R[tf, α]/∂Z[f, β]}): closed form if the group has it, else complex steps.

        ``exact=True`` forces the complex steps (the reference the closed forms are tested against).
        """
        if g.derivatives is not None and not exact:
            return g.derivatives(Z, H)
        D = {}
        R = None
        for f, beta in g.inputs:
            Zc = Z.astype(complex)
            Zc[f, beta] += 1j * COMPLEX_STEP
            Rc = g.coefficients(Zc, H)
            dR = Rc.imag / COMPLEX_STEP
            for tf in range(dR.shape[0]):
                for alpha in range(3):
                    D[(tf, alpha, f, beta)] = dR[tf, alpha]
            if R is None:
                R = Rc.real
        return R, D

    # ------------------------------------------------------------------ assembly
    def _block_entries(self, g: _Group, tf: int, f: int):
        """Global (row, column) of every entry of the element blocks (tf, f), in (element, a, b) order."""
        _, dofs_t = self._field_phi(g, tf)
        _, dofs_f = self._field_phi(g, f)
        rows = self.index(tf, dofs_t).T  # (nel, na)
        cols = self.index(f, dofs_f).T  # (nel, nb)
        na, nb = rows.shape[1], cols.shape[1]
        R = np.broadcast_to(rows[:, :, None], (rows.shape[0], na, nb))
        C = np.broadcast_to(cols[:, None, :], (rows.shape[0], na, nb))
        return R.ravel(), C.ravel()

    def _build_pattern(self) -> None:
        """Sparsity pattern of the free×free Jacobian and where each element entry goes.

        All element entries of all couplings are written into one buffer; ``self._pos`` maps each
        to its place in the CSR data, entries of Dirichlet rows or columns to a spare slot at the
        end, so that one ``bincount`` sums them all.
        """
        fmap = -np.ones(self.ndofs, dtype=np.int64)
        fmap[self.free] = np.arange(self.free.size)
        self._fmap = fmap
        keys, keeps, self._slots = [], [], []
        n = self.free.size
        start = 0
        for g in self.groups:
            for (tf, f) in g.couplings:
                r, c = self._block_entries(g, tf, f)
                fr, fc = fmap[r], fmap[c]
                keep = (fr >= 0) & (fc >= 0)
                keys.append(fr[keep] * n + fc[keep])
                keeps.append(keep)
                self._slots.append((g, tf, f, slice(start, start + r.size)))
                start += r.size
        allk = np.concatenate(keys) if keys else np.zeros(0, np.int64)
        uniq, inv = np.unique(allk, return_inverse=True)
        self._nnz = uniq.size
        self._indices = (uniq % n).astype(np.int32)
        self._indptr = np.searchsorted(uniq // n, np.arange(n + 1)).astype(np.int64)
        keep = np.concatenate(keeps) if keeps else np.zeros(0, bool)
        pos = np.full(start, self._nnz, dtype=np.intp)  # the spare slot
        pos[keep] = inv
        self._pos = pos
        self._entries = start

    def _build_outlet_term(self, facets: np.ndarray, intorder: int) -> None:
        """The do-nothing outlet's term −∫ μ (∇v)ᵀ n · w ds as a constant matrix (velocity rows and
        columns), and where its free×free entries sit in the Jacobian's CSR data."""
        fb = skfem.FacetBasis(self.mesh, ElementTriP2(), facets=facets, intorder=intorder)
        mu = self.fluid.mu
        blocks = []
        for i in range(2):  # test component
            for j in range(2):  # trial component: (∇v)ᵀ n |_i = Σ_j ∂v_j/∂x_i n_j
                form = BilinearForm(lambda u, v, w, i=i, j=j: -mu * u.grad[i] * w.n[j] * v)
                A = form.assemble(fb).tocoo()
                blocks.append(sp.coo_matrix((A.data, (self.index(i, A.row), self.index(j, A.col))),
                                            shape=(self.ndofs, self.ndofs)))
        B = sum(blocks[1:], blocks[0]).tocsr()
        B.eliminate_zeros()
        self._outlet_matrix = B
        Bf = B[self.free][:, self.free].tocoo()
        n = self.free.size
        rows = np.repeat(np.arange(n, dtype=np.int64), np.diff(self._indptr))
        keys = rows * n + self._indices
        want = Bf.row.astype(np.int64) * n + Bf.col
        pos = np.searchsorted(keys, want)
        if not np.all(keys[np.minimum(pos, keys.size - 1)] == want):
            raise RuntimeError("FSIProblem: the outlet term falls outside the Jacobian's pattern")
        self._outlet_pos, self._outlet_vals = pos, Bf.data

    def _test_layout(self, g: _Group, tf: int, alphas: slice) -> np.ndarray:
        """Masked test functions of field ``tf`` as (nel, na, nq·nα), for ``matmul`` (cached).

        ``alphas``: the range of derivative orders (value, d/dx, d/dy) used.
        """
        key = (tf, alphas.start, alphas.stop)
        if key not in g.test_T:
            phi, _ = self._test_phi(g, tf)  # (3, na, nel, nq)
            nel, nq = g.dx.shape
            t = phi[alphas].transpose(2, 1, 3, 0)  # (nel, na, nq, nα)
            g.test_T[key] = np.ascontiguousarray(t).reshape(nel, phi.shape[1], -1)
        return g.test_T[key]

    def _trial_layout(self, g: _Group, f: int) -> np.ndarray:
        """Shape functions of field ``f`` as (nel, nq, 3, nb), for ``matmul`` (cached)."""
        if f not in g.trial_T:
            phi, _ = self._field_phi(g, f)
            g.trial_T[f] = np.ascontiguousarray(phi.transpose(2, 3, 0, 1))
        return g.trial_T[f]

    def residual_and_jacobian(self, x: np.ndarray, t: float | None = None, hist: dict | None = None,
                              jacobian: bool = True, groups: Sequence[str] | None = None):
        """Residual (all dofs) and, if asked, the exact Jacobian restricted to free×free (CSR).

        ``hist``: ``{"c0": a0/Δt, "xh": ...}`` — BDF weight of the new level and the history part
        of the time derivatives as a block vector, ∂_t x ≈ c0 x + xh (``None``: steady). ``groups``
        restricts the residual to some physics ("fluid" for the forces).
        """
        t0 = time.perf_counter()
        Rg = np.zeros(self.ndofs)
        entries = np.empty(self._entries) if jacobian else None
        slot = 0
        for g in self.groups:
            use = groups is None or g.name in groups
            Z = self._Z(g, x)
            H = self._H(g, hist, t)
            if jacobian:
                Rq, D = self._pointwise_jacobian(g, Z, H)
            else:
                Rq = g.coefficients(Z, H)
            if use:
                rows, vals = [], []
                nel, nq = g.dx.shape
                for tf in (range(len(self.fields)) if g.active_fields is None else g.active_fields):
                    _, dofs = self._field_phi(g, tf)
                    test = self._test_layout(g, tf, slice(0, 3))  # (nel, a, (q, s))
                    weighted = (Rq[tf] * g.dx).transpose(1, 2, 0).reshape(nel, 3 * nq, 1)
                    vals.append(np.matmul(test, weighted).T.ravel())  # (a, e) order, as dofs
                    rows.append(self.index(tf, dofs).ravel())
                Rg += np.bincount(np.concatenate(rows), weights=np.concatenate(vals), minlength=self.ndofs)
            if jacobian:
                for (tf, f), pairs in g.couplings.items():
                    gg, tf_, f_, where = self._slots[slot]
                    assert gg is g and tf_ == tf and f_ == f
                    al = [a for a, _ in pairs]
                    be = [b for _, b in pairs]
                    alphas, betas = slice(min(al), max(al) + 1), slice(min(be), max(be) + 1)
                    test = self._test_layout(g, tf, alphas)
                    trial = self._trial_layout(g, f)[:, :, betas]
                    nel, nq = g.dx.shape
                    # pointwise (α, β) matrices of the coupling, quadrature weights included
                    Dm = np.zeros((nel, nq, alphas.stop - alphas.start, betas.stop - betas.start))
                    for alpha, beta in pairs:
                        Dm[:, :, alpha - alphas.start, beta - betas.start] = D[(tf, alpha, f, beta)] * g.dx
                    W = np.matmul(Dm, trial)  # (nel, nq, nα, nb)
                    # element blocks K[e, a, b] = Σ_{q, α} test[e, a, (q, α)] W[e, (q, α), b]
                    np.matmul(test, W.reshape(nel, test.shape[2], -1),
                              out=entries[where].reshape(nel, test.shape[1], -1))
                    slot += 1
        outlet = self._outlet_matrix is not None and (groups is None or "fluid" in groups)
        if outlet:
            Rg += self._outlet_matrix @ x
        J = None
        if jacobian:
            n = self.free.size
            data = np.bincount(self._pos, weights=entries, minlength=self._nnz + 1)[:self._nnz]
            if outlet:
                np.add.at(data, self._outlet_pos, self._outlet_vals)
            J = sp.csr_matrix((data, self._indices, self._indptr), shape=(n, n))
        dt_ = time.perf_counter() - t0
        self.timings["assembly"] += dt_
        kind = "jacobian" if jacobian else "residual"
        self.timings[kind] += dt_
        self.timings[kind + "_calls"] += 1
        return Rg, J

    def residual(self, x, t=None, hist=None):
        return self.residual_and_jacobian(x, t, hist, jacobian=False)[0]

    def extend_mesh(self, x: np.ndarray) -> np.ndarray:
        """``x`` with the fluid mesh's displacement re-solved from the mesh-motion equation for
        the displacement it has on the solid and the outer boundary: the extension this
        problem's mesh motion gives (its stiffening and radius): one linear solve, with the block
        factorised once per problem, since the equation's coefficients live on the reference mesh. A prescribed motion starts from it,
        so that a scaled recording does not start from a scaled — possibly tangled — mesh."""
        if not self.moving or self.fluid is None:
            return np.array(x, dtype=float)
        from scipy.sparse.linalg import splu

        y = np.array(x, dtype=float)
        if self._mesh_block is None:  # the rows and factorised block, the same for every state
            f, s = self.free, 2 * self.N2
            rows = f[np.flatnonzero((f >= s) & (f < 2 * s) & ~np.isin((f - s) // 2, self.solid_dofs))]
            J = self.residual_and_jacobian(y, None, None, jacobian=True)[1]
            at = np.searchsorted(f, rows)
            self._mesh_block = (rows, splu(J[at][:, at].tocsc()))
        rows, lu = self._mesh_block
        y[rows] -= lu.solve(self.residual(y)[rows])
        return y

    # ------------------------------------------------------------------ data
    def dirichlet_values(self, t: float | None) -> np.ndarray:
        """Block vector with the Dirichlet data at time ``t`` (``None``: steady, full inflow)."""
        g = np.zeros(self.ndofs)
        if self.inflow_dofs.size:
            g[self.inflow_dofs] = self.inlet.factor(t) * self.inflow_shape
        if self.prescribed is not None and t is not None:
            g[self.prescribed.indices] = self.prescribed.values(t)
        return g

    def apply_dirichlet(self, x: np.ndarray, t: float | None) -> np.ndarray:
        y = np.array(x, dtype=float)
        y[self.dirichlet] = self.dirichlet_values(t)[self.dirichlet]
        return y

    def scales(self) -> dict[str, float]:
        """Reference velocity [m/s], length [m] and pressure [Pa] for relative step norms."""
        L = float(np.ptp(self.mesh.p[1]))
        if self.fluid is not None:
            U = abs(self.inlet.mean_velocity) or 1.0
            P = self.fluid.rho * U**2 + self.fluid.mu * U / L
        else:
            U = float(np.sqrt(self.solid.shear_modulus / self.solid.rho))
            P = self.solid.shear_modulus
        return {"velocity": U, "length": L, "pressure": P}

    def step_norm(self, dx: np.ndarray, x: np.ndarray) -> float:
        """Relative size of a Newton update: max over v, u, p of |δ|∞ / max(|x|∞, 1e-6·scale)."""
        sc = self.scales()
        out = 0.0
        parts = self.split(dx)
        cur = self.split(x)
        for key, ref in (("v", sc["velocity"]), ("u", sc["length"]), ("p", sc["pressure"])):
            if key in parts and parts[key].size:
                den = max(float(np.max(np.abs(cur[key]))), 1e-6 * ref)
                out = max(out, float(np.max(np.abs(parts[key]))) / den)
        return out

    # ------------------------------------------------------------------ diagnostics
    def forces(self, x: np.ndarray, hist: dict | None = None) -> tuple[float, float]:
        """Drag and lift [N/m] of the fluid on the body (rigid part and elastic interface).

        Volume (residual) method with the *unsteady* fluid residual: minus the fluid rows of the
        body's velocity nodes, so the value is right away from steady state too.
        """
        if self.fluid is None:
            return float("nan"), float("nan")
        R = self.residual_and_jacobian(x, None, hist, jacobian=False, groups=FLUID_GROUPS)[0]
        bnd = self.mesh.boundaries
        full2 = skfem.Basis(self.mesh, ElementTriP2(), intorder=1)
        d = np.unique(np.concatenate([full2.get_dofs(bnd[b]).all() for b in self.body_boundaries]))
        return -float(R[self.index(0, d)].sum()), -float(R[self.index(1, d)].sum())

    def check(self, x: np.ndarray, min_det: float | None = None) -> dict:
        """Mesh and solid health after a step: ``ok`` is False (with a reason naming where) when
        det F of the mesh map or of the solid drops below ``min_det`` at a quadrature point —
        before any element inverts."""
        min_det = self.min_det_limit if min_det is None else min_det
        d = self.min_det(x)
        checked = [g for g in self.groups if g.active_fields is None]  # a fixed mesh has det F = 1
        rec = {f"min_det_{g.name}": d[g.name] for g in checked}
        for g in checked:
            if d[g.name] < min_det:
                el = d[g.name + "_element"]
                c = self.mesh.p[:, self.mesh.t[:3, el]].mean(axis=1)
                return {"ok": False, "record": rec,
                        "reason": (f"det F = {d[g.name]:.3g} < {min_det} in the {g.name} element {el} "
                                   f"at (x, y) = ({c[0]:.4g}, {c[1]:.4g}) m: the "
                                   + ("mesh-motion extension is tangling there" if g.name == "fluid"
                                      else "solid is compressed to inversion there"))}
        return {"ok": True, "record": rec}

    def nearest_dof(self, point: Sequence[float]) -> int:
        """The scalar P2 dof closest to ``point``."""
        d2 = (self.doflocs[0] - point[0]) ** 2 + (self.doflocs[1] - point[1]) ** 2
        return int(np.argmin(d2))

    def min_det(self, x: np.ndarray) -> dict[str, float]:
        """Minimum of J = det(I + ∇u) at the quadrature points, per group (1 on a fixed mesh)."""
        out = {}
        for g in self.groups:
            if g.active_fields is not None:  # the fluid where the mesh is held fixed
                continue
            if not self.moving:
                out[g.name] = 1.0
                continue
            Z = self._Z(g, x)
            gu = Z[2:4, 1:3]
            J = (1 + gu[0, 0]) * (1 + gu[1, 1]) - gu[0, 1] * gu[1, 0]
            out[g.name] = float(J.min())
            out[g.name + "_element"] = int(g.elements[np.unravel_index(np.argmin(J), J.shape)[0]])
        return out
