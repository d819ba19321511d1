"""Batched solves: many parameter points of one structure at once (`ocp_elastica.solve_batch`).

The points come in *lanes* (lines of a grid, or one list in order): along a lane every point is
warm-started by a predictor, the Lagrange polynomial through the last (up to HISTORY = 4) points solved
on it, in the lane's arc parameter (the cumulative distance of the numeric parameter vectors). The
points of a round (the next few points of every lane, up to MAX_BATCH = 128) are solved together: the
KKT residual and matrix of the NLP evaluated for all of them by one `casadi.Function.map` call (common
subexpressions shared, `casadi.cse`), the Newton steps by one stacked dense solve (`numpy.linalg.solve`
on a (B, n, n) stack; full steps to ‖r‖∞ ≤ 1e-13 or the round-off floor, a point stops when its
residual no longer decreases). A step from a residual under 1e-6 is expected to be the last: its end is
evaluated without K (the residual alone, a third of the work) and its stacked solve also gives K⁻¹E for
the reported rows, so the round-off part reads the KKT matrix of the last Newton step (a point within
that step of the solution: the same estimate to ~1e-8 relative). The certificate is batched the same
way: the KKT residual, the discretization part of the error estimate (the companion meshes' Newton
steps, mapped and stacked, the same rules as `certificate._error_estimate`; the first companion's Newton
starts from the transferred point plus the offset of the companion's equilibrium predicted along the
lane, so that one step or none suffices) and its round-off part (K⁻¹ applied to the reported rows, as
`certificate._roundoff_estimate`).

A point the batch does not certify (Newton not converged, a free boundary on its bound, an error
estimate over error_tol, a companion that fails) falls back to the single solve exactly as a sweep
solves it: `solve(method='stationary')` from the lane's last solution, then a cold `solve`; counted
(`BatchResult.fallbacks`) and recorded (`BatchResult.starts`). A point that `solve` refuses (bad or
inadmissible parameters, no equilibrium) gets the single solve's one-line message. The first point of
each lane is the next point of the lane of first points (a grid's first column), whose own first
point is solved cold: one cold solve per grid. The scene's checks of the points (ValuesCheck) are kept
per thread across calls.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import SceneError, SolveError
from ..formulation.structure import configure
from ..limits import check_flag, check_mesh
from ..nlp import NLP, SYMBOLIC, Buffered
from ..scene.model import Scene
from ..scene.model import load as load_scene
from ..scene.validate import ValuesCheck
from ..solution import Solution
from ..transcription.radau import Mesh
from .cache import get_nlp
from .certificate import Certificate, residual_roundoff
from .driver import solve
from .newton import KKT_TOL
from .threads import limited
from .transfer import transfer_x

_EPS = np.finfo(float).eps
MAX_BATCH = 128  # points per mapped evaluation (padded to a power of two: few Functions per NLP)
LANE_BLOCK = 16  # points of one lane predicted at once when there are too few lanes to fill a batch
DENSE_MAX = 400  # KKT rows up to which points are batched (dense stacks); larger systems: the single solve
HISTORY = 4  # solved points of a lane its predictor interpolates (the Lagrange polynomial of degree HISTORY - 1)
NEWTON_TOL = 1e-13  # the batched Newton stops at ‖r‖∞ ≤ NEWTON_TOL or at the round-off floor (a step that no longer
# halves the residual): to round-off, so that the certificate (its companions start from the point) is the cold solve's


# -- mapped evaluation -----------------------------------------------------------------------------------
def _size(b: int) -> int:
    return 1 << max(0, (b - 1).bit_length())


def _extras(nlp: NLP):
    """(x, p) ↦ (Π, ends, chord, phase starts, phase lengths, ℓ): what the certificate reads at a point."""
    import casadi as ca

    f, _ = nlp.fg(nlp.x, nlp.p)
    starts, lengths, ell = nlp.geometry(nlp.x, nlp.p)
    outs = [f, nlp.ends(nlp.x, nlp.p), nlp.chord(nlp.x, nlp.p), starts, lengths, ell]
    return ca.Function("batch_extras", [nlp.x, nlp.p], ca.cse([ca.densify(o) for o in outs]))


COMPILE_AFTER = 2000  # points a structure's batch evaluates on the virtual machine before its mapped Functions'
# base is compiled to C in the background (a 30 x 30 grid's ~3000 KKT evaluations: the next grid runs on C code)
_MODE = threading.local()  # whether this thread's solve_batch evaluates compiled code (solve_batch(compiled=...))


def _compiled(fn):
    """`fn` as C code, compiled now or found in the per-machine cache (solvers/ccode.py); None when no compiler
    works."""
    from .ccode import compiled

    return compiled(fn)


def _kkt_dense(nlp: NLP):
    """(x, λ, p) ↦ (r, K) with K dense (column-major): `nlp.kkt` for stacked dense solves."""
    import casadi as ca

    lam = ca.SX.sym("lam", nlp.ng)
    r, K = nlp.kkt(nlp.x, lam, nlp.p)
    # common subexpressions of r and K shared (~30 % fewer instructions; the same operations on the same inputs)
    return ca.Function("batch_kkt", [nlp.x, lam, nlp.p], ca.cse([r, ca.densify(K)]))


def _residual(nlp: NLP):
    """(x, λ, p) ↦ r: the KKT residual alone (~1/3 of the instructions of r and K), where K is not needed."""
    import casadi as ca

    lam = ca.SX.sym("lam", nlp.ng)
    return ca.Function("batch_residual", [nlp.x, lam, nlp.p], ca.cse([nlp.kkt(nlp.x, lam, nlp.p)[0]]))


_BUILDERS = {"kkt": _kkt_dense, "r": _residual, "extras": _extras}


class _MapJob:
    """A background compile of a base Function (ccode.Job) seen as one of its `size`-point maps: what
    Buffered.adopt needs (done, result)."""

    def __init__(self, job, size: int):
        self.job, self.size = job, size

    @property
    def done(self) -> bool:
        return self.job.done

    @property
    def result(self):
        if self.job.result is None:
            return None
        with SYMBOLIC:
            return self.job.result.map(self.size)


def _mapped(nlp: NLP, what: str, size: int) -> Buffered:
    """The NLP's KKT Function ('kkt'), its residual alone ('r') or the certificate's values ('extras') mapped
    over `size` points, compiled to C where this solve_batch asks for it (cached on the NLP); on the virtual
    machine, switched to the base's C code once its background compile (from COMPILE_AFTER points) is done."""
    table = nlp.__dict__.setdefault("_batch_functions", {})
    compiled = getattr(_MODE, "compiled", False)
    fn = table.get((what, size, compiled))
    if fn is None:
        with SYMBOLIC:
            if (what, compiled) not in table:
                base = _BUILDERS[what](nlp)
                table[(what, compiled)] = (_compiled(base) if compiled else None) or base
            fn = table[(what, size, compiled)] = Buffered(table[(what, compiled)].map(size))
            job = table.get((what, "job"))
            if not compiled and job is not None:
                fn.adopt(_MapJob(job, size))
    return fn


def _background(nlp: NLP, what: str, points: int) -> None:
    """Count the points the virtual machine evaluated for `what`; from COMPILE_AFTER on, compile the base in the
    background (solvers/ccode.py: the same bits) and have its maps adopt the C code when it is ready."""
    table = nlp.__dict__["_batch_functions"]
    key = (what, "points")
    table[key] = seen = table.get(key, 0) + points
    if seen < COMPILE_AFTER or (what, "job") in table:
        return
    from . import ccode

    with SYMBOLIC:
        job = table[(what, "job")] = ccode.background(table[(what, False)])
        if job is not None:
            for k, fn in list(table.items()):
                if len(k) == 3 and k[0] == what and k[2] is False:
                    fn.adopt(_MapJob(job, k[1]))


def _call(nlp: NLP, what: str, args: list[np.ndarray]) -> list[np.ndarray]:
    b = args[0].shape[0]
    size = _size(b)
    if size > b:
        args = [np.concatenate([a, np.repeat(a[-1:], size - b, axis=0)]) for a in args]
    fn = _mapped(nlp, what, size)
    if not getattr(_MODE, "compiled", False):
        _background(nlp, what, b)
    return [o.reshape(size, -1)[:b] for o in fn(*(a.ravel() for a in args))]


_KKT = ("r", "K")
_EXTRAS = ("energy", "ends", "chord", "starts", "lengths", "ell")


def kkt_batch(nlp: NLP, Z: np.ndarray, PV: np.ndarray) -> dict[str, np.ndarray]:
    """KKT residuals r (B, n) and dense KKT matrices K (B, n, n) at B points Z = [x, λ] (B, n), parameters
    PV (B, np), by one mapped evaluation (padded to a power of two)."""
    r, kd = _call(nlp, "kkt", [Z[:, : nlp.nx], Z[:, nlp.nx :], PV])
    n = nlp.nx + nlp.ng
    # column-major per point; made contiguous (the stacked solves read it ~15 % faster than the transposed view)
    return {"r": r, "K": np.ascontiguousarray(kd.reshape(-1, n, n).transpose(0, 2, 1))}


def residual_batch(nlp: NLP, Z: np.ndarray, PV: np.ndarray) -> np.ndarray:
    """KKT residuals r (B, n) at B points Z = [x, λ], parameters PV, by one mapped evaluation (no K)."""
    return _call(nlp, "r", [Z[:, : nlp.nx], Z[:, nlp.nx :], PV])[0]


def extras_batch(nlp: NLP, X: np.ndarray, PV: np.ndarray) -> dict[str, np.ndarray]:
    """At B points: energies (B,), end angles (B, 2), chords r(ℓ) − r(0) (B, 2), phase starts and lengths
    (B, phases), rod lengths ℓ (B,)."""
    ev = dict(zip(_EXTRAS, _call(nlp, "extras", [X, PV])))
    ev.update(energy=ev["energy"][:, 0], ell=ev["ell"][:, 0])
    return ev


def _stacked_solve(K: np.ndarray, R: np.ndarray) -> np.ndarray:
    """K⁻¹ R for a stack (R (B, n) or (B, n, k)); nan for a singular point (the others solved)."""
    vec = R.ndim == 2
    Rm = R[..., None] if vec else R
    try:
        out = np.linalg.solve(K, Rm)
    except np.linalg.LinAlgError:
        out = np.full(Rm.shape, np.nan)
        for b in range(K.shape[0]):
            try:
                out[b] = np.linalg.solve(K[b], Rm[b])
            except np.linalg.LinAlgError:
                pass
    return out[..., 0] if vec else out


LAST_STEP_BELOW = 1e-6  # a Newton step from a residual under this is expected to be the last (r² ≪ NEWTON_TOL)


def newton_batch(nlp: NLP, Z: np.ndarray, PV: np.ndarray, tol: float = 1e-12, maxiter: int = 8,
                 rows: Sequence[int] | None = None, ev: dict | None = None):
    """Full Newton steps on the KKT systems of B points at once, as `newton._newton` (without its line
    search): a point stops at ‖r‖∞ ≤ tol, at the round-off floor (a step that no longer halves a residual
    below 1e-9), or when a step does not decrease its residual. Returns (Z, ev, ‖r‖∞, iterations) with
    ev = {r: at Z, K: the KKT matrix of the last step taken (at the point it started from; at Z where no
    step was taken)}, and ev['Y'] = K⁻¹ E (B, n, k) for the unit columns E of `rows`, from that K's
    factorization. A step from a residual under LAST_STEP_BELOW is evaluated without K (r alone) and
    solved with E: K at the final point is never evaluated (a point that goes on gets it evaluated).
    ev: the evaluation at Z (kkt_batch) where it is at hand."""
    st = _Newton(nlp, np.array(Z, dtype=float), PV, rows, ev)
    active = st.norm > tol
    for _ in range(maxiter):
        idx = np.nonzero(active)[0]
        if not idx.size:
            break
        acc, go = st.step(idx, tol)
        active[:] = False
        active[acc[go]] = True
    st.finish()
    return st.Z, st.ev, st.norm, st.its


class _Newton:
    """The state of `newton_batch`: points Z, their residuals r, the K of each point's next (or last) step
    and, with `rows`, Y = K⁻¹ E and whether it was factorized from that K (fresh)."""

    def __init__(self, nlp: NLP, Z: np.ndarray, PV: np.ndarray, rows: Sequence[int] | None, ev: dict | None):
        self.nlp, self.Z, self.PV = nlp, Z, PV
        self.ev = {k: np.array(v) for k, v in ev.items()} if ev is not None else kkt_batch(nlp, Z, PV)
        self.norm = np.max(np.abs(self.ev["r"]), axis=1)
        self.its = np.zeros(len(Z), dtype=int)
        self.E = None
        if rows is not None:
            self.E = np.zeros((Z.shape[1], len(rows)))
            self.E[list(rows), np.arange(len(rows))] = 1.0
            self.ev["Y"] = np.full((len(Z), *self.E.shape), np.nan)
            self.fresh = np.zeros(len(Z), dtype=bool)

    def step(self, idx: np.ndarray, tol: float) -> tuple[np.ndarray, np.ndarray]:
        """One step at the points idx: (the points whose step was accepted, which of those go on)."""
        ev, n0 = self.ev, self.norm[idx]
        last = n0 < LAST_STEP_BELOW
        every = idx.size == len(self.Z)
        K, r = (ev["K"], ev["r"]) if every else (ev["K"][idx], ev["r"][idx])
        rhs = -r[..., None]
        if self.E is not None and last.any():
            rhs = np.concatenate([rhs, np.broadcast_to(self.E, (idx.size, *self.E.shape))], axis=2)
        D = _stacked_solve(K, rhs)
        Zt = (self.Z if every else self.Z[idx]) + D[..., 0]
        finite = np.all(np.isfinite(Zt), axis=1)
        Zt[~finite] = 0.0
        P = self.PV if every else self.PV[idx]
        rt, Kf = self._evaluate(Zt, P, last)
        with np.errstate(invalid="ignore"):
            nt = np.where(finite, np.max(np.abs(rt), axis=1), np.inf)
            ok = np.isfinite(nt) & (nt < (1 - 1e-4) * n0)
        floor = ok & (n0 < 1e-9) & (nt > 0.5 * n0)
        if self.E is not None and rhs.shape[2] > 1:  # factorized from each point's K (accepted or not)
            self._keep("Y", idx, last, D[:, :, 1:], every and last.all())
            self.fresh[idx[last]] = True
        if every and ok.all():  # the common case: rebound, not copied
            self.Z, self.norm, ev["r"] = Zt, nt, rt
            self.its += 1
        else:
            acc = idx[ok]
            self.Z[acc], self.norm[acc], ev["r"][acc], self.its[acc] = Zt[ok], nt[ok], rt[ok], self.its[acc] + 1
        upd = ok & ~last
        if upd.any():
            sub = upd[~last]
            self._keep("K", idx, upd, Kf if sub.all() else Kf[sub], every and upd.all())
            if self.E is not None:
                self.fresh[idx[upd]] = False
        go = (nt[ok] > tol) & ~floor[ok]
        more = ok & last
        more[ok] = more[ok] & go  # went on after a step evaluated without K: its K now
        if more.any():
            ev["K"][idx[more]] = kkt_batch(self.nlp, Zt[more], P[more])["K"]
            if self.E is not None:
                self.fresh[idx[more]] = False
        return idx[ok], go

    def _evaluate(self, Zt: np.ndarray, P: np.ndarray, last: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """At the trial points: r, and K of those not at their expected last step (rows of ~last; None)."""
        if last.all():
            return residual_batch(self.nlp, Zt, P), None
        if not last.any():
            evf = kkt_batch(self.nlp, Zt, P)
            return evf["r"], evf["K"]
        full = ~last
        rt = np.empty((len(Zt), self.ev["r"].shape[1]))
        evf = kkt_batch(self.nlp, Zt[full], P[full])
        rt[full], rt[last] = evf["r"], residual_batch(self.nlp, Zt[last], P[last])
        return rt, evf["K"]

    def _keep(self, key: str, idx: np.ndarray, mask: np.ndarray, values: np.ndarray, whole: bool) -> None:
        """ev[key] at the points idx[mask] from `values` (rows of mask, or of every point where `whole`)."""
        if whole:
            self.ev[key] = values
        else:
            self.ev[key][idx[mask]] = values if len(values) == mask.sum() else values[mask]

    def finish(self) -> None:
        """Y where it is not from the current K (no step taken, or the last from a large residual)."""
        if self.E is not None and not self.fresh.all():
            stale = np.nonzero(~self.fresh)[0]
            self.ev["Y"][stale] = _stacked_solve(self.ev["K"][stale],
                                                 np.broadcast_to(self.E, (stale.size, *self.E.shape)))


# -- the batched certificate --------------------------------------------------------------------------
def _transfer_operator(src: NLP, dst: NLP) -> np.ndarray:
    """The matrix of `transfer.transfer_x` from src to dst (linear in x), cached on src."""
    table = src.__dict__.setdefault("_batch_transfer", {})
    key = id(dst)
    if key not in table:
        table[key] = (dst, np.column_stack([transfer_x(src, e, dst) for e in np.eye(src.nx)]))
    return table[key][1]


def _quantities(nlp: NLP, X: np.ndarray, ev: dict, ell: np.ndarray, escale: np.ndarray) -> np.ndarray:
    """`certificate._quantities` at B points (from their evaluation `ev`): free boundaries/ℓ, end angles,
    chord/ℓ, energy/escale."""
    free = X[:, list(nlp.free_index.values())] / ell[:, None]
    return np.column_stack([free, ev["ends"], ev["chord"] / ell[:, None], ev["energy"] / escale])


def _companion(nlp: NLP, cnlp: NLP, X, Lam, PV, res0, shift: np.ndarray | None = None):
    """`certificate._companion_from` at B points: (xc (B, nxc), its extras_batch, converged mask, the offsets
    of the companions' equilibria [xc, λc] from the transferred points (nan where not converged)). shift:
    predicted offsets (B, nxc + ng; a row with a nan: none), Newton then starting from the transferred point
    plus its offset (the same rules; closer, so that one step or none suffices)."""
    Xc = X @ _transfer_operator(nlp, cnlp).T
    Z0 = np.hstack([Xc, Lam])
    Zc = Z0.copy()
    if shift is not None:
        given = ~np.any(np.isnan(shift), axis=1)
        Zc[given] += shift[given]
    ev = kkt_batch(cnlp, Zc, PV)
    n0 = np.max(np.abs(ev["r"]), axis=1) if ev["r"].size else np.zeros(len(X))
    ok = n0 <= 10 * res0 + 1e-13
    one = ~ok & (n0 < 1e-6)
    far = ~ok & ~one
    if one.any():
        Zc[one] += _stacked_solve(ev["K"][one], -ev["r"][one])
        ok |= one & np.all(np.isfinite(Zc), axis=1)
    if far.any():
        Zf, _, res, _ = newton_batch(cnlp, Zc[far], PV[far], maxiter=20, ev={k: v[far] for k, v in ev.items()})
        Zc[far] = Zf
        ok[far] = res <= 1e-7
    Xc = np.where(ok[:, None], Zc[:, : cnlp.nx], Xc)
    return Xc, extras_batch(cnlp, Xc, PV), ok, np.where(ok[:, None], Zc - Z0, np.nan)


def discretization_batch(nlp: NLP, X, Lam, PV, ev: dict, res, scale, shift: np.ndarray | None = None):
    """`certificate._error_estimate` at B points (the same companions, order credit and floors); `ev` the
    points' evaluation, res their KKT residuals, scale max(1, |ends|, |free boundaries|); shift: predicted
    offsets of the first companion (`_companion`). Returns (the estimates (B,), the first companion's offsets
    (B, nxc + ng), None without a companion)."""
    mesh = nlp.mesh
    coarse = mesh.companion()
    if coarse is None:
        return np.full(len(X), np.nan), None
    ell, escale = ev["ell"], np.maximum(1.0, np.abs(ev["energy"]))
    floor = _EPS * nlp.nx * scale
    q_fine = _quantities(nlp, X, ev, ell, escale)
    cnlp = get_nlp(nlp.structure, coarse)
    Xc, evc, ok, offsets = _companion(nlp, cnlp, X, Lam, PV, res, shift)
    q_coarse = _quantities(cnlp, Xc, evc, ell, escale)
    d1 = np.max(np.abs(q_fine - q_coarse), axis=1)
    est = np.maximum(d1, floor)  # on one interval, or with Δ1 at the round-off level
    order = ~((mesh.intervals == 1) | (d1 <= 1e3 * floor))
    if order.any():
        credit = (mesh.intervals / coarse.intervals) ** (nlp.transcription.order - 2)
        d2 = np.full(len(X), np.nan)
        if coarse.intervals > 1:
            c2 = get_nlp(nlp.structure, coarse.coarsened())
            X2, ev2, ok2, _ = _companion(cnlp, c2, Xc, Lam, PV, res)
            q2 = _quantities(c2, X2, ev2, ell, escale)
            d2 = np.where(ok2, np.max(np.abs(q_coarse - q2), axis=1), np.nan)
        with np.errstate(divide="ignore", invalid="ignore"):
            rho = d2 / d1
            ordered = np.where(rho >= credit, d1 / credit, np.where(rho >= 2, d1 / (rho - 1), d1))
        ordered = np.where(np.isnan(d2), d1 / credit, ordered)
        est = np.where(order, np.maximum(ordered, floor), est)
        # not yet converging at the credited rate: the single solve also solves on the halved mesh
        # (certificate._refined_estimate); such a point is left to it (inf: not certified here)
        ok = ok & ~(order & ~np.isnan(d2) & (rho < credit))
    return np.where(ok, est, np.inf), offsets


def _reported(nlp: NLP) -> tuple[list[int], list[str], list[str]]:
    """`certificate._reported_rows` without the scales: rows, names and the kind of scale of each."""
    rows, names, kinds = [], [], []
    for name, i in nlp.free_index.items():
        rows.append(i), names.append(name), kinds.append("length")
    for ph, first, label in ((nlp.structure.phases[0], True, "theta0"), (nlp.structure.phases[-1], False, "thetal")):
        if ph.kind == "free":
            sl = nlp.theta_slices[ph.name]
            rows.append(sl.start if first else sl.stop - 1), names.append(label), kinds.append("angle")
    for k, name in enumerate(nlp.g_names):
        rows.append(nlp.nx + k), names.append(name), kinds.append(k)
    return rows, names, kinds


def roundoff_batch(nlp: NLP, r: np.ndarray, K: np.ndarray, Lam: np.ndarray, ell: np.ndarray,
                   X: np.ndarray | None = None, Y: np.ndarray | None = None):
    """`certificate._roundoff_estimate` at B points: (largest move (B,), [{quantity: move}] per point); X: the
    points' unknowns (B, nx), for the rows' round-off levels (certificate.residual_roundoff; None: ε per row);
    Y: K⁻¹ E for the unit columns of the reported rows where at hand (newton_batch's)."""
    rows, names, kinds = _reported(nlp)
    if not rows:
        return np.zeros(len(r)), [{} for _ in range(len(r))]
    if Y is None:
        E = np.zeros((K.shape[1], len(rows)))
        E[rows, np.arange(len(rows))] = 1.0
        Y = _stacked_solve(K, np.broadcast_to(E, (len(r), *E.shape)))
    scale = np.empty((len(r), len(rows)))
    for k, kind in enumerate(kinds):
        if kind == "length":
            scale[:, k] = 1.0 / ell
        else:
            scale[:, k] = 1.0 if kind == "angle" else 1.0 / np.maximum(1.0, np.abs(Lam[:, kind]))
    step = np.einsum("bnk,bn->bk", Y, r)
    if X is None:
        moves = (np.abs(step) + _EPS * np.sum(np.abs(Y), axis=1)) * scale
    else:
        rho = residual_roundoff(nlp, K, np.hstack([X, Lam]))  # (B, n)
        moves = (np.abs(step) + np.einsum("bnk,bn->bk", np.abs(Y), rho)) * scale
    moves = np.where(np.all(np.isfinite(Y), axis=1), moves, np.inf)
    return moves.max(axis=1), [dict(zip(names, m)) for m in moves.tolist()]


@dataclass
class _Context:
    """What every round of a batch shares: the scene, its NLP on the mesh, the options."""

    scene: Scene
    structure: Any
    nlp: NLP
    mesh: Mesh
    vary: frozenset[str]
    error_tol: float | None
    method: str
    maxiter: int = 8


def _bound_fractions(ctx: _Context, values: list[dict]) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper bounds of every free boundary in units of ℓ (B, free), as `nlp.bounds` has them:
    evaluated once where the bound's expression names no varied parameter, else point by point."""
    from ..scene import expr

    phases = [ph for ph in ctx.structure.phases if ph.free is not None]
    lo, hi = np.empty((len(values), len(phases))), np.empty((len(values), len(phases)))
    for k, ph in enumerate(phases):
        for out, text in ((lo, ph.lower), (hi, ph.upper)):
            fixed = not isinstance(text, str) or not (expr.names(text) & ctx.vary)
            out[:, k] = float(expr.evaluate(text, values[0])) if fixed else [float(expr.evaluate(text, v))
                                                                             for v in values]
    return lo, hi


def _free_values(ctx: _Context, X: np.ndarray, ev: dict) -> np.ndarray:
    """`Solution.free` at B points, (B, names): free lengths and the named boundary positions, units of ℓ."""
    nlp, ell = ctx.nlp, ev["ell"][:, None]
    cols = [X[:, list(nlp.free_index.values())] / ell]
    names = [ph.name for ph in nlp.structure.phases]
    for _, where in ctx.structure.scene.boundaries:
        phase, side = where.split(".")
        i = names.index(phase)
        cols.append((ev["starts"][:, i] + (ev["lengths"][:, i] if side == "end" else 0.0))[:, None] / ell)
    return np.hstack(cols)


def certify_batch(ctx: _Context, values: list[dict], Z: np.ndarray, ev: dict, norm, its, t0: float,
                  PV: np.ndarray | None = None, shift: np.ndarray | None = None) -> tuple[list, np.ndarray | None]:
    """Solutions (with complete certificates) of the converged points of a batch, None where the batch does
    not certify the point (KKT residual over KKT_TOL, a free boundary on its bound, an error estimate
    over error_tol, a companion that fails): those fall back to the single solve. PV: the points' parameter
    vectors (B, np), when known (else from `values`); shift: predicted offsets of the first companion
    (`_companion`). Returns (the Solutions, the first companion's offsets (B, ·; nan where not certified),
    None without a companion)."""
    nlp = ctx.nlp
    PV = np.array([nlp.pvec(v) for v in values]) if PV is None else PV
    X, Lam = Z[:, : nlp.nx], Z[:, nlp.nx :]
    ev = {**ev, **extras_batch(nlp, X, PV)}
    ell = ev["ell"]
    good = np.isfinite(norm) & (norm <= KKT_TOL) & np.all(np.isfinite(Z), axis=1)
    if nlp.free_index:  # inside the bounds, as ipopt._check_interior
        lo, hi = _bound_fractions(ctx, values)
        gam, span = X[:, list(nlp.free_index.values())] / ell[:, None], hi - lo
        good &= np.all((gam > lo + 1e-7 * span) & (gam < hi - 1e-7 * span), axis=1)
    idx = np.nonzero(good)[0]
    sols: list[Solution | None] = [None] * len(values)
    if not idx.size:
        return sols, None
    sub = ev if idx.size == len(values) else {k: v[idx] for k, v in ev.items()}
    free = _free_values(ctx, X[idx], sub)
    scale = np.maximum(1.0, np.max(np.abs(np.hstack([sub["ends"], free])), axis=1))
    disc, offsets = discretization_batch(nlp, X[idx], Lam[idx], PV[idx], sub, norm[idx], scale,
                                         None if shift is None else shift[idx])
    cond, moves = roundoff_batch(nlp, sub["r"], sub["K"], Lam[idx], ell[idx], X[idx], sub.get("Y"))
    share = (time.perf_counter() - t0) / len(values)  # the batch's wall time, shared by its points
    total = np.maximum(disc, cond)
    ok = np.isfinite(total) & (True if ctx.error_tol is None else total <= ctx.error_tol)
    keep = np.nonzero(ok)[0]
    template = Certificate(kkt_residual=math.nan, status="converged", method="stationary", iterations=0,
                           solve_time_s=share)
    floats = zip(keep.tolist(), *(a[keep].tolist() for a in (norm[idx], its[idx], disc, cond, total, sub["energy"],
                                                              ell[idx])))
    for k, res, it, d, c, tot, energy, length in floats:  # Python floats: as the single solve's fields
        b = idx[k]
        cert = _like(template, kkt_residual=res, iterations=it, discretization=d, roundoff=c, error_estimate=tot,
                     roundoff_moves=moves[k])
        sol = Solution.build(nlp, ctx.structure, values[b], X[b], Lam[b], energy, cert, ctx.vary)
        sol.__dict__["_geom"] = (sub["starts"][k], sub["lengths"][k], length)
        sol.__dict__["_ends"] = sub["ends"][k]
        sols[b] = sol
    if offsets is not None:
        offsets = np.where(ok[:, None], offsets, np.nan)
        full = np.full((len(values), offsets.shape[1]), np.nan)
        full[idx] = offsets
        offsets = full
    return sols, offsets


def _like(template: Certificate, **fields: Any) -> Certificate:
    """`dataclasses.replace(template, **fields)` without the frozen dataclass's __init__ (~5× faster): the
    template's fields (all of them, so new fields keep their defaults) with these changed."""
    cert = object.__new__(Certificate)
    cert.__dict__.update(template.__dict__, **fields)
    return cert


def _predict(lanes: list[_Lane], t: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
    """Predictors for B points: for each the Lagrange polynomial through the last (up to HISTORY) solved points
    of its lane (`lanes[b]`, their order immaterial) at its arc parameter t[b], of [x, λ] (B, n) and of the
    first companion's offset (B, ·; nan where a point of that history has none; None where no lane has one)."""
    out = np.empty((len(t), lanes[0].zs.shape[1]))
    width = next((lane.cs.shape[1] for lane in lanes if lane.cs is not None), None)
    shift = None if width is None else np.full((len(t), width), np.nan)
    sizes = np.array([min(HISTORY, lane.count) for lane in lanes])
    for h in np.unique(sizes):
        sel = np.nonzero(sizes == h)[0]
        ts = np.array([lanes[b].ts[:h] for b in sel])  # (B, h)
        w = np.ones((sel.size, h))
        for j in range(h):
            for m in range(h):
                if m != j:
                    w[:, j] *= (t[sel] - ts[:, m]) / (ts[:, j] - ts[:, m])
        out[sel] = np.einsum("bh,bhn->bn", w, np.stack([lanes[b].zs[:h] for b in sel]))
        if shift is not None:
            cs = [lanes[b].cs for b in sel]
            has = np.array([c is not None for c in cs])
            if has.any():
                shift[sel[has]] = np.einsum("bh,bhn->bn", w[has], np.stack([c[:h] for c in cs if c is not None]))
    return out, shift


def _one_line(message: Any) -> str:
    return " ".join(str(message).split()) or "failed"


@dataclass
class _Lane:
    """One lane: its points (flat indices), their arc parameters and the solved history (the last HISTORY
    solved points, a ring: ts their arc parameters, zs their [x, λ]; count: points solved so far)."""

    points: list[int]
    t: list[float]
    ts: np.ndarray = field(default_factory=lambda: np.zeros(HISTORY))
    zs: np.ndarray | None = None
    cs: np.ndarray | None = None  # the first companion's offsets (certify_batch), a ring as zs
    count: int = 0
    last: Solution | None = None
    next: int = 0  # position of the next point to solve
    block: int = 1  # points predicted at once: doubled after a round the batch certified, reset on a failure

    def add(self, t: float, z: np.ndarray, sol: Solution, offset: np.ndarray | None = None) -> None:
        """A solved point: its arc parameter, [x, λ], Solution and first companion's offset (None: unknown)."""
        if self.zs is None:
            self.zs = np.empty((HISTORY, z.size))
        if offset is not None and self.cs is None:
            self.cs = np.full((HISTORY, offset.size), np.nan)
        slot = self.count % HISTORY
        self.ts[slot], self.zs[slot] = t, z
        if self.cs is not None:
            self.cs[slot] = np.nan if offset is None else offset
        self.count += 1
        self.last = sol


@dataclass
class BatchResult:
    """The outcome of `solve_batch`, point by point in the order of the points given.

    solutions[i]: the Solution (certificate complete), or None where no equilibrium was certified;
    messages[i]: '' or the single solve's one-line reason; starts[i]: 'batch' (batched Newton from the
    lane's predictor), 'warm' or 'cold' (the single solve, a fallback or a lane's first point), or
    'refused' (the parameters were refused before any solve)."""

    params: list[dict[str, Any]]
    solutions: list[Solution | None]
    messages: list[str]
    starts: list[str]
    wall_time_s: float = 0.0

    def __len__(self) -> int:
        return len(self.solutions)

    @property
    def batched(self) -> int:
        """Points certified by the batched Newton."""
        return sum(s == "batch" for s in self.starts)

    @property
    def fallbacks(self) -> int:
        """Points the batch did not certify, solved by the single solve instead (warm, then cold)."""
        return sum(s in ("warm", "cold") for s in self.starts)

    @property
    def failed(self) -> int:
        return sum(s is None for s in self.solutions)

    def record(self, i: int, stability: bool = True) -> dict[str, Any]:
        """Point i's record: `Solution.record()` (status 'ok'), or its parameters, status 'failed' and the message."""
        sol = self.solutions[i]
        if sol is None:
            return {"params": dict(self.params[i]), "status": "failed", "message": self.messages[i],
                    "start": self.starts[i]}
        return {**sol.record(stability=stability), "status": "ok", "message": "", "start": self.starts[i]}

    def records(self, stability: bool = True) -> list[dict[str, Any]]:
        return [self.record(i, stability) for i in range(len(self))]

    def summary(self) -> dict[str, Any]:
        """Counts and rate: points, certified by the batch, fallbacks, failed, wall time [s], points/s."""
        n = len(self)
        return {"points": n, "batched": self.batched, "fallbacks": self.fallbacks, "failed": self.failed,
                "wall_time_s": self.wall_time_s, "points_per_s": n / self.wall_time_s if self.wall_time_s else math.nan}


class _Run:
    """The state of one `solve_batch` call: per-point inputs and outcomes, filled in lane by lane."""

    def __init__(self, ctx: _Context, overrides: list[dict], values: list[dict | None], messages: list[str],
                 numeric: bool):
        self.ctx, self.overrides, self.values = ctx, overrides, values
        self.solutions: list[Solution | None] = [None] * len(values)
        self.messages, self.starts = messages, ["refused" if v is None else "" for v in values]
        key = ctx.structure.key()
        # points that set varied numeric parameters only share the structure (configure keeps the terms that
        # depend on varied parameters); others are configured point by point
        self.same = [v is not None and (numeric or configure(ctx.scene, v, ctx.vary).key() == key) for v in values]
        numeric, nan = ctx.nlp.structure.numeric, [math.nan] * len(ctx.nlp.structure.numeric)
        # nlp.pvec of every point at once (nan rows: refused points)
        self.pv = np.array([nan if v is None else [v[n] for n in numeric] for v in values],
                           dtype=float).reshape(-1, len(numeric))
        self.dense = ctx.nlp.nx + ctx.nlp.ng <= DENSE_MAX
        self.offsets: dict[int, np.ndarray] = {}  # the first companion's offset of each point the batch certified

    def single(self, i: int, prev: Solution | None) -> None:
        """Point i by the single solve, as a sweep solves it: stationary from `prev`, else cold."""
        ctx, msg = self.ctx, ""
        kw = dict(mesh=ctx.mesh, vary=tuple(sorted(ctx.vary)), error_tol=ctx.error_tol)
        if prev is not None:
            try:
                self._done(i, solve(ctx.scene, self.overrides[i], method="stationary", start=prev, **kw), "warm")
                return
            except (SceneError, SolveError) as exc:
                msg = _one_line(exc)
        try:
            self._done(i, solve(ctx.scene, self.overrides[i], method=ctx.method, **kw), "cold")
        except (SceneError, SolveError) as exc:
            self.messages[i], self.starts[i] = _one_line(exc) or msg, "cold"

    def _done(self, i: int, sol: Solution, start: str) -> None:
        self.solutions[i], self.starts[i], self.messages[i] = sol, start, ""

    def lanes(self, lines: list[list[int]]) -> None:
        """Solve every line (flat indices) warm along it; the lines' first points as a lane of their own, first
        (joining the lines' rounds as it goes saves no round: the lines' blocks then start small)."""
        if len(lines) > 1:
            self.lanes([[line[0] for line in lines]])
        lanes = [self._lane(line) for line in lines]
        for lane in lanes if len(lines) > 1 else ():
            self._append(lane, 0)
            lane.next = 1
        while self._round(lanes):
            pass

    def _lane(self, line: list[int]) -> _Lane:
        return _Lane(line, np.concatenate([[0.0], np.cumsum(self._steps(line))]).tolist())

    def _steps(self, line: list[int]) -> np.ndarray:
        """The distances of consecutive points of a line in parameter space (1 next to a refused point)."""
        d = np.linalg.norm(np.diff(self.pv[line], axis=0), axis=1)
        return np.where(np.isnan(d), 1.0, np.maximum(d, 1e-12))

    def _append(self, lane: _Lane, pos: int, z: np.ndarray | None = None) -> None:
        """Point pos of the lane into its history (z: its [x, λ], where at hand), where it was solved."""
        i = lane.points[pos]
        sol = self.solutions[i]
        if sol is not None:
            lane.add(lane.t[pos], np.concatenate([sol.x, sol.lam]) if z is None else z, sol, self.offsets.get(i))

    def _round(self, lanes: list[_Lane]) -> bool:
        """One round: the next point(s) of every unfinished lane, batched where a lane has a predictor."""
        live = [ln for ln in lanes if ln.next < len(ln.points)]
        if not live:
            return False
        share = max(1, MAX_BATCH // len(live))
        todo: list[tuple[_Lane, int]] = []
        for lane in live:
            taken, k = 0, min(lane.block, share)
            while lane.next < len(lane.points) and taken < k and len(todo) < MAX_BATCH:
                pos, i = lane.next, lane.points[lane.next]
                lane.next += 1
                if self.values[i] is None:
                    continue  # refused before any solve
                if not lane.count or not self.same[i] or not self.dense:  # the single solve
                    self.single(i, lane.last if self.same[i] else None)
                    self._append(lane, pos)
                    break
                todo.append((lane, pos))
                taken += 1
        if todo:
            self._batch(todo)
        return True

    def _batch(self, todo: list[tuple[_Lane, int]]) -> None:
        t0 = time.perf_counter()
        idx = [lane.points[pos] for lane, pos in todo]
        Z0, shift = _predict([lane for lane, _ in todo], np.array([lane.t[pos] for lane, pos in todo]))
        PV = self.pv[idx]
        Z, ev, norm, its = newton_batch(self.ctx.nlp, Z0, PV, tol=NEWTON_TOL, maxiter=self.ctx.maxiter,
                                        rows=_reported(self.ctx.nlp)[0] or None)
        sols, offsets = certify_batch(self.ctx, [self.values[i] for i in idx], Z, ev, norm, its, t0, PV, shift)
        failed = {id(lane) for (lane, _), sol in zip(todo, sols) if sol is None}
        for lane, _ in todo:
            lane.block = 1 if id(lane) in failed else min(LANE_BLOCK, 2 * lane.block)
        for k, ((lane, pos), i, sol) in enumerate(zip(todo, idx, sols)):
            if sol is not None:
                self._done(i, sol, "batch")
            else:
                self.single(i, lane.last)
            if sol is not None and offsets is not None:
                self.offsets[i] = offsets[k]
            self._append(lane, pos, Z[k] if sol is not None else None)


_CHECKS = threading.local()  # per thread: {scene: its ValuesCheck} (compiled from its 2nd check on: kept)


def _check_of(scene: Scene) -> ValuesCheck:
    """This thread's ValuesCheck of the scene (scenes compare and hash by value), kept across solve_batch calls."""
    table = _CHECKS.__dict__.setdefault("table", {})
    check = table.get(scene)
    if check is None:
        if len(table) >= 8:
            table.clear()
        check = table[scene] = ValuesCheck(scene)
    return check


def _validated(scene: Scene, overrides: list[dict]) -> tuple[list[dict | None], list[str]]:
    """Each point's validated values (None where the scene refuses them) and the refusal's message. The checks
    are those of scene.check_admissible, each part re-run only where the names it reads changed (ValuesCheck)."""
    values, messages = [], []
    check = _check_of(scene)
    for ov in overrides:
        try:
            v = scene.params(ov)
            check(v)
            values.append(v)
            messages.append("")
        except SceneError as exc:
            values.append(None)
            messages.append(_one_line(exc))
    return values, messages


def _as_lines(points: Sequence) -> list[list[dict]]:
    if not points:
        return []
    if all(isinstance(p, dict) for p in points):
        return [list(points)]
    if all(isinstance(line, (list, tuple)) and all(isinstance(p, dict) for p in line) for line in points):
        return [list(line) for line in points if line]
    raise SceneError("solve_batch: points must be a list of parameter dicts, or a list of lines (lists of dicts)")


@limited  # BLAS on one thread inside (solvers/threads.py)
def solve_batch(
    scene: Scene | str,
    points: Sequence[dict[str, Any]] | Sequence[Sequence[dict[str, Any]]],
    params: dict[str, Any] | None = None,
    *,
    intervals: int = 10,
    degree: int = 6,
    mesh: Mesh | None = None,
    method: str = "auto",
    error_tol: float | None = 1e-6,
    vary: Iterable[str] = (),
    maxiter: int = 8,
    compiled: bool = False,
) -> BatchResult:
    """Solve a scene at many parameter points of one structure at once (module docstring).

    points: parameter sets (dicts, each updating `params`) forming one lane, solved in order warm along
    it; or a list of lines (lists of dicts), e.g. the lines of a grid along its last axis. The points of
    all lines are returned flat, line after line. mesh/intervals/degree, method (of the cold solves),
    error_tol and vary as for `solve` (vary defaults to the names the points set). maxiter: batched
    Newton steps before a point falls back to the single solve. compiled: evaluate the KKT system and the
    certificate's values from C code (the system's C compiler, once per structure and mesh per machine,
    ~1-2 s; the same arithmetic, ~10× faster than CasADi's virtual machine); without a working compiler,
    the virtual machine.
    """
    t0, compiled = time.perf_counter(), check_flag("compiled", compiled)
    sc = load_scene(scene) if isinstance(scene, str) else scene
    lines = _as_lines(points)
    flat = [dict(params or {}, **p) for line in lines for p in line]
    names = {k for line in lines for p in line for k in p}
    vary = frozenset(names | set((vary,) if isinstance(vary, str) else vary)) & frozenset(sc.numeric_names())
    values, messages = _validated(sc, flat)
    mesh = check_mesh(mesh or Mesh.uniform(intervals, degree))
    first = next((v for v in values if v is not None), None)
    if first is None:
        return BatchResult(flat, [None] * len(flat), messages, ["refused"] * len(flat), time.perf_counter() - t0)
    structure = configure(sc, first, vary)
    ctx = _Context(sc, structure, get_nlp(structure, mesh), mesh, vary, error_tol, method, maxiter)
    run = _Run(ctx, flat, values, messages, names <= set(sc.numeric_names()))
    spans = np.cumsum([0] + [len(line) for line in lines])
    previous, _MODE.compiled = getattr(_MODE, "compiled", False), bool(compiled)
    try:
        run.lanes([list(range(a, b)) for a, b in zip(spans[:-1], spans[1:])])
    finally:
        _MODE.compiled = previous
    return BatchResult(flat, run.solutions, run.messages, run.starts, time.perf_counter() - t0)
