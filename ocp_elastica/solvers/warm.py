"""The certified warm re-solve, lean: Newton from a start on the same NLP, the KKT check, the error estimate
(its discretization part from the companion meshes, its round-off part through the KKT matrix) and the
Solution, with what does not change between re-solves of one NLP worked out once (a per-NLP `Kernel`).

The rules are those of the ordinary path (driver._candidates' warm Newton, certificate._certify,
certificate.estimates, driver._choose), step for step; what is saved is Python overhead: the companion
meshes, their NLPs and kernels looked up once, the LAPACK routines bound once, the values the certificate
reads at the solution (energy, end angles, chord, geometry) evaluated once and handed to the Solution, the
KKT matrix of Newton's last iterate handed to the round-off estimate, one Solution built instead of two; from
the EXPAND_AFTER-th warm re-solve of an NLP its evaluations run on their SX expansions (Kernel.count).
Where the ordinary path would take another route (the KKT check or a free boundary's bound fails, the
near-bifurcation polish) `warm_solve` returns None and the caller takes the ordinary path from the same
start: the same answer, or the same error.

From the EXPAND_AFTER-th warm re-solve of an NLP (warm.FUSED, the default) the numeric work — Newton, the
companions, the round-off moves — is one call of the NLP's fused CasADi Function (solvers/fused.py), Python
applying the same checks and rules to its results; where it would take another route than this lean path
(damping, more steps, a companion's Newton not finished in its steps, the refined companion) the lean path runs
from the same start. Its answers agree with the lean path's to round-off (tests/unit/test_warm_fused.py).

Two evaluation modes. Default: the NLP's own Functions (CasADi's virtual machine): the fast path gives the
ordinary path's answer and certificate bit for bit (tests/unit/test_warm_fast.py, with FUSED off).
`compiled=True`: the KKT system and the certificate's values from C code generated from the same expressions
(batch._compiled: the system's C compiler, once per structure and mesh per machine, kept in $OCP_ELASTICA_CACHE;
in every process the code is generated again to find its object by its hash, ~0.1-0.4 s per NLP on the first
compiled re-solve); the same arithmetic in another order, answers within round-off of the virtual machine's.
Without a working compiler, the virtual machine.
"""

from __future__ import annotations

import math
import threading
import time
from types import SimpleNamespace
from typing import Any

import numpy as np
import scipy.linalg

from ..errors import NoEquilibrium
from ..nlp import NLP, SYMBOLIC, Buffered
from ..solution import Solution
from ..transcription.radau import Mesh
from .cache import get_nlp
from .certificate import Certificate, _refined_estimate, residual_roundoff
from .ipopt import _check_interior
from .linalg import factorize
from .newton import KKT_TOL, _remember, damped_newton, kkt_tolerances
from .transfer import transfer_x

_EPS = np.finfo(float).eps
DENSE_MAX = 400  # KKT rows up to which an NLP gets a kernel (nlp.eval_kkt's dense matrices)
_GESV = scipy.linalg.get_lapack_funcs("gesv", (np.zeros((1, 1)),))  # getrf + getrs, linalg.DenseLU's routines
EXPAND_AFTER = 8  # warm re-solves of an NLP after which its evaluations switch to the SX expansions (count())
MEMO_MIN = 100  # KKT rows from which the round-off estimate's factorization is remembered (linalg.factorize memo)
_BUILD = threading.Lock()
FUSED = True  # warm re-solves from the EXPAND_AFTER-th on an NLP by its fused Function (solvers/fused.py)


def _solve(K: np.ndarray, b: np.ndarray) -> np.ndarray | None:
    """K⁻¹ b by LAPACK gesv (getrf then getrs: linalg.DenseLU's arithmetic, without its per-call lookups); None
    where K is singular."""
    _, _, out, info = _GESV(K, b)
    return out if info == 0 else None


class Kernel:
    """What a warm re-solve on `nlp` evaluates (KKT system, the certificate's values) and looks up once
    (the companion meshes' kernels, the reported free boundaries)."""

    def __init__(self, nlp: NLP, compiled: bool = False):
        self.nlp, self.compiled = nlp, compiled
        self.nx, self.n = nlp.nx, nlp.nx + nlp.ng
        self.free = list(nlp.free_index.values())
        names = [ph.name for ph in nlp.structure.phases]
        self.boundaries = []  # (phase index, at its end) of every boundary the scene names (Solution.free)
        for _, where in nlp.structure.scene.boundaries:
            phase, side = where.split(".")
            self.boundaries.append((names.index(phase), side == "end"))
        self.coarse = nlp.mesh.companion()
        self._reported = None  # (rows' unit columns E, names, scales, the columns scaled by 1/ℓ): roundoff()
        self._subs: dict[tuple, Kernel] = {}
        self._ops: dict[int, np.ndarray] = {}  # transfer operators to the kernels of _subs
        self._kkt = self._extras = None
        self.solves = 0  # warm re-solves on this kernel (count())
        if compiled:
            self._kkt, self._extras = _compiled_functions(nlp)
            self.compiled = self._kkt is not None  # (no working compiler: the virtual machine's route throughout)

    def count(self) -> None:
        """One more warm re-solve: at the EXPAND_AFTER-th, the NLP's and its companions' evaluations switch to
        their SX expansions (NLP.evaluate_often: small meshes, 1-20 ms once), not after 1000 evaluations
        (~150 warm re-solves): a sequence of warm re-solves is under way. A single warm re-solve on a new mesh
        (error control, a refinement) does not pay for it."""
        self.solves += 1
        if self.solves == EXPAND_AFTER and not self.compiled:
            self._expand()

    def _expand(self) -> None:
        self.nlp.evaluate_often()
        for sub in list(self._subs.values()):
            sub._expand()

    def kkt(self, x: np.ndarray, lam: np.ndarray, pv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(r, K dense) as nlp.eval_kkt."""
        if self._kkt is None:
            return self.nlp.eval_kkt(x, lam, pv)
        r, kd = self._kkt(x, lam, pv)
        return r, kd.reshape(self.n, self.n).T  # (column-major: a Fortran-ordered view, as LAPACK takes it)

    def extras(self, x: np.ndarray, pv: np.ndarray, geometry: bool = True) -> tuple:
        """(Π, end angles, chord r(ℓ) − r(0)[, phase starts, phase lengths, ℓ]) at x."""
        if self._extras is None:
            nlp = self.nlp
            out = (float(nlp.eval_fg(x, pv)[0][0]), nlp.eval_ends(x, pv)[0], nlp.eval_chord(x, pv)[0])
            if geometry:
                starts, lengths, ell = nlp.eval_geometry(x, pv)
                out += (starts, lengths, float(ell[0]))
            return out
        f, ends, chord, starts, lengths, ell = self._extras(x, pv)
        out = (float(f[0]), ends, chord)
        return out + (starts, lengths, float(ell[0])) if geometry else out

    def free_values(self, x: np.ndarray, starts, lengths, ell: float) -> list[float]:
        """Solution.free's values: free boundaries and named boundary positions, in units of ℓ."""
        out = [float(x[i]) / ell for i in self.free]
        out += [float(starts[i] + (lengths[i] if end else 0.0)) / ell for i, end in self.boundaries]
        return out

    def quantities(self, x: np.ndarray, energy: float, ends, chord, ell: float, escale: float) -> np.ndarray:
        """certificate._quantities from values at hand: free boundaries/ℓ, end angles, chord/ℓ, Π/escale."""
        a = len(self.free)
        b, c = a + ends.size, a + ends.size + chord.size
        q = np.empty(c + 1)
        q[:a] = x[self.free] / ell
        q[a:b] = ends
        q[b:c] = chord / ell
        q[c] = energy / escale
        return q

    def reported(self) -> tuple:
        """certificate._reported_rows as arrays: (E: the unit columns of the reported rows, names, the scales
        with 1 where they depend on the solution, the free boundaries' columns (scaled by 1/ℓ), the
        multipliers' (by 1/max(1, |λ|)))."""
        if self._reported is None:
            from .batch import _reported

            rows, names, kinds = _reported(self.nlp)
            E = np.zeros((self.n, len(rows)))
            E[rows, np.arange(len(rows))] = 1.0
            lengths = np.array([j for j, kind in enumerate(kinds) if kind == "length"], dtype=int)
            mults = np.array([j for j, kind in enumerate(kinds) if not isinstance(kind, str)], dtype=int)
            self._reported = (E, names, np.ones(len(rows)), lengths, mults)
        return self._reported

    def sub(self, mesh: Mesh) -> Kernel:
        """The kernel of this structure on another mesh (a companion of the estimate), kept."""
        key = mesh.key()
        hit = self._subs.get(key)
        if hit is None:
            hit = self._subs[key] = Kernel(get_nlp(self.nlp.structure, mesh), self.compiled)
        return hit

    def transfer(self, x: np.ndarray, dst: Kernel) -> np.ndarray:
        """x moved onto dst's mesh (transfer.transfer_x; compiled kernels: its matrix, one product)."""
        if not self.compiled:
            return transfer_x(self.nlp, x, dst.nlp)
        T = self._ops.get(id(dst))
        if T is None:
            from .batch import _transfer_operator

            T = self._ops[id(dst)] = _transfer_operator(self.nlp, dst.nlp)  # (dst is kept in self._subs)
        return T @ x


def _compiled_functions(nlp: NLP) -> tuple[Buffered | None, Buffered | None]:
    """The KKT system (dense) and the certificate's values of nlp as compiled C (batch._compiled), or (None,
    None) without a working compiler."""
    from .batch import _compiled, _extras, _kkt_dense

    with SYMBOLIC:
        kkt = _compiled(_kkt_dense(nlp))
        extras = _compiled(_extras(nlp)) if kkt is not None else None
    if kkt is None or extras is None:
        return None, None
    return Buffered(kkt), Buffered(extras)


def kernel(nlp: NLP, compiled: bool = False) -> Kernel | None:
    """nlp's kernel (built once, kept on the NLP), None for a sparse KKT system (over DENSE_MAX rows)."""
    if nlp.nx + nlp.ng > DENSE_MAX:
        return None
    table = nlp.__dict__.get("_warm_kernels")
    if table is None:
        table = nlp.__dict__.setdefault("_warm_kernels", {})
    hit = table.get(compiled)
    if hit is None:
        with _BUILD:
            hit = table.get(compiled)
            if hit is None:
                hit = table[compiled] = Kernel(nlp, compiled)
    return hit


def newton(k: Kernel, x: np.ndarray, lam: np.ndarray, pv: np.ndarray, tol: float = 1e-12, maxiter: int = 60,
           first: tuple | None = None):
    """newton._newton (damped Newton on the KKT system, the same steps and stops) on the kernel's evaluations;
    `first`: (r, K) at the start, where already evaluated. Returns (x, λ, iterations, ‖r‖∞, r, K) at the last
    iterate."""
    z = np.concatenate([x, lam])
    nx = k.nx
    r, K = k.kkt(z[:nx], z[nx:], pv) if first is None else first
    z, r, K, norm, it = damped_newton(z, r, K, lambda zt: k.kkt(zt[:nx], zt[nx:], pv), _solve, tol, maxiter)
    _remember(k.nlp, z[:nx], z[nx:], pv, r, K)  # (newton.kkt_at finds it: the round-off estimate, stability)
    return z[:nx], z[nx:], it, norm, r, K


def _kkt_ratio(norm: float, r: np.ndarray, K: np.ndarray, x: np.ndarray, lam: np.ndarray) -> float:
    """newton.kkt_check's ratio from Newton's last residual r (‖r‖∞ = norm) and matrix K at (x, λ)."""
    if not (np.isfinite(x).all() and np.isfinite(lam).all()):
        return math.inf
    if not r.size:
        return 0.0
    if not math.isfinite(norm):  # (a NaN or an infinity in r)
        return math.inf
    if norm <= KKT_TOL:
        return float(norm) / KKT_TOL
    return float(np.max(np.abs(r) / kkt_tolerances(K, np.concatenate([x, lam]))))


def companion(k: Kernel, ck: Kernel, x: np.ndarray, lam: np.ndarray, pv: np.ndarray, res0: float):
    """certificate._companion_from on kernels: the equilibrium on ck's mesh from (x, λ) on k's: the transferred
    point, one Newton step from it, or Newton to a residual ≤ 1e-7 (None where that fails)."""
    xc = k.transfer(x, ck)
    lc = np.array(lam, dtype=float)
    r0, K0 = ck.kkt(xc, lc, pv)
    n0 = np.abs(r0).max() if r0.size else 0.0
    if n0 <= 10 * res0 + 1e-13:
        return xc
    if n0 < 1e-6:
        dz = _solve(K0, -r0)
        return None if dz is None else xc + dz[: ck.nx]
    xc, _, _, res, _, _ = newton(ck, xc, lc, pv, maxiter=20, first=(r0, K0))
    return xc if res <= 1e-7 else None


def discretization(k: Kernel, x, lam, pv, res: float, ext: tuple) -> tuple[float, list | None, Any]:
    """certificate._error_estimate on kernels (the same companions, order credit and floors), from the values
    at the solution `ext` = kernel.extras; returns (estimate, the companions solved, the refined companion)."""
    energy, ends, chord, starts, lengths, ell = ext
    mesh = k.nlp.mesh
    scale = max(1.0, float(np.abs(ends).max()), *(abs(v) for v in k.free_values(x, starts, lengths, ell)))
    floor = _EPS * k.nx * scale
    if k.coarse is None:
        return float("nan"), None, None
    escale = max(1.0, abs(energy))
    q_fine = k.quantities(x, energy, ends, chord, ell, escale)
    ck = k.sub(k.coarse)
    xc = companion(k, ck, x, lam, pv, res)
    if xc is None:
        return float("inf"), None, None
    comps = [(ck.nlp, xc)]
    q_coarse = ck.quantities(xc, *ck.extras(xc, pv, geometry=False), ell, escale)
    d1 = float(np.max(np.abs(q_fine - q_coarse)))
    if mesh.intervals == 1 or d1 <= 1e3 * floor:
        return float(max(d1, floor)), comps, None
    credit = (mesh.intervals / k.coarse.intervals) ** (k.nlp.transcription.order - 2)
    d2, refined = None, None
    if k.coarse.intervals > 1:
        c2 = ck.sub(k.coarse.coarsened())
        x2 = companion(ck, c2, xc, lam, pv, res)
        if x2 is not None:
            comps.append((c2.nlp, x2))
            d2 = float(np.max(np.abs(q_coarse - c2.quantities(x2, *c2.extras(x2, pv, geometry=False), ell, escale))))
    if d2 is None:
        est = d1 / credit  # two intervals (or a failed coarser solve): the order cannot be checked
    elif d2 / d1 >= credit:
        est = d1 / credit
    else:  # before the asymptotic range: the refined companion (the ordinary route)
        rho = d2 / d1
        holder = SimpleNamespace(x=x, lam=lam, kkt_residual=res)
        est = _refined_estimate(k.nlp, holder, pv, q_fine, q_fine - q_coarse, floor, ell, escale)
        refined = holder.__dict__.get("_refined_companion")
        est = max(d1 / (rho - 1) if rho >= 2 else d1, est)
    return float(max(est, floor)), comps, refined


def roundoff(k: Kernel, r: np.ndarray, K: np.ndarray, x: np.ndarray, lam: np.ndarray,
             ell: float) -> tuple[float, dict]:
    """certificate._roundoff_estimate from the KKT residual and matrix at the solution (Newton's last
    evaluation): the move |(K⁻¹ r)_i| + Σ_j |K⁻¹_ij| ρ_j of every reported quantity (ρ: the rows' round-off
    levels, certificate.residual_roundoff), scaled; (largest, moves)."""
    E, names, ones, lengths, mults = k.reported()
    if not names:
        return 0.0, {}
    scale = ones.copy()
    scale[lengths] = 1.0 / ell
    scale[mults] = 1.0 / np.maximum(1.0, np.abs(lam))  # (the multipliers' rows in g's order)
    if K.shape[0] < MEMO_MIN:  # (a small factorization costs less than remembering it)
        Y = _solve(K, E)
    else:
        try:
            Y = factorize(K, memo=True).solve(E)  # remembered: the sensitivities at this point find it
        except (RuntimeError, np.linalg.LinAlgError):  # singular: a neutral direction
            Y = None
    if Y is None or not np.isfinite(Y).all():
        return float("inf"), {name: float("inf") for name in names}
    rho = residual_roundoff(k.nlp, K, np.concatenate([x, lam]))
    move = (np.abs(Y.T @ r) + np.abs(Y).T @ rho) * scale
    return float(move.max()), dict(zip(names, move.tolist()))


def _lean(k: Kernel, x0: np.ndarray, lam0: np.ndarray, pv: np.ndarray, values: dict, estimate: bool):
    """The lean route: Newton, the KKT and interior checks, the extras and (estimate) the estimate's parts
    (disc, companions, refined companion, round-off, moves); None where the ordinary path takes another route."""
    x, lam, iters, res, r, K = newton(k, x0, lam0, pv)
    if not _kkt_ratio(res, r, K, x, lam) <= 1.0:
        return None
    try:
        _check_interior(k.nlp, values, x)
    except NoEquilibrium:
        return None
    ext = k.extras(x, pv)
    if not estimate:
        return x, lam, iters, res, ext, None
    disc, comps, refined = discretization(k, x, lam, pv, float(res), ext)
    cond, moves = roundoff(k, r, K, x, lam, ext[5])
    return x, lam, iters, res, ext, (disc, comps, refined, cond, moves)


_FUSED_MODULE: list = []  # [solvers/fused.py], imported on the first fused route


def _fused_module():
    from . import fused

    _FUSED_MODULE.append(fused)
    return fused


def _route(k: Kernel, x0, lam0, pv, values: dict, estimate: bool):
    """The fused Function's route (solvers/fused.py) where it applies (FUSED, from the EXPAND_AFTER-th warm
    re-solve of the NLP), else or where it declines the lean route: _lean's tuple, or None."""
    if FUSED and k.solves >= EXPAND_AFTER:
        fused = _FUSED_MODULE[0] if _FUSED_MODULE else _fused_module()  # (an import statement costs ~0.5 µs)
        got = fused.tried(k, x0, lam0, pv, values, estimate)
        if got is not None:
            return got
    return _lean(k, x0, lam0, pv, values, estimate)


def warm_solve(values: dict, structure, nlp: NLP, x0: np.ndarray, lam0: np.ndarray, pv: np.ndarray, t0: float,
               vary: frozenset, estimate_error: bool, error_tol: float | None, compiled: bool = False):
    """The certified stationary re-solve from (x0, λ0) on nlp: the Solution the ordinary path
    (driver.solve(method='stationary', start=...)) returns, or None where that path takes another route
    (it is then to be taken: a failed check's error, the near-bifurcation polish). SolveError where the
    estimate exceeds error_tol (driver._choose's message)."""
    table = nlp.__dict__.get("_warm_kernels")  # (= kernel(nlp, compiled), without its call where it is built)
    k = table.get(compiled) if table is not None else None
    if k is None:
        k = kernel(nlp, compiled)
        if k is None:
            return None
    k.count()
    got = _route(k, x0, lam0, pv, values, estimate_error)
    if got is None:
        return None
    x, lam, iters, res, ext, parts = got
    if parts is None:
        cert = _certificate(kkt_residual=float(res), status="converged", method="stationary", iterations=int(iters),
                            solve_time_s=time.perf_counter() - t0)
        return _solution(nlp, structure, values, x, lam, ext[0], cert, vary, ext, None, None)
    disc, comps, refined, cond, moves = parts
    if error_tol is not None and not cond <= error_tol:
        return None  # the ordinary path polishes it (refine.polished)
    total = max(disc, cond)
    cert = _certificate(kkt_residual=float(res), status="converged", method="stationary", iterations=int(iters),
                        solve_time_s=time.perf_counter() - t0, discretization=float(disc), roundoff=float(cond),
                        error_estimate=float(total), roundoff_moves=moves)  # (= Certificate.estimated)
    sol = _solution(nlp, structure, values, x, lam, ext[0], cert, vary, ext, comps, refined)
    if error_tol is not None and not total <= error_tol:
        from .driver import _choose

        _choose([sol], [(disc, cond, moves)], error_tol, values)  # its SolveError
    return sol


_CERTIFICATE: list = []  # [the fields of a Certificate with its defaults, in its order] (_certificate)


def _certificate(**given: Any) -> Certificate:
    """Certificate(**given), its fields set at once (a frozen dataclass's __init__ sets them one by one; it has no
    __post_init__): the defaults, in the fields' order, updated with `given`."""
    if not _CERTIFICATE:
        _CERTIFICATE.append(Certificate(kkt_residual=0.0, status="", method="", iterations=0,
                                        solve_time_s=0.0).__dict__)
    cert = object.__new__(Certificate)
    fields = cert.__dict__
    fields.update(_CERTIFICATE[0])
    fields.update(given)
    return cert


def _solution(nlp: NLP, structure, values: dict, x, lam, energy: float, cert: Certificate, vary, ext: tuple,
              comps: list | None, refined: Any):
    """Solution.build with the values the certificate evaluated at the solution kept (its cached fields: the
    geometry and end angles of `ext` = Kernel.extras, the companions, the refined companion)."""
    sol = Solution.build(nlp, structure, values, x, lam, energy, cert, vary)
    fields = sol.__dict__
    fields["_geom"], fields["_ends"] = (ext[3], ext[4], ext[5]), ext[1]
    if comps is not None:
        fields["_companions"] = comps
    if refined is not None:
        fields["_refined_companion"] = refined
    return sol
