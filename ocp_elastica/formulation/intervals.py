"""The NLP's derivatives assembled from per-interval pieces: symbolic work independent of N, evaluation linear.

The integrals over free phases (energy densities, spans, chords) enter the outer expressions f(x, p, I),
g(x, p, I) as placeholders I (formulation/terms.py, ``Assembly(deferred=True)``). Each free phase's integrals
are sums over its N intervals of one SX Function F(θ_k, data_k, G, p) of the interval's d + 1 nodes θ_k, its
quadrature data (points, weights, differentiation rows), the other unknowns G it reads and the parameters.
The Lagrangian ℒ = σ f + λᵀ g is linear in I with coefficients μ(p, σ, λ) (checked here; otherwise
`NotSeparable` and the NLP builds one SX graph instead), so with z_k = (θ_k, G)

    ∇ℒ = ∂ℒ/∂x + J_Iᵀ μ,   ∇²ℒ = ∂²ℒ/∂x² + Σ_k scatter ∇²_z (μᵀF)(z_k),   ∂g/∂x = ∂g/∂x|_I + ∂g/∂I J_I,

J_I = Σ_k scatter ∂F/∂z (z_k): the derivatives are taken on the one-interval graph, F and its derivatives
are `map`ped over the intervals (one MX node per phase), and scattered into the global sparse matrices by
constant sparse matrices. The MX Functions are expanded to SX (linear in N) for evaluation speed.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Any

import casadi as ca
import numpy as np
import scipy.sparse

from ..lru import LRU
from .terms import Assembly, _selection

EXPAND_MAX = 30_000  # SX instructions (N × per-interval): up to this a much evaluated graph is expanded to SX


class NotSeparable(Exception):
    """The NLP does not split into per-interval pieces (the caller builds one SX graph instead)."""


@dataclass
class Piece:
    """The integrals over one free phase: one per-interval Function, mapped over the intervals."""

    slots: np.ndarray  # indices of its integrals in I
    fns: tuple[ca.Function, ...]  # (θ_k, data_k, G, p, μ) -> F; (F, nonzeros of ∂F/∂z); (…, nonzeros of ∇²_z μᵀF)
    zidx: np.ndarray  # (d + 1 + |G|, N): the x index of each entry of z_k
    data: np.ndarray  # (n_data, N): τ_q, w_q and the differentiation rows of each interval
    jac_rc: tuple[np.ndarray, np.ndarray]  # local (row, col) of the nonzeros of ∂F/∂z
    hess_rc: tuple[np.ndarray, np.ndarray]  # local (row, col) of the nonzeros of ∇²_z μᵀF

    @cached_property
    def data_dm(self) -> ca.DM:
        return ca.DM(np.asarray(self.data, dtype=float))  # (from the array: the same values, ~8× faster than a list)


def local_operators(tr) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per-interval quadrature of a transcription: τ (N, nq), w (N, nq), the value rows (nq, d + 1), the
    same on every interval, and the τ-derivative rows D (N, nq, d + 1), on the interval's nodes k d … k d + d."""
    N, d = tr.intervals, tr.degree
    tau, w = np.asarray(tr.quadrature_tau(), dtype=float), np.asarray(tr.quadrature_weights(), dtype=float)
    if tau.size % N:
        raise NotSeparable("quadrature points are not the same number on every interval")
    nq = tau.size // N
    fast = getattr(tr, "local_quadrature_rows", lambda: None)()
    if fast is not None and fast[0].shape[0] == nq:  # (the same numbers, without the sparse operators)
        return tau.reshape(N, nq), w.reshape(N, nq), *fast
    V, D = (local_rows(op, N, d, nq) for op in (tr.value_operator(), tr.derivative_operator()))
    if not np.array_equal(V, np.broadcast_to(V[0], V.shape)):
        raise NotSeparable("the value operator differs between intervals")
    return tau.reshape(N, nq), w.reshape(N, nq), V[0], D


def interpolation_rows(tr, tau: np.ndarray, per: int) -> np.ndarray:
    """local_rows(tr.interpolation_matrix(tau), N, d, per): (N, per, d + 1), tau `per` points per interval."""
    fast = getattr(tr, "interval_interpolation", lambda *a: None)(tau, per)
    return fast if fast is not None else local_rows(tr.interpolation_matrix(tau), tr.intervals, tr.degree, per)


def local_rows(op, N: int, d: int, nq: int) -> np.ndarray:
    """Rows of an operator on nodal values (nq consecutive rows per interval, each reading only nodes
    k d … k d + d of its interval k) as an array (N, nq, d + 1)."""
    c = scipy.sparse.coo_matrix(op)
    k = c.row // nq
    loc = c.col - k * d
    if np.any((loc < 0) | (loc > d)):
        raise NotSeparable("an operator couples the intervals")
    out = np.zeros((N, nq, d + 1))
    np.add.at(out, (k, c.row % nq, loc), c.data)
    return out


def interval_sums(fn: ca.Function, X: Any, theta_slice: slice, N: int, d: int, data: np.ndarray, *shared) -> Any:
    """Σ_k fn(θ_k, data_k, *shared) over the N intervals of the phase whose θ nodes are X[theta_slice]."""
    idx = theta_slice.start + np.arange(N)[None, :] * d + np.arange(d + 1)[:, None]
    B = ca.reshape(X[idx.ravel(order="F").tolist()], d + 1, N)
    return ca.sum2(fn.map(N).call([B, ca.DM(np.asarray(data, dtype=float)), *shared])[0])


_SHARED: LRU[tuple] = LRU(64)  # per-interval Functions by (structure, scheme, degree, phase): shared between meshes


def _piece(asm: Assembly, i: int, entries: list, G: Any, p: Any, ops: tuple, theta0: int) -> Piece:
    """The integrals `entries` [(slot, densities)] over free phase i, per interval, on this mesh (the
    per-interval Functions do not depend on the mesh: built once per structure, scheme and degree)."""
    tau, w, V0, D = ops
    N, nq = tau.shape
    d1 = V0.shape[1]
    tr = asm.transcription
    key = (asm.structure.key(), tr.name, tr.degree, i, nq, V0.tobytes(), G.shape[0], p.shape[0])
    fns, used, rc = _SHARED.get(key, lambda: _interval_functions(asm, i, entries, G, p, V0, nq))
    theta_idx = theta0 + np.arange(N)[None, :] * (d1 - 1) + np.arange(d1)[:, None]
    g_idx = np.repeat((used + asm_offset(asm))[:, None], N, axis=1)
    data = np.vstack([tau.T, w.T, D.transpose(0, 2, 1).reshape(N, -1).T])
    return Piece(np.array([s for s, _ in entries], dtype=int), fns, np.vstack([theta_idx, g_idx]), data, *rc)


def _interval_functions(asm: Assembly, i: int, entries: list, G: Any, p: Any, V0: np.ndarray, nq: int) -> tuple:
    """(F; F, ∂F/∂z; F, ∂F/∂z, ∇²_z μᵀF as Functions of (θ_k, data_k, G_used, p, μ), the used entries of G,
    the local (row, col) of the nonzeros of ∂F/∂z and of ∇²_z μᵀF)."""
    d1 = V0.shape[1]
    th, dat = ca.SX.sym("th", d1), ca.SX.sym("dat", nq * (2 + d1))
    sel = _dense_selection(V0)
    th_q = th[sel] if isinstance(sel, list) else ca.mtimes(sel, th)
    Dk = ca.reshape(dat[2 * nq :], nq, d1)
    F = ca.vertcat(*[asm.quadrature(i, fns, dat[:nq], dat[nq : 2 * nq], th_q, Dk, th) for _, fns in entries])
    try:
        used = np.unique(np.array(ca.jacobian(F, G).sparsity().get_triplet()[1], dtype=int))
        Gu = ca.vertcat(*[G[int(j)] for j in used]) if used.size else ca.SX(0, 1)
        ca.Function("probe", [th, dat, Gu, p], [F])  # raises if F reads other unknowns
    except RuntimeError as exc:
        raise NotSeparable(f"an integral over phase {i} reads unknowns outside its interval") from exc
    z = ca.vertcat(th, Gu)
    mu = ca.SX.sym("mu", F.numel())
    Jz = ca.jacobian(F, z)
    Hz = ca.hessian(ca.dot(mu, F), z)[0]
    outs = [F, Jz.nz[:], Hz.nz[:]]
    fns = tuple(ca.Function(f"interval{i}_{k}", [th, dat, Gu, p, mu], outs[: k + 1]) for k in range(3))
    rc = tuple(tuple(np.array(a, dtype=int) for a in M.sparsity().get_triplet()) for M in (Jz, Hz))
    return fns, used, rc


def _dense_selection(V0: np.ndarray) -> Any:
    """terms._selection(csr_matrix(V0)) of a dense array: the column of each row's single 1 as an index list where
    every row is one (a value operator that picks nodes), without building the sparse matrix (~0.1 ms)."""
    nz = V0 != 0
    if V0.ndim == 2 and np.all(nz.sum(axis=1) == 1) and np.all(V0[nz] == 1.0):
        return [int(c) for c in np.argmax(nz, axis=1)]
    return _selection(scipy.sparse.csr_matrix(V0))


def asm_offset(asm: Assembly) -> int:
    """x index of the first unknown after the θ nodes (G = x[offset:])."""
    return sum(sl.stop - sl.start for sl in asm.layout.theta_slices.values())


class Scatter:
    """v ↦ the sparse matrix Σ_e v[e] e_{rows[e]} e_{cols[e]}ᵀ (entries at one place summed), as MX: one
    constant sparse matrix S maps v to the nonzeros of the (fixed) pattern."""

    def __init__(self, rows: list[np.ndarray], cols: list[np.ndarray], shape: tuple[int, int]):
        self.shape = shape
        rows = np.concatenate(rows) if rows else np.zeros(0, dtype=int)
        cols = np.concatenate(cols) if cols else np.zeros(0, dtype=int)
        self.n = rows.size
        keys = cols.astype(np.int64) * shape[0] + rows
        uniq, inv = np.unique(keys, return_inverse=True)
        # S: one 1 per column (entry e goes to nonzero inv[e]), built from its CSC arrays directly
        pattern = ca.Sparsity(int(uniq.size), int(keys.size), list(range(keys.size + 1)), inv.tolist())
        self.S = ca.DM(pattern, 1.0)
        self.sp = ca.Sparsity.triplet(shape[0], shape[1], (uniq % shape[0]).tolist(), (uniq // shape[0]).tolist())

    def __call__(self, vals: Any) -> Any:
        if self.n == 0:
            return ca.MX(*self.shape)
        return ca.MX(self.sp, ca.mtimes(self.S, vals))


def dm(S: scipy.sparse.spmatrix) -> ca.DM:
    """A scipy sparse matrix as a sparse DM (directly from its CSC arrays)."""
    S = scipy.sparse.csc_matrix(S)
    S.sort_indices()
    return ca.DM(ca.Sparsity(S.shape[0], S.shape[1], S.indptr.tolist(), S.indices.tolist()), S.data)


class IntervalNLP:
    """f, g, ∇ℒ, ∂g/∂x and ∇²ℒ of a deferred Assembly as MX graphs of per-interval maps."""

    def __init__(self, asm: Assembly, x: Any, p: Any, f: Any, g: Any):
        self.nx, self.ng, self.np = x.shape[0], g.shape[0], p.shape[0]
        ints = ca.vertcat(*[sym for _, _, sym in asm.integrals]) if asm.integrals else ca.SX(0, 1)
        self.nI = ints.shape[0]
        sig, lam = ca.SX.sym("sigma"), ca.SX.sym("lam", self.ng)
        lag = sig * f + ca.dot(lam, g)
        try:
            self.mu = ca.Function("mu", [p, sig, lam], [ca.gradient(lag, ints)])
            self.outer_fg = ca.Function("outer_fg", [x, p, ints], [f, g])
            self.outer_d = ca.Function("outer_d", [x, p, sig, lam], [
                ca.gradient(lag, x), ca.hessian(lag, x)[0], ca.jacobian(g, x), ca.jacobian(g, ints)])
        except RuntimeError as exc:  # a coefficient of I reads x or I: not linear in the integrals
            raise NotSeparable("the Lagrangian is not linear in the integrals over the phases") from exc
        tr = asm.transcription
        ops = local_operators(tr)
        G = x[asm_offset(asm):]
        by_phase: dict[int, list] = {}
        for slot, (i, fns, _) in enumerate(asm.integrals):
            by_phase.setdefault(i, []).append((slot, fns))
        self.pieces = [_piece(asm, i, ent, G, p, ops, asm.layout.theta_slices[asm.phases[i].name].start)
                       for i, ent in by_phase.items()]
        self.N = tr.intervals

    def depends_on(self, j: int) -> bool:
        """Whether f or g reads the parameter p[j] (directly or through an integral), structurally."""
        return any(_reads(self.outer_fg, o, 1, j) for o in range(2)) or any(
            _reads(pc.fns[0], 0, 3, j) for pc in self.pieces)

    @cached_property
    def small(self) -> bool:
        """Whether expanding the graphs to SX is cheap (then their evaluation is faster expanded)."""
        return self.N * sum(pc.fns[2].n_instructions() for pc in self.pieces) <= EXPAND_MAX

    KEYS = (("f", "g"), ("f", "g", "grad", "jac"), ("f", "g", "grad", "jac", "hess"))

    def lag(self, level: int) -> ca.Function:
        """(x, p, σ, λ) ↦ f, g (level 0); and ∇ℒ, ∂g/∂x (level 1); and ∇²ℒ (level 2), ℒ = σ f + λᵀg: one
        MX Function per level, built once (the Functions of the NLP call it)."""
        cache = self.__dict__.setdefault("_lag", {})
        if level not in cache:
            X, P = ca.MX.sym("x", self.nx), ca.MX.sym("p", self.np)
            SIG, LAM = ca.MX.sym("sigma"), ca.MX.sym("lam", self.ng)
            out = self._graph(X, P, SIG, LAM, level)
            cache[level] = ca.Function(f"lag{level}", [X, P, SIG, LAM], [out[k] for k in self.KEYS[level]],
                                       ["x", "p", "sigma", "lam"], list(self.KEYS[level]))
        return cache[level]

    def graph(self, X: Any, P: Any, SIG: Any, LAM: Any, level: int = 2) -> dict[str, Any]:
        """MX expressions at (X, P, σ, λ) (a call of `lag(level)`): f, g, and by level grad, jac, hess."""
        return dict(zip(self.KEYS[level], self.lag(level).call([X, P, SIG, LAM])))

    def inline(self, X: Any, P: Any, SIG: Any, LAM: Any, level: int = 2) -> dict[str, Any]:
        """As `graph`, the expressions built at (X, P, σ, λ) themselves (no `lag` Function and call of it): the
        same operations on the same values, for a Function built once from them (fg, kkt: ~0.1-0.2 ms cheaper)."""
        return self._graph(X, P, SIG, LAM, level)

    def _graph(self, X: Any, P: Any, SIG: Any, LAM: Any, level: int) -> dict[str, Any]:
        mu = self.mu(P, SIG, LAM)
        ints: list = [None] * self.nI
        jac, hess = [], []
        for pc in self.pieces:
            nth = pc.fns[0].size1_in(0)
            B = ca.reshape(X[pc.zidx[:nth].ravel(order="F").tolist()], nth, self.N)
            Gk = X[pc.zidx[nth:, 0].tolist()] if pc.zidx.shape[0] > nth else ca.MX(0, 1)
            out = pc.fns[level].map(self.N).call([B, pc.data_dm, Gk, P, mu[pc.slots.tolist()]])
            tot = ca.sum2(out[0])
            for j, s in enumerate(pc.slots):
                ints[s] = tot[j]
            jac += [ca.vec(out[1])] if level >= 1 else []
            hess += [ca.vec(out[2])] if level == 2 else []
        f, g = self.outer_fg(X, P, ca.vertcat(*ints) if ints else ca.MX(0, 1))
        if level == 0:
            return {"f": f, "g": g}
        gx, Hxx, Jgx, gI = self.outer_d(X, P, SIG, LAM)
        JI = self._scatter_jac(ca.vertcat(*jac) if jac else ca.MX(0, 1))
        out = {"f": f, "g": g, "grad": gx + ca.mtimes(JI.T, mu), "jac": Jgx + ca.mtimes(gI, JI)}
        if level == 2:
            out["hess"] = Hxx + self._scatter_hess(ca.vertcat(*hess) if hess else ca.MX(0, 1))
        return out

    @cached_property
    def _scatter_jac(self) -> Scatter:
        """J_I from the per-interval nonzeros of ∂F/∂z (phase after phase, interval after interval)."""
        rows = [np.tile(pc.slots[pc.jac_rc[0]], self.N) for pc in self.pieces]
        cols = [pc.zidx[pc.jac_rc[1], :].T.ravel() for pc in self.pieces]
        return Scatter(rows, cols, (self.nI, self.nx))

    @cached_property
    def _scatter_hess(self) -> Scatter:
        """Σ_k scatter ∇²_z μᵀF from the per-interval nonzeros."""
        rows = [pc.zidx[pc.hess_rc[0], :].T.ravel() for pc in self.pieces]
        cols = [pc.zidx[pc.hess_rc[1], :].T.ravel() for pc in self.pieces]
        return Scatter(rows, cols, (self.nx, self.nx))

    def function(self, name: str, args: list, outs: list, names: tuple = ()) -> ca.Function:
        """A Function of the MX graphs (its expansion to SX, `expanded`, evaluates faster where N is small)."""
        return ca.Function(name, args, outs, *names)

    def expanded(self, fn: ca.Function) -> ca.Function | None:
        """fn expanded to SX where that is cheap (small N), else None."""
        return fn.expand() if self.small else None


def _reads(fn: ca.Function, o: int, i_in: int, k: int) -> bool:
    """Whether output o of fn depends structurally on entry k of its input i_in."""
    if not fn.numel_out(o):
        return False
    return bool(np.any(np.array(fn.jac_sparsity(o, i_in).get_triplet()[1], dtype=int) == k))
