"""Sparse direct solvers: Pardiso and SuperLU give the same answers; a bad solve is caught."""

import numpy as np
import pytest
import scipy.sparse as sp

from streamer import linalg

pardiso = pytest.mark.skipif(not linalg.pardiso_available(), reason="pypardiso not installed")


def _saddle(n=400, m=150, seed=0):
    """An indefinite saddle-point matrix [[A, Bᵀ], [B, 0]] like a Taylor–Hood Jacobian."""
    rng = np.random.default_rng(seed)
    A = sp.random(n, n, 0.02, random_state=seed) + sp.eye(n) * 4
    B = sp.random(m, n, 0.05, random_state=seed + 1)
    B = B + sp.eye(m, n)
    return sp.bmat([[A, B.T], [B, None]], format="csr"), rng.standard_normal(n + m)


@pardiso
def test_pardiso_and_superlu_agree_on_saddle_point():
    K, b = _saddle()
    x1 = linalg.solve(K, b, "scipy")
    x2 = linalg.solve(K, b, "pardiso")
    assert np.linalg.norm(K @ x1 - b) < 1e-10 * np.linalg.norm(b)
    np.testing.assert_allclose(x2, x1, rtol=1e-8, atol=1e-10 * np.abs(x1).max())


@pardiso
def test_inaccurate_pardiso_solve_falls_back(monkeypatch):
    K, b = _saddle()
    solve = linalg.factorize(K, "pardiso")
    pf = solve.factor
    real = pf._phase
    monkeypatch.setattr(pf, "_phase", lambda ph, A, rhs: np.zeros_like(rhs) if ph == 33 else real(ph, A, rhs))
    x = solve(b)
    assert np.linalg.norm(K @ x - b) < 1e-10 * np.linalg.norm(b)
    assert pf.counts["superlu"] == 1


def _same_pattern_other_values(K, seed):
    """``K`` with its nonzero values perturbed by up to ±20 % (one sparsity pattern)."""
    K2 = K.copy()
    K2.data = K2.data * (1 + 0.2 * np.random.default_rng(seed).uniform(-1, 1, K2.nnz))
    return K2


@pardiso
def test_factorizer_reuses_the_analysis_of_one_pattern():
    K, b = _saddle()
    fz = linalg.Factorizer("pardiso")
    for seed in range(3):
        Ks = _same_pattern_other_values(K, seed)
        x = fz(Ks)(b)
        assert np.linalg.norm(Ks @ x - b) < 1e-10 * np.linalg.norm(b)
    assert fz.counts == {"analyses": 1, "factorizations": 3, "reanalyses": 0, "superlu": 0}
    K3, b3 = _saddle(n=300, m=100, seed=5)  # another pattern: analysed afresh
    x = fz(K3)(b3)
    assert np.linalg.norm(K3 @ x - b3) < 1e-10 * np.linalg.norm(b3)
    assert fz.counts["analyses"] == 2


@pardiso
def test_a_replaced_factorisation_refuses_to_solve():
    K, b = _saddle()
    fz = linalg.Factorizer("pardiso")
    old = fz(K)
    fz(_same_pattern_other_values(K, 1))
    with pytest.raises(RuntimeError, match="replaced by a newer one"):
        old(b)


@pardiso
def test_an_inaccurate_solve_on_a_reused_analysis_is_analysed_afresh(monkeypatch):
    K, b = _saddle()
    fz = linalg.Factorizer("pardiso")
    fz(K)
    K2 = _same_pattern_other_values(K, 2)
    solve = fz(K2)
    pf = solve.factor
    real = pf._phase
    calls = []

    def first_solves_wrong(ph, A, rhs):  # the solves on the stale analysis are wrong
        calls.append(ph)
        if ph == 33 and 12 not in calls:
            return np.zeros_like(rhs)
        return real(ph, A, rhs)

    monkeypatch.setattr(pf, "_phase", first_solves_wrong)
    x = solve(b)
    assert np.linalg.norm(K2 @ x - b) < 1e-10 * np.linalg.norm(b)
    assert pf.counts["reanalyses"] == 1 and pf.counts["superlu"] == 0


def test_factorizer_refuses_an_unknown_solver():
    with pytest.raises(ValueError, match="not one of"):
        linalg.Factorizer("mumps")


def test_unknown_solver_is_an_error():
    with pytest.raises(ValueError, match="not one of"):
        linalg.resolve("umfpack")
