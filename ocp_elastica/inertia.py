"""Inertia of symmetric (KKT) matrices: how many negative eigenvalues, without computing them.

Dense: Bunch–Kaufman LDLᵀ (scipy.linalg.ldl) and Sylvester's law, block by block. Sparse, with
a banded block (the θ nodes of a collocation NLP, bandwidth ~ d): an LDLᵀ of the banded block in
its natural order with diagonal pivots, and the small dense Schur complement of the rest
(Haynsworth: inertia(A) = inertia(T) + inertia(A/T)).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg
import scipy.sparse
import scipy.sparse.linalg


class Singular(ArithmeticError):
    """The matrix is singular to working precision: its inertia has zeros."""


def negatives_dense(A: np.ndarray, rel_tol: float = 1e-13, strict: bool = True) -> int:
    """Number of negative eigenvalues of a dense symmetric matrix. A vanishing pivot (a zero
    eigenvalue to working precision) raises Singular when `strict`, else it counts as non-negative."""
    if A.shape[0] == 0:
        return 0
    _, d, _ = scipy.linalg.ldl(A)
    n, k, neg = d.shape[0], 0, 0
    tol = rel_tol * max(1.0, float(np.max(np.abs(d))))
    while k < n:
        if k + 1 < n and d[k + 1, k] != 0.0:  # a 2×2 block: one eigenvalue of each sign when det < 0
            det = d[k, k] * d[k + 1, k + 1] - d[k + 1, k] ** 2
            if abs(det) <= tol**2:
                if strict:
                    raise Singular("a 2×2 pivot block vanishes")
                neg += int(d[k, k] + d[k + 1, k + 1] < 0)
            else:
                neg += 1 if det < 0 else (2 if d[k, k] + d[k + 1, k + 1] < 0 else 0)
            k += 2
        else:
            if abs(d[k, k]) <= tol:
                if strict:
                    raise Singular("a pivot vanishes")
            else:
                neg += int(d[k, k] < 0)
            k += 1
    return neg


def negatives(A, band: np.ndarray, strict: bool = True) -> int:
    """Number of negative eigenvalues of a sparse symmetric matrix whose rows/columns `band` form a
    banded block that factors without pivoting (as the θ-node block of a collocation KKT matrix).
    `strict` as in negatives_dense, for the Schur complement."""
    A = scipy.sparse.csc_matrix(A)
    n = A.shape[0]
    dense = np.setdiff1d(np.arange(n), band)
    T = A[band][:, band]
    C = A[band][:, dense].toarray()
    D = A[dense][:, dense].toarray()
    lu = scipy.sparse.linalg.splu(T.tocsc(), permc_spec="NATURAL", diag_pivot_thresh=0.0,
                                  options={"SymmetricMode": True})
    if np.any(lu.perm_r != np.arange(band.size)):  # pragma: no cover - a row interchange happened
        raise RuntimeError("inertia: pivoting in the banded LDLᵀ")
    d = lu.U.diagonal()
    S = D - C.T @ lu.solve(C)
    return int(np.sum(d < 0)) + negatives_dense(0.5 * (S + S.T), rel_tol=1e-12, strict=strict)
