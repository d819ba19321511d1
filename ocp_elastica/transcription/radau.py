"""Right Radau collocation of degree d on a mesh of N intervals.

Each interval [t_k, t_{k+1}] of the unit phase coordinate τ ∈ [0, 1] carries a
polynomial θ of degree d through d + 1 nodes: the interval start (τ = 0 in local
coordinates) and the d right Radau points c_1 < … < c_d = 1. The derivative of
that polynomial at the Radau points plays the role of the control u = θ'.
The quadrature of Π uses the Radau weights (exact for polynomials of degree
2d − 2), consistent with the collocation equations. Nodal order 2d − 1.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache, lru_cache

import numpy as np
import scipy.sparse

from .base import NodalScheme, Transcription, _leggauss, barycentric, lagrange_basis
from .mesh import Mesh

MAX_DEGREE = 12

__all__ = ["MAX_DEGREE", "Mesh", "RadauScheme", "RadauTranscription", "interpolate", "lagrange_basis", "radau",
           "radau_points", "transfer_matrix"]


@dataclass(frozen=True)
class RadauScheme(NodalScheme):
    """Nodes 0, c_1, …, c_d = 1, differentiation matrix and the d quadrature weights at c_1..c_d."""

    @property
    def collocation(self) -> np.ndarray:
        return self.nodes[1:]


def radau_points(degree: int) -> np.ndarray:
    """Right Radau points on [0, 1]: the roots of P_d − P_{d−1} on [−1, 1], mapped; the last is 1."""
    L = np.polynomial.legendre.Legendre
    poly = L.basis(degree) - L.basis(degree - 1)
    x = np.sort(poly.roots().real)
    dpoly = poly.deriv()
    for _ in range(3):  # polish the roots by Newton
        x = x - poly(x) / dpoly(x)
    x[-1] = 1.0
    return (x + 1.0) / 2.0


@cache
def radau(degree: int) -> RadauScheme:
    """The right Radau scheme of the given degree (1 ≤ degree ≤ MAX_DEGREE)."""
    if not 1 <= degree <= MAX_DEGREE:
        raise ValueError(f"degree must be an integer in [1, {MAX_DEGREE}], got {degree}")
    c = radau_points(degree)
    t = np.concatenate([[0.0], c])
    bary, diff = barycentric(t)
    # Radau weights: integrals of the Lagrange basis on the collocation points.
    xg, wg = _leggauss(degree + 2)  # (numpy's, computed once per count)
    xg, wg = (xg + 1) / 2, wg / 2
    weights = np.empty(degree)
    for j in range(degree):
        basis = np.prod([(xg - c[k]) / (c[j] - c[k]) for k in range(degree) if k != j], axis=0)
        weights[j] = np.sum(wg * basis)
    for arr in (t, bary, diff, weights):
        arr.setflags(write=False)
    return RadauScheme(degree, t, bary, diff, weights, tuple(range(1, degree + 1)))


class RadauTranscription(Transcription):
    """Right Radau: quadrature at the d Radau points of each interval (exact to degree 2d − 2);
    nodal order 2d − 1 (observed: tests/physics/test_convergence.py)."""

    name = "radau"
    local_rule = staticmethod(radau)

    @property
    def scheme(self) -> RadauScheme:
        return radau(self.degree)

    @property
    def order(self) -> int:
        return 2 * self.degree - 1

    @property
    def exactness(self) -> int:
        return 2 * self.degree - 2


def interpolate(mesh: Mesh, values: np.ndarray, tau: np.ndarray, derivative: int = 0) -> np.ndarray:
    """Evaluate the piecewise collocation polynomial (or its first/second τ-derivative) at τ."""
    return mesh.transcription.interpolate(values, tau, derivative)


@lru_cache(maxsize=64)
def transfer_matrix(source: Mesh, target: Mesh) -> scipy.sparse.csr_matrix:
    """Sparse T with T @ v = the source mesh's collocation polynomial of nodal values v at the target nodes."""
    return source.transcription.transfer_to(target.transcription)
