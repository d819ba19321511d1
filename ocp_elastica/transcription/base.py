"""The Transcription protocol: how one phase's θ(τ), τ ∈ [0, 1], is represented, differentiated,
integrated, interpolated and moved between meshes.

The formulation (energy terms, constraints), the NLP and the solvers see a scheme only through
this interface; `Mesh.transcription` gives the one a mesh asks for (`Mesh.family`).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from functools import cache, cached_property
from typing import TYPE_CHECKING, Any

import numpy as np
import scipy.sparse

if TYPE_CHECKING:
    from .mesh import Mesh


@dataclass(frozen=True)
class NodalScheme:
    """A local rule on the unit interval: d + 1 interpolation nodes (0 and 1 among them) and a
    quadrature whose points are some of those nodes.

    nodes: the d + 1 local nodes, increasing, nodes[0] = 0, nodes[-1] = 1. bary: their barycentric
    weights. diff: (d + 1) × (d + 1), the derivative at node i of the Lagrange basis function j.
    weights: the quadrature weights at the nodes `quad_nodes` (indices into nodes), summing to 1.
    """

    degree: int
    nodes: np.ndarray = field(repr=False)
    bary: np.ndarray = field(repr=False)
    diff: np.ndarray = field(repr=False)
    weights: np.ndarray = field(repr=False)
    quad_nodes: tuple[int, ...] = ()


_QUADRATURE_ROWS_FROM = ("value_operator", "derivative_operator", "_quad")  # (local_quadrature_rows reproduces them)


@cache
def _leggauss(points: int) -> tuple[np.ndarray, np.ndarray]:
    """numpy's Gauss–Legendre points and weights on [−1, 1], computed once per count (read-only arrays)."""
    xg, wg = np.polynomial.legendre.leggauss(points)
    xg.flags.writeable = wg.flags.writeable = False
    return xg, wg


def barycentric(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Barycentric weights of nodes t and the differentiation matrix of their Lagrange basis."""
    n = t.size
    bary = np.array([1.0 / np.prod([t[j] - t[k] for k in range(n) if k != j]) for j in range(n)])
    diff = np.zeros((n, n))
    for i in range(n):
        for j in range(n):
            if i != j:
                diff[i, j] = bary[j] / bary[i] / (t[i] - t[j])
        diff[i, i] = -diff[i].sum()
    return bary, diff


def lagrange_basis(sch: Any, x: np.ndarray, derivative: int = 0) -> np.ndarray:
    """Lagrange basis of the scheme's d + 1 nodes (or its first/second derivative) at local points x:
    an array (len(x), d + 1). `sch` is any object with `nodes` and `bary` (a NodalScheme)."""
    if derivative not in (0, 1, 2):
        raise ValueError("derivative must be 0, 1 or 2")
    t = sch.nodes
    n = t.size
    x = np.asarray(x, dtype=float)
    if derivative == 0:
        return _values_basis(x.ravel(), t, sch.bary)
    out = np.empty((x.size, n))
    for j in range(n):  # the product formula (stable enough for d ≤ 12 on [0, 1])
        others = [k for k in range(n) if k != j]
        out[:, j] = _product_derivative(x, t, others, derivative) * sch.bary[j]
    return out


def _values_basis(x: np.ndarray, t: np.ndarray, bary: np.ndarray) -> np.ndarray:
    """lagrange_basis(…, derivative=0): out[:, j] = Π_{k ≠ j} (x − t_k) · bary_j, the factors multiplied in the
    order of k as the loop over j did (one reduction over all j at once: the same products, bitwise)."""
    n = t.size
    if n == 1:
        return np.ones((x.size, 1)) * bary[0]
    others = np.array([[k for k in range(n) if k != j] for j in range(n)])  # (n, n − 1)
    diff = x[None, :] - t[:, None]  # (n, m): x − t_k, row k
    prods = np.multiply.reduce(diff[others.T], axis=0)  # (n, m): over the n − 1 factors in order
    return (prods * bary[:, None]).T.copy()


def _product_derivative(x: np.ndarray, t: np.ndarray, others: list[int], derivative: int) -> np.ndarray:
    """The `derivative`-th derivative of Π_{k ∈ others} (x − t_k) at x."""
    if derivative == 0:
        return np.prod([(x - t[k]) for k in others], axis=0)
    acc = np.zeros_like(x)
    for m in others:
        if derivative == 1:
            acc += np.prod([(x - t[k]) for k in others if k != m], axis=0)
            continue
        for q in others:
            if q != m:
                acc += np.prod([(x - t[k]) for k in others if k not in (m, q)], axis=0)
    return acc


class Transcription(ABC):
    """Base class of the collocation schemes: the discrete representation of one phase's angle θ(τ).

    τ ∈ [0, 1] is the unit phase coordinate (s = s0 + L τ on a phase of start s0 and length L,
    so d/ds = (1/L) d/dτ); the formulation, the NLP, the solvers and the analysis see a scheme
    only through the members below, and rely on nothing else.

    To implement a new scheme:

        1. Subclass Transcription; the constructor takes the Mesh only.
        2. Give a static ``local_rule(degree) -> NodalScheme`` (raising ValueError for a degree it
           does not support), the properties ``scheme``, ``order`` and ``exactness``, and the
           class attribute ``name``.
        3. Register it in ``mesh.families()``; ``Mesh(..., family=name)`` then selects it.

    The other members are implemented here from the local rule, for any rule whose nodes
    include both interval ends and whose quadrature points are nodes; a rule without that
    property overrides them and must keep the same contract.

    Parameters
    ----------
    mesh : Mesh
        Breaks 0 = t_0 < … < t_N = 1, the degree d and the family (the scheme's name).

    Attributes
    ----------
    name : str
        The family name ('radau', 'lobatto').
    degree, intervals, n_nodes : int
        d, N and the number of θ nodes per phase, N d + 1.
    scheme : NodalScheme
        The local rule on the unit interval (nodes, barycentric weights, diff, weights).
    order : int
        Nodal order p: free boundaries and end angles err by O(h^p) on smooth solutions
        (observed against closed forms: tests/physics/test_convergence.py, tests/physics/test_transcription_order.py).
        The certificate's error estimate credits exactly this order.
    exactness : int
        The quadrature integrates piecewise polynomials of this degree exactly.

    Representation (invariants)
    ---------------------------
    θ is a continuous piecewise polynomial of degree d on the N intervals, stored as its
    values at the nodes ``node_tau()`` (increasing, n_nodes of them). Node 0 is τ = 0, node
    n_nodes − 1 is τ = 1, node k d is the break t_k: interval ends are nodes, shared by
    neighbours. So a phase's end values are its first and last nodal values
    (``end_values``) and θ-continuity between phases is an equality of two unknowns.

    Methods
    -------
    node_tau() -> ndarray (n_nodes,)
        Node positions τ.
    end_values(values) -> (θ(0), θ(1))
        Of nodal values (numpy or CasADi SX), without arithmetic.
    quadrature_tau() -> ndarray (n_quad,); quadrature_weights() -> ndarray (n_quad,)
        Points and weights on [0, 1], Σ w = 1; a point shared by two intervals appears once per
        interval. ∫_0^1 f dτ ≈ Σ_q w_q f(τ_q).
    value_operator(), derivative_operator() -> sparse (n_quad × n_nodes)
        V, D: the values and the τ-derivatives at the quadrature points of the interval's
        polynomial (one-sided: the polynomial of the interval the point belongs to). The energy
        of a density e(s, θ, θ') on a phase is L Σ_q w_q e(s0 + L τ_q, (Vθ)_q, (Dθ)_q / L).
    interpolation_matrix(tau, derivative=0) -> sparse (len(tau) × n_nodes); interpolate(values,
    tau, derivative=0) -> ndarray (len(tau),)
        The polynomial (derivative 0) or its first or second τ-derivative at any τ ∈ [0, 1] (a
        break belongs to the interval on its right; τ = 1 to the last). Exact for piecewise
        polynomials of degree ≤ d; reproduces nodal values at the nodes.
    gauss(points) -> (tau, weights)
        Gauss–Legendre points and weights, ``points`` per interval, for integrals of smooth
        functions of the representation (exact to degree 2 points − 1 per interval).
    mass_matrix() -> sparse (n_nodes × n_nodes), symmetric positive definite
        M_ij = ∫_0^1 φ_i φ_j dτ exactly (φ_j the nodal basis): vᵀ M v = ∫ v(τ)² dτ.
    transfer_to(target) -> sparse (target.n_nodes × n_nodes)
        The nodal values on ``target`` (any scheme) of this representation's polynomial: an
        identity of functions when the target can represent it (its breaks include these, its
        degree ≥ d).
    companion() -> Transcription | None
        The coarser transcription of the same scheme the error estimate compares with: every
        other break, on one interval the degree d − 1, None when there is none.
    coarsening_ratio(companion) -> float
        Ratio of the interval sizes (2 for a coarsened mesh, 1 for a degree companion).
    """

    name: str = ""  # the scheme's name, as `Mesh.family` spells it

    def __init__(self, mesh: Mesh):
        self.mesh = mesh

    # -- the local rule ------------------------------------------------------------------------
    @property
    @abstractmethod
    def scheme(self) -> NodalScheme:
        """The local rule on the unit interval."""

    @property
    @abstractmethod
    def order(self) -> int:
        """Nodal order p of free boundaries and end angles (error O(h^p))."""

    @property
    @abstractmethod
    def exactness(self) -> int:
        """Degree of exactness of the quadrature on each interval."""

    # -- layout --------------------------------------------------------------------------------
    @property
    def degree(self) -> int:
        return self.mesh.degree

    @property
    def intervals(self) -> int:
        return self.mesh.intervals

    @property
    def n_nodes(self) -> int:
        return self.intervals * self.degree + 1

    def node_tau(self) -> np.ndarray:
        """The n_nodes node positions τ ∈ [0, 1]."""
        b = np.asarray(self.mesh.breaks)
        inner = (b[:-1, None] + np.diff(b)[:, None] * self.scheme.nodes[None, 1:]).ravel()
        return np.concatenate([[0.0], inner])

    def end_values(self, values):
        """(θ(0), θ(1)) of nodal values (numpy or CasADi): the first and the last node."""
        return values[0], values[self.n_nodes - 1]

    # -- quadrature ----------------------------------------------------------------------------
    @cached_property
    def _quad(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(interval of each point, node index of each point, local node of each point)."""
        local = np.asarray(self.scheme.quad_nodes, dtype=int)
        k = np.repeat(np.arange(self.intervals), local.size)
        loc = np.tile(local, self.intervals)
        return k, k * self.degree + loc, loc

    def quadrature_tau(self) -> np.ndarray:
        return self.node_tau()[self._quad[1]]

    def quadrature_weights(self) -> np.ndarray:
        h = self.mesh.widths
        return (h[:, None] * self.scheme.weights[None, :]).ravel()

    def value_operator(self) -> scipy.sparse.csc_matrix:
        k, node, _ = self._quad
        n = node.size
        return scipy.sparse.csc_matrix((np.ones(n), (np.arange(n), node)), shape=(n, self.n_nodes))

    def derivative_operator(self) -> scipy.sparse.csc_matrix:
        d, h = self.degree, self.mesh.widths
        k, _, loc = self._quad
        rows = np.repeat(np.arange(k.size), d + 1)
        cols = (k[:, None] * d + np.arange(d + 1)[None, :]).ravel()
        vals = (self.scheme.diff[loc, :] / h[k][:, None]).ravel()
        return scipy.sparse.csc_matrix((vals, (rows, cols)), shape=(k.size, self.n_nodes))

    def gauss(self, points: int) -> tuple[np.ndarray, np.ndarray]:
        """Gauss–Legendre points τ and weights, `points` per interval, on [0, 1]."""
        xg, wg = _leggauss(points)
        b, h = np.asarray(self.mesh.breaks), self.mesh.widths
        tau = (b[:-1, None] + h[:, None] * (xg[None, :] + 1) / 2).ravel()
        return tau, (h[:, None] * wg[None, :] / 2).ravel()

    def local_quadrature_rows(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The rows of value_operator() and derivative_operator() on each interval's d + 1 nodes k d … k d + d,
        without the sparse matrices (the same numbers): V0 (n_q, d + 1), the same on every interval, and
        D (N, n_q, d + 1), n_q the quadrature points per interval. None for a scheme that overrides them."""
        cls = type(self)
        if any(getattr(cls, a) is not getattr(Transcription, a) for a in _QUADRATURE_ROWS_FROM):
            return None
        local = np.asarray(self.scheme.quad_nodes, dtype=int)
        V0 = np.zeros((local.size, self.degree + 1))
        V0[np.arange(local.size), local] = 1.0
        D = 0.0 + self.scheme.diff[local, :][None, :, :] / self.mesh.widths[:, None, None]  # (0.0 +: as summed)
        return V0, D

    def interval_interpolation(self, tau, per: int) -> np.ndarray | None:
        """The rows of interpolation_matrix(tau) on each interval's d + 1 nodes, as an array (N, per, d + 1),
        when tau holds `per` points in each interval in turn (else None): the same numbers, without the
        sparse matrix."""
        k, x, _ = self._locate(tau)
        if type(self).interpolation_matrix is not Transcription.interpolation_matrix or (
                k.size != self.intervals * per or np.any(k != np.repeat(np.arange(self.intervals), per))):
            return None
        return 0.0 + lagrange_basis(self.scheme, x).reshape(self.intervals, per, self.degree + 1)

    # -- dense output --------------------------------------------------------------------------
    def _locate(self, tau) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        b = np.asarray(self.mesh.breaks)
        tau = np.atleast_1d(np.asarray(tau, dtype=float))
        k = np.clip(np.searchsorted(b, tau, side="right") - 1, 0, self.intervals - 1)
        h = b[k + 1] - b[k]
        return k, (tau - b[k]) / h, h

    def interpolate(self, values: np.ndarray, tau, derivative: int = 0) -> np.ndarray:
        """The polynomial of nodal `values` (or its τ-derivative 1 or 2) at τ."""
        d = self.degree
        k, x, h = self._locate(tau)
        idx = k[:, None] * d + np.arange(d + 1)[None, :]
        basis = lagrange_basis(self.scheme, x, derivative)
        return np.sum(basis * np.asarray(values)[idx], axis=1) / h**derivative

    def interpolation_matrix(self, tau, derivative: int = 0) -> scipy.sparse.csr_matrix:
        d = self.degree
        k, x, h = self._locate(tau)
        vals = lagrange_basis(self.scheme, x, derivative) / (h**derivative)[:, None]
        cols = k[:, None] * d + np.arange(d + 1)[None, :]
        rows = np.repeat(np.arange(k.size), d + 1)
        return scipy.sparse.csr_matrix((vals.ravel(), (rows, cols.ravel())), shape=(k.size, self.n_nodes))

    # -- metric and transfer -------------------------------------------------------------------
    def mass_matrix(self) -> scipy.sparse.csc_matrix:
        tau, w = self.gauss(self.degree + 1)  # exact for the products, of degree 2d
        V = self.interpolation_matrix(tau)
        return (V.T @ scipy.sparse.diags(w) @ V).tocsc()

    def transfer_to(self, target: Transcription) -> scipy.sparse.csr_matrix:
        return self.interpolation_matrix(target.node_tau())

    # -- error estimate ------------------------------------------------------------------------
    def companion(self) -> Transcription | None:
        mesh = self.mesh.companion()
        return None if mesh is None else mesh.transcription

    def coarsening_ratio(self, companion: Transcription) -> float:
        return self.intervals / companion.intervals

    def __repr__(self) -> str:
        return f"{type(self).__name__}(intervals={self.intervals}, degree={self.degree})"
