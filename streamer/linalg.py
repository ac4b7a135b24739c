"""Sparse direct solvers: MKL Pardiso (pypardiso) where available, SciPy otherwise.

Both give the same answers to round-off; :func:`factorize` returns a callable that solves with a
reusable factorisation, which Newton loops and time steppers keep while the matrix is unchanged.
"""

from __future__ import annotations

import functools
import logging
from typing import Callable

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

log = logging.getLogger(__name__)

SOLVERS = ("auto", "pardiso", "scipy")


@functools.lru_cache(maxsize=1)
def _point_pypardiso_at_mkl() -> None:
    """Tell pypardiso where MKL's runtime library is, when it is in this Python's ``lib``.

    Without ``PYPARDISO_MKL_RT`` pypardiso searches all of ``sys.prefix`` recursively, on import
    and on every solver it makes (about 0.3 s each here). A user's own setting is kept.
    """
    import glob
    import os
    import sys

    if "PYPARDISO_MKL_RT" not in os.environ:
        found = sorted(glob.glob(f"{sys.prefix}/lib/libmkl_rt.so*") + glob.glob(f"{sys.prefix}/lib/libmkl_rt*.dylib"),
                       key=len)
        if found:
            os.environ["PYPARDISO_MKL_RT"] = found[0]


def pardiso_available() -> bool:
    """True when pypardiso (MKL Pardiso) imports on this platform."""
    _point_pypardiso_at_mkl()
    try:
        import pypardiso  # noqa: F401
    except Exception:  # pragma: no cover - platform without MKL
        return False
    return True


def resolve(solver: str = "auto") -> str:
    """Name of the backend that ``solver`` selects ("pardiso" or "scipy")."""
    if solver not in SOLVERS:
        raise ValueError(f"linear solver {solver!r} is not one of {SOLVERS}")
    if solver == "auto":
        return "pardiso" if pardiso_available() else "scipy"
    if solver == "pardiso" and not pardiso_available():
        raise RuntimeError("linear solver 'pardiso' requested but pypardiso is not installed")
    return solver


#: below this many unknowns "auto" uses SciPy's SuperLU (Pardiso's fixed cost dominates; above,
#: Pardiso factorises 1.4–3.7× faster: 28k 0.40 vs 0.56 s, 110k 2.5 vs 9.0 s — bench_linear.py)
SMALL_SYSTEM = 20_000


#: Pardiso settings (1-based iparm) for our saddle-point and convection-dominated matrices:
#: METIS ordering, up to 10 steps of iterative refinement, pivot perturbation 1e-13, scaling and
#: the *improved* weighted matching (13 = 2). With MKL's defaults (13 = 1) Pardiso returned a
#: wrong solution, silently, for a 154k-unknown Navier–Stokes Jacobian (see bench_linear.py).
PARDISO_IPARM = {1: 1, 2: 2, 8: 10, 10: 13, 11: 1, 13: 2}
#: a direct solve whose relative residual exceeds this is redone with SuperLU
RESIDUAL_CHECK = 1e-8


def _same_pattern(A: sp.csr_matrix, B: sp.csr_matrix | None) -> bool:
    """True when the CSR matrices ``A`` and ``B`` have one sparsity pattern (shape, indptr, indices)."""
    return (B is not None and A.shape == B.shape and A.nnz == B.nnz
            and np.array_equal(A.indptr, B.indptr) and np.array_equal(A.indices, B.indices))


class _PardisoFactor:
    """Pardiso factorisations of matrices that share a sparsity pattern; residual-checked solves.

    :meth:`factorize` runs MKL's analysis (ordering, symbolic factorisation, scaling and matching)
    only when the pattern is new (phase 12), and otherwise the numerical factorisation alone
    (phase 22): on the standard streamer's 34k-unknown FSI Jacobians 0.16 s per factorisation
    instead of 0.79 s, averaged over a 30-step run (``verification/bench_fsi.py``, 13
    factorisations). A solve is phase 33 on the current factors and
    its residual is checked. If a reused analysis gives an inaccurate solve, the matrix is
    analysed afresh and solved again; if that fails too, SuperLU solves it. Frees MKL's memory
    when garbage-collected.
    """

    def __init__(self, refinement: int | None = None, check: float | None = None):
        import os

        _point_pypardiso_at_mkl()
        import pypardiso

        self._ps = pypardiso.PyPardisoSolver()
        # pypardiso searches the file system for mkl_rt on every construction; remember it
        os.environ.setdefault("PYPARDISO_MKL_RT", self._ps.libmkl._name)
        self._ps.set_matrix_type(11)  # real nonsymmetric
        for k, v in PARDISO_IPARM.items():
            self._ps.set_iparm(k, v)
        self._refinement = PARDISO_IPARM[8] if refinement is None else int(refinement)
        self._ps.set_iparm(8, self._refinement)
        self._A: sp.csr_matrix | None = None         # the matrix of the current factors
        self._analysed: sp.csr_matrix | None = None  # the matrix the analysis was made for
        self._fallback = None
        self._index_for: sp.csr_matrix | None = None  # the matrix of the cached 1-based indices
        self._index: tuple[np.ndarray, np.ndarray] | None = None
        self._check = RESIDUAL_CHECK if check is None else float(check)
        self.generation = 0
        self.counts = {"analyses": 0, "factorizations": 0, "reanalyses": 0, "superlu": 0}

    def _one_based(self, A: sp.csr_matrix) -> tuple[np.ndarray, np.ndarray]:
        """Pardiso's 1-based int32 (indptr, indices) of ``A``, kept while the pattern is the same."""
        if self._index_for is not A:
            if self._index_for is None or not _same_pattern(A, self._index_for):
                self._index = (A.indptr.astype(np.int32) + 1, A.indices.astype(np.int32) + 1)
            self._index_for = A
        return self._index

    def _phase(self, phase: int, A: sp.csr_matrix, b: np.ndarray) -> np.ndarray:
        """One call of MKL's ``pardiso`` (the handle and iparm of the pypardiso solver).

        pypardiso's own call converts the index arrays on every solve (4–5 ms for a 1.1M-entry
        Jacobian); here they are converted once per pattern.
        """
        import ctypes

        ps = self._ps
        ps.set_iparm(12, 0)  # CSR input: solve A x = b
        ia, ja = self._one_based(A)
        b = np.asfortranarray(b, dtype=float)
        x = np.zeros_like(b)
        data = np.ascontiguousarray(A.data, dtype=float)
        err = ctypes.c_int32(0)
        i32, f64 = ctypes.POINTER(ctypes.c_int32), ctypes.POINTER(ctypes.c_double)
        one = ctypes.c_int32(1)
        ps._mkl_pardiso(ps.pt.ctypes.data_as(ctypes.POINTER(ps._pt_type[0])), ctypes.byref(one),
                        ctypes.byref(one), ctypes.byref(ctypes.c_int32(ps.mtype)),
                        ctypes.byref(ctypes.c_int32(phase)), ctypes.byref(ctypes.c_int32(A.shape[0])),
                        data.ctypes.data_as(f64), ia.ctypes.data_as(i32), ja.ctypes.data_as(i32),
                        ps.perm.ctypes.data_as(i32),
                        ctypes.byref(ctypes.c_int32(1 if b.ndim == 1 else b.shape[1])),
                        ps.iparm.ctypes.data_as(i32), ctypes.byref(ctypes.c_int32(ps.msglvl)),
                        b.ctypes.data_as(f64), x.ctypes.data_as(f64), ctypes.byref(err))
        if err.value != 0:
            import pypardiso

            raise pypardiso.pardiso_wrapper.PyPardisoError(err.value)
        return np.ascontiguousarray(x)

    def factorize(self, A: sp.csr_matrix) -> None:
        """Factorise ``A`` (CSR, sorted indices), reusing the analysis when its pattern is known."""
        if A.shape[0] != A.shape[1] or not np.diff(A.indptr).all():
            raise ValueError(f"matrix of shape {A.shape} is not square or has an empty row")
        zero = np.zeros((A.shape[0], 1))
        if _same_pattern(A, self._analysed):
            self._phase(22, A, zero)
        else:
            self._phase(12, A, zero)
            self._analysed = A
            self.counts["analyses"] += 1
        self.counts["factorizations"] += 1
        self._A, self._fallback = A, None
        self.generation += 1

    def _accurate(self, x: np.ndarray, b: np.ndarray, nb: float) -> bool:
        return bool(np.linalg.norm(self._A @ x - b) <= self._check * nb)

    def solve(self, b: np.ndarray) -> np.ndarray:
        b = np.ascontiguousarray(b, dtype=float)
        if self._fallback is not None:
            return self._fallback.solve(b)
        x = self._phase(33, self._A, b)
        nb = float(np.linalg.norm(b))
        if nb == 0 or self._accurate(x, b, nb):
            return x
        if self._refinement < PARDISO_IPARM[8]:
            # fewer refinement steps than the default were asked for: allow them for this solve
            self._ps.set_iparm(8, PARDISO_IPARM[8])
            x = self._phase(33, self._A, b)
            self._ps.set_iparm(8, self._refinement)
            if self._accurate(x, b, nb):
                log.debug("Pardiso: refinement raised to %d steps", PARDISO_IPARM[8])
                return x
        if self._analysed is not self._A:
            # the analysis (scaling, matching, pivot order) was made for other values: redo it
            self._phase(12, self._A, np.zeros((b.size, 1)))
            self._analysed = self._A
            self.counts["reanalyses"] += 1
            x = self._phase(33, self._A, b)
            if self._accurate(x, b, nb):
                log.debug("Pardiso: solve accurate after a fresh analysis")
                return x
        log.warning("Pardiso solve inaccurate (relative residual %.1e); using SuperLU",
                    np.linalg.norm(self._A @ x - b) / nb)
        self.counts["superlu"] += 1
        self._fallback = spla.splu(sp.csc_matrix(self._A))
        return self._fallback.solve(b)

    def __del__(self):  # pragma: no cover - timing of GC
        try:
            self._ps.free_memory(everything=True)
        except Exception:
            pass


class Factorizer:
    """Factorises a sequence of matrices (Newton's Jacobians), keeping what their common sparsity
    pattern allows: with Pardiso the analysis is made once per pattern (:class:`_PardisoFactor`);
    SuperLU has no such reuse and factorises afresh.

    ``check``: the largest relative residual ‖A x − b‖ / ‖b‖ a Pardiso solve may leave before
    it is refined further, re-analysed or handed to SuperLU (default :data:`RESIDUAL_CHECK`).

    ``factorizer(A)`` returns ``solve(b) -> x`` for ``A``. Pardiso keeps one set of factors, so a
    ``solve`` returned before the latest ``factorizer(A)`` is out of date: it raises
    :class:`RuntimeError` rather than solve with another matrix. Whoever needs several
    factorisations alive at once (one per phase of a replayed cycle, say) keeps one
    ``Factorizer`` for each.
    """

    def __init__(self, solver: str = "auto", refinement: int | None = None,
                 check: float | None = None):
        resolve(solver)  # an unknown name is an error here, not at the first matrix
        if check is not None and not 0 < check < 1:
            raise ValueError(f"Factorizer: check = {check!r} must lie in (0, 1)")
        self.solver, self.refinement, self.check = solver, refinement, check
        self._pardiso: _PardisoFactor | None = None

    @property
    def counts(self) -> dict:
        """Pardiso's analyses, factorisations, re-analyses and SuperLU fallbacks so far."""
        return dict(self._pardiso.counts) if self._pardiso is not None else {}

    def __call__(self, A: sp.spmatrix) -> Callable[[np.ndarray], np.ndarray]:
        backend = resolve(self.solver)
        if self.solver == "auto" and A.shape[0] < SMALL_SYSTEM:
            backend = "scipy"
        if backend == "scipy":
            lu = spla.splu(sp.csc_matrix(A))
            return lambda b: lu.solve(np.asarray(b, dtype=float))
        A = sp.csr_matrix(A, dtype=float)
        A.sort_indices()
        if self._pardiso is None:
            self._pardiso = _PardisoFactor(self.refinement, self.check)
        pf = self._pardiso
        pf.factorize(A)
        generation = pf.generation

        def solve(b: np.ndarray) -> np.ndarray:
            if pf.generation != generation:
                raise RuntimeError("this factorisation was replaced by a newer one of the same "
                                   "Factorizer; keep one Factorizer per live factorisation")
            return pf.solve(b)

        solve.factor = pf  # for tests and diagnostics
        return solve


def factorize(A: sp.spmatrix, solver: str = "auto", refinement: int | None = None
              ) -> Callable[[np.ndarray], np.ndarray]:
    """Factorise the square sparse matrix ``A`` once; return ``solve(b) -> x``.

    ``"auto"`` picks Pardiso when it is installed and the system has at least
    :data:`SMALL_SYSTEM` unknowns, SciPy's SuperLU otherwise; both give the same answer.
    ``refinement``: Pardiso's maximum number of iterative-refinement steps per solve (default
    :data:`PARDISO_IPARM`'s 10). Each solve's residual is checked either way, so a smaller value
    only trades back-solve time (FSI chord steps: 18 ms instead of 50–150 ms at 22k unknowns)
    against an occasional second solve. A sequence of matrices with one pattern (Newton's
    Jacobians) is factorised faster by one :class:`Factorizer`, which reuses Pardiso's analysis.
    """
    return Factorizer(solver, refinement)(A)


def solve(A: sp.spmatrix, b: np.ndarray, solver: str = "auto") -> np.ndarray:
    """Solve ``A x = b`` once with the selected direct solver."""
    return factorize(A, solver)(b)
