"""`solve`: the entry point. Chooses minimize / stationary / scan, certifies, picks the lowest energy.

The NLP of a scene structure and mesh is built once and cached; a re-solve after a
parameter change reuses it. Every Solution carries its certificate (KKT residual,
discretization error estimate from a companion solve on the coarsened mesh); a solve
that does not converge or fails its certificate raises SolveError.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Iterable
from dataclasses import replace
from typing import Any

import numpy as np

from ..errors import NoEquilibrium, SceneError, SolveError, format_params
from ..formulation.structure import configure
from ..limits import check_flag, check_mesh
from ..nlp import NLP
from ..scene.model import Scene
from ..scene.model import load as load_scene
from ..scene.validate import ValuesCheck
from ..solution import Solution
from ..transcription.radau import Mesh
from .cache import get_nlp, nlp_key
from .certificate import _certify, estimates, largest_moves
from .homotopy import applies as homotopy_applies
from .homotopy import followed as _followed
from .homotopy import seen, suspect
from .inertia import Singular, equilibrate, negatives, negatives_dense
from .ipopt import _ipopt
from .newton import _held_newton, _newton, kkt_at, kkt_check
from .refine import polished, solve_to_tolerance
from .request import plan
from .scan import _scan
from .threads import limited
from .transfer import WarmStart, warm_point
from .warm import warm_solve


def _resolve(scene: Scene | str, params: dict | None, intervals: int, degree: int, mesh: Mesh | None,
             vary: Iterable[str] = (), transcription: str | None = None):
    """(scene, validated values, structure, NLP) of a request, every check made. Requests of one shape (scene,
    mesh, vary, transcription) share this thread's Plan (solvers/request.py: the mesh and vary checked once, the
    values' checks re-run where names changed, the structure found by its decisions): the per-structure fast path
    of warm re-solves. Other requests take _resolve_plain. The NLP is looked up in the NLP cache every time."""
    if isinstance(scene, str):
        scene = load_scene(scene)  # catalogue scenes are kept, files re-read when they change
    shape = plan(scene, intervals, degree, mesh, vary, transcription)
    if shape is not None:
        return shape(params)
    scene, values, structure, mesh, nkey = _resolve_plain(scene, params, intervals, degree, mesh, vary,
                                                          transcription)
    return scene, values, structure, get_nlp(structure, mesh, nkey)


def _resolve_plain(scene: Scene, params: dict | None, intervals: int, degree: int, mesh: Mesh | None,
                   vary: Iterable[str] = (), transcription: str | None = None) -> tuple[Scene, dict, Any, Mesh, tuple]:
    """(scene, validated values, structure, mesh, NLP cache key): every check made."""
    values = scene.params(params)
    _values_check(scene)(values)  # = scene.check_admissible(values), the parts unchanged since the last call skipped
    mesh = check_mesh(mesh or Mesh.uniform(intervals, degree))
    if transcription is not None and transcription != mesh.family:  # the scheme on that mesh
        mesh = Mesh(mesh.breaks, mesh.degree, transcription)
    structure = configure(scene, values, vary)
    return scene, values, structure, mesh, nlp_key(structure, mesh)


_CHECKS = threading.local()  # per thread: {id(scene): (scene, its ValuesCheck)} (a ValuesCheck holds state)
CHECKS_KEPT = 8


def _values_check(scene: Scene) -> ValuesCheck:
    """This thread's ValuesCheck of the scene: a sweep's or continuation's next values re-check only the parts of
    the scene whose names changed (the same checks, order and messages as scene.check_admissible)."""
    kept = getattr(_CHECKS, "kept", None)
    if kept is None:
        kept = _CHECKS.kept = {}
    hit = kept.get(id(scene))
    if hit is None or hit[0] is not scene:
        if len(kept) >= CHECKS_KEPT:
            kept.clear()
        hit = kept[id(scene)] = (scene, ValuesCheck(scene))
    return hit[1]


@limited  # BLAS on one thread inside (solvers/threads.py)
def solve(
    scene: Scene | str,
    params: dict[str, Any] | None = None,
    *,
    intervals: int = 10,
    degree: int = 6,
    mesh: Mesh | None = None,
    method: str = "auto",
    start: Solution | WarmStart | None = None,
    estimate_error: bool = True,
    error_tol: float | None = 1e-6,
    vary: Iterable[str] = (),
    transcription: str | None = None,
    tol: float | None = None,
    homotopy: bool | None = None,
    compiled: bool = False,
) -> Solution:
    """Solve a scene for an equilibrium.

    method: 'auto' (default: 'minimize', and where no interior minimum exists, the
    stationary points of the reduced energy; at once where the scene's [solver] scan_first says
    so), 'minimize' (IPOPT, finds minima of Π; then a Newton polish), 'stationary' (Newton on the
    KKT system from `start`; without a start, from a scan of the reduced energy Π(γ) over the free boundary: finds any
    equilibrium, stable or not).
    start: a previous Solution or a WarmStart (any mesh) used as the initial guess (warm start).
    error_tol: raise SolveError when the error estimate exceeds it (None: accept any);
    among several equilibria found, those within it compete for the lowest energy.
    vary: parameters the caller varies or differentiates in (a sweep, a continuation, a design):
    the terms that depend on them stay in the formulation even where they are zero.
    transcription: the collocation scheme, 'radau' (default, or the mesh's) or 'lobatto'.
    tol: error control: refine the mesh until the error estimate of every reported quantity meets it
    (solvers/refine.py; SolveError naming the tolerance reached otherwise).
    homotopy: follow the loads up from the load-free state (solvers/homotopy.py): True always, False
    never, None (default) for a direct solve of a scene without free boundaries or declared guesses
    when the direct result is suspect (failed, self-crossing, loads ≥ 100 EI/ℓ²). The solution then
    is the followed one; the others seen are in `other_equilibria`.
    compiled: a warm stationary re-solve (method='stationary' with a start) evaluates its KKT systems and its
    certificate's values from C code generated for the structure and mesh (the system's C compiler, once per
    machine, ~1-2 s; solvers/warm.py); the same answers to round-off. Every warm stationary re-solve of a
    dense KKT system (≤ 400 rows) takes the lean path of solvers/warm.py, compiled or not.
    """
    if compiled is not False and compiled is not True:
        compiled = check_flag("compiled", compiled)
    if estimate_error is not True and estimate_error is not False:
        estimate_error = check_flag("estimate_error", estimate_error)
    if tol is not None:
        return solve_to_tolerance(scene, params, tol=tol, mesh=mesh, intervals=intervals, degree=degree,
                                  method=method, start=start, vary=vary, transcription=transcription,
                                  homotopy=homotopy)
    t0 = time.perf_counter()
    if method not in ("auto", "minimize", "stationary"):
        raise SceneError(f"method must be 'auto', 'minimize' or 'stationary', got {method!r}")
    scene, values, structure, nlp = _resolve(scene, params, intervals, degree, mesh, vary, transcription)
    pv = nlp.pvec(values)
    if isinstance(start, Solution) and start.__dict__.get("_nlp") is nlp:
        x0, lam0, own = start.x, start.lam, False  # (the start's own arrays, read only: copied for the ordinary path)
    else:
        (x0, lam0), own = _start(nlp, values, start), True
    vary = vary if type(vary) is frozenset else frozenset((vary,) if isinstance(vary, str) else vary)
    follow = homotopy is not False and (homotopy is not None or method == "auto") and \
        homotopy_applies(scene, nlp, values, method, start, homotopy)  # (its answer: False where skipped)
    if method == "stationary" and start is not None and not follow:  # the lean warm path (solvers/warm.py)
        sol = warm_solve(values, structure, nlp, x0, lam0, pv, t0, vary, estimate_error, error_tol, compiled)
        if sol is not None:
            return sol
    if not own:
        x0, lam0 = np.array(x0), np.array(lam0)  # (warm_point's copies)
    try:
        candidates, iters, status = _candidates(nlp, values, pv, method, start is not None, x0, lam0)
        sols = [_certify(scene, values, structure, nlp, x, lam, res, pv, status, method, iters, t0, vary)
                for x, lam, res in candidates]
    except (NoEquilibrium, SolveError):
        if not follow:
            raise
        sols = []
    if follow and (homotopy or suspect(sols, nlp, values)):  # the branch from the load-free state
        return _followed(scene, values, nlp, sols, vary, estimate_error, error_tol)
    if not estimate_error:
        sol = min(sols, key=lambda s: s.energy)  # of several equilibria, the one of lowest energy
        return sol.with_certificate(replace(sol.certificate, solve_time_s=time.perf_counter() - t0))
    est = [estimates(scene, values, nlp, s) for s in sols]
    sols, est = polished(scene, values, nlp, sols, est, error_tol)  # near a bifurcation (solvers/refine.py)
    k = _choose(sols, est, error_tol, values)
    disc, cond, moves = est[k]
    # every reported quantity's estimate is computed on demand (Solution.quantity_estimates), from the same companions
    out = sols[k].with_certificate(sols[k].certificate.estimated(disc, cond, time.perf_counter() - t0, moves))
    return out.with_others(seen(s, "scan") for j, s in enumerate(sols) if j != k) if len(sols) > 1 else out


def _candidates(nlp: NLP, values: dict, pv, method: str, warm: bool, x0, lam0) -> tuple[list, int, str]:
    """The equilibria the method finds: ([(x, λ, KKT residual)], iterations, status)."""
    if method == "stationary" and (warm or not nlp.free_index):
        # Newton from the start, or from the scene's guess when there is no free boundary to scan
        x, lam, iters, res = _newton(nlp, x0, lam0, pv, maxiter=60)
        return [(x, lam, res)], iters, "converged"
    if method == "stationary":  # every equilibrium: the branches of fixed-γ minima no sweep visited too
        return _scan(nlp, values, pv, branches=True)
    if method == "auto" and not warm and nlp.free_index and nlp.structure.scene.scan_first:
        return _scan(nlp, values, pv)  # (the scene's [solver] scan_first: a minimization would end on a bound)
    scan = _ScanOnce(nlp, values, pv)
    if method == "auto" and not warm and len(nlp.free_index) == 1 and _concave_at_start(nlp, values, pv, x0):
        superseding = _superseding_scan(nlp, pv, scan)
        if superseding is not None:
            return superseding
    try:
        x, lam, iters, status = _ipopt(nlp, values, x0, lam0, pv)
        x, lam, it2, res = _newton(nlp, x, lam, pv)
        if method == "auto" and kkt_check(nlp, x, lam, pv)[1] > 1.0:
            return scan()
        return [(x, lam, res)], iters + it2, status
    except (NoEquilibrium, SolveError):
        if method == "minimize" or not nlp.free_index:
            raise
        return scan()


class _ScanOnce:
    """The reduced-energy scan `_scan(nlp, values, pv)`, run at most once: its result, or the same
    exception, on every call (the scan starts from the scene's guess, not from the minimization's end,
    so its result does not depend on whether the minimization ran before it)."""

    def __init__(self, nlp: NLP, values: dict, pv) -> None:
        self.args, self.out, self.err = (nlp, values, pv), None, None

    def __call__(self) -> tuple[list, int, str]:
        if self.out is None and self.err is None:
            try:
                self.out = _scan(*self.args)
            except (NoEquilibrium, SolveError) as exc:
                self.err = exc
        if self.err is not None:
            raise self.err
        return self.out


def _superseding_scan(nlp: NLP, pv, scan: _ScanOnce) -> tuple[list, int, str] | None:
    """The scan's result where it shows that the minimization of `auto` would end where the scan takes
    over, so that the minimization (IPOPT) need not run; else None (the minimization then runs as before).

    The minimization ends at a minimum of Π: at an interior one it is a stationary point of the reduced
    energy Π(γ) = min_θ Π at which Π is a minimum (KKT inertia: exactly ng negative eigenvalues); the scan
    finds the stationary points of Π(γ) along the branches of fixed-γ minima it follows. Where none of them
    is a minimum (all are saddles: the default peel's front is a maximum of Π(γ)), or Π(γ) has none at all
    (NoEquilibrium, raised as the scan after the minimization would), no interior minimum lies on those
    branches, so the minimization ends on a bound (or fails) and `auto` returns the scan's result. Where
    one of them is a minimum, or the scan fails, or a count is singular (near a bifurcation), None."""
    try:
        found = scan()
    except NoEquilibrium:
        raise
    except SolveError:
        return None
    if not found[0] or any(_maybe_minimum(nlp, x, lam, pv) for x, lam, _ in found[0]):
        return None
    return found


def _concave_at_start(nlp: NLP, values: dict, pv, x0: np.ndarray) -> bool:
    """Whether the reduced energy Π(γ) is concave (d²Π/dγ² ≤ 0) at the start's free boundary γ0 (a held Newton
    from the start, newton._held_newton, and its tangent): there a descent from the start leaves γ0 rather
    than settling near it, so the minimization likely ends on a bound and the scan is tried first
    (_superseding_scan). Only the order of the work depends on it, not the answer."""
    (name, i), = nlp.free_index.items()
    lbx, ubx = nlp.bounds(values)
    if not lbx[i] < x0[i] < ubx[i]:
        return False
    info: dict = {}
    out = _held_newton(nlp, pv, {name: float(x0[i])}, np.array(x0, dtype=float), np.zeros(nlp.ng), maxiter=30,
                       rtol=1e-8, info=info)  # (the sign of d²Π/dγ² is all it needs)
    tangent = info.get("tangent", ())
    return out is not None and len(tangent) == 4 and tangent[3] <= 0.0


def _maybe_minimum(nlp: NLP, x: np.ndarray, lam: np.ndarray, pv) -> bool:
    """Whether (x, λ) may be a (local) minimum of Π: the KKT matrix has exactly ng negative eigenvalues (the
    reduced Hessian is positive definite), or its inertia is not determined (a vanishing pivot)."""
    _, K = kkt_at(nlp, x, lam, pv)
    try:
        if isinstance(K, np.ndarray):
            neg = negatives_dense(equilibrate(K)[0])
        else:
            neg = negatives(K, nlp.theta_index)
    except (Singular, RuntimeError, np.linalg.LinAlgError):
        return True
    return neg <= nlp.ng


def _choose(sols: list[Solution], est: list[tuple], error_tol: float | None, values: dict) -> int:
    """Index of the solution of lowest energy among those whose error estimate (the larger of the
    discretization and round-off parts) is within error_tol; SolveError when none is."""
    total = [max(disc, cond) for disc, cond, _ in est]
    good = [k for k in range(len(sols)) if error_tol is None or total[k] <= error_tol]
    if good:
        return min(good, key=lambda k: sols[k].energy)  # of several equilibria, the one of lowest energy
    k = min(range(len(sols)), key=lambda j: total[j])
    if est[k][1] > error_tol:
        stiff = ", ".join(f"{n} by {v:.3g}" for n, v in largest_moves(est[k][2]).items())
        raise SolveError(
            f"the equilibrium is ill-conditioned: the KKT residual {sols[k].kkt_residual:.2g} left by "
            f"round-off moves {stiff} (error estimate {total[k]:.3g} > error_tol = "
            f"{error_tol:.3g}). The state is nearly undetermined: near a bifurcation (a nearly singular reduced "
            f"Hessian) or on a (nearly) neutral family of equilibria; a finer mesh does not help. Try a start on "
            f"the other branch (e.g. the straight state), a load farther from the critical one, or accept the "
            f"estimate with a larger error_tol (--error-tol) (for {format_params(values)})"
        )
    raise SolveError(
        f"error estimate {total[k]:.3g} exceeds error_tol = {error_tol:.3g}: refine the mesh "
        f"(--intervals/--degree, --graded for boundary layers), ask for error control (tol, --tol), or raise "
        f"error_tol (--error-tol)"
    )


def _start(nlp: NLP, values: dict, start: Solution | WarmStart | None) -> tuple[np.ndarray, np.ndarray]:
    point = None if start is None else warm_point(start, nlp)
    if point is None:  # no start, or one of another structure: the scene's guess
        return nlp.default_start(values), np.zeros(nlp.ng)
    return point
