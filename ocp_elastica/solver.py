"""Solvers: `minimize` (IPOPT through casadi.nlpsol, then a KKT Newton polish) and
`stationary` (Newton on the KKT system, warm-started: finds any equilibrium).

The NLP of a scene structure and mesh is built once and cached; a re-solve after a
parameter change reuses it. Every Solution carries its certificate (KKT residual,
discretization error estimate from a companion solve on the coarsened mesh); a solve
that does not converge or fails its certificate raises SolveError.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import scipy.optimize
import scipy.sparse.linalg

from .collocation import Mesh, transfer_matrix
from .errors import NoEquilibrium, SolveError
from .inertia import Singular, factor, negatives, negatives_factored, solve_factored
from .nlp import NLP, Structure, configure
from .scene import Scene
from .scene import load as load_scene
from .solution import Solution

# IPOPT statuses taken as converged; the KKT certificate is then checked independently.
_IPOPT_OK = ("Solve_Succeeded", "Solved_To_Acceptable_Level", "Search_Direction_Becomes_Too_Small")
KKT_TOL = 1e-9  # certificate: ‖∇Π + Jᵀλ‖∞ and ‖g‖∞ at the solution
_CACHE: dict[tuple, NLP] = {}


def get_nlp(structure: Structure, mesh: Mesh) -> NLP:
    """The cached NLP of this structure on this mesh (built on first use)."""
    key = (structure.key(), mesh.key())
    nlp = _CACHE.get(key)
    if nlp is None:
        nlp = _CACHE[key] = NLP(structure, mesh)
    return nlp


def clear_cache() -> None:
    _CACHE.clear()


def _resolve(scene: Scene | str, params: dict | None, intervals: int, degree: int, mesh: Mesh | None):
    if isinstance(scene, str):
        scene = load_scene(scene)
    values = scene.params(params)
    scene.check_admissible(values)
    mesh = mesh or Mesh.uniform(intervals, degree)
    return scene, values, get_nlp(configure(scene, values), mesh)


def solve(
    scene: Scene | str,
    params: dict[str, Any] | None = None,
    *,
    intervals: int = 10,
    degree: int = 6,
    mesh: Mesh | None = None,
    method: str = "auto",
    start: Solution | None = None,
    estimate_error: bool = True,
    error_tol: float | None = 1e-6,
) -> Solution:
    """Solve a scene for an equilibrium.

    method: 'auto' (default: 'minimize', and where no interior minimum exists, the
    stationary points of the reduced energy), 'minimize' (IPOPT, finds minima of Π; then
    a Newton polish), 'stationary' (Newton on the KKT system from `start`; without a
    start, from a scan of the reduced energy Π(γ) over the free boundary: finds any
    equilibrium, stable or not).
    start: a previous Solution (any mesh) used as the initial guess (warm start).
    error_tol: raise SolveError when the error estimate exceeds it (None: accept any);
    among several equilibria found, those within it compete for the lowest energy.
    """
    t0 = time.perf_counter()
    if method not in ("auto", "minimize", "stationary"):
        raise ValueError(f"method must be 'auto', 'minimize' or 'stationary', got {method!r}")
    scene, values, nlp = _resolve(scene, params, intervals, degree, mesh)
    pv = nlp.pvec(values)
    x0, lam0 = _start(nlp, values, start)
    if method == "stationary" and (start is not None or not nlp.free_index):
        # Newton from the start, or from the scene's guess when there is no free boundary to scan
        x, lam, iters, res = _newton(nlp, x0, lam0, pv, maxiter=60)
        candidates, status = [(x, lam, res)], "converged"
    elif method == "stationary":
        candidates, iters, status = _scan(nlp, values, pv)
    else:
        try:
            x, lam, iters, status = _ipopt(nlp, values, x0, lam0, pv)
            x, lam, it2, res = _newton(nlp, x, lam, pv)
            iters += it2
            candidates = [(x, lam, res)]
            if method == "auto" and res > KKT_TOL:
                candidates, iters, status = _scan(nlp, values, pv)
        except (NoEquilibrium, SolveError):
            if method == "minimize" or not nlp.free_index:
                raise
            candidates, iters, status = _scan(nlp, values, pv)
    sols = [_certify(scene, values, nlp, x, lam, res, pv, status, method, iters, t0) for x, lam, res in candidates]
    if estimate_error:
        moves = {}  # per solution: how far round-off moves each free boundary
        for sol in sols:
            disc = _error_estimate(scene, values, nlp, sol)
            cond, moves[id(sol)] = _roundoff_estimate(nlp, sol)
            sol.extras["roundoff_estimate"] = cond
            sol.error_estimate = max(disc, cond)
        if error_tol is not None:
            good = [s for s in sols if s.error_estimate <= error_tol]
            if not good:
                best = min(sols, key=lambda s: s.error_estimate)
                if best.extras["roundoff_estimate"] > error_tol:
                    stiff = ", ".join(f"{k} by {v:.3g}" for k, v in moves[id(best)].items())
                    raise SolveError(
                        f"the equilibrium is ill-conditioned: the KKT residual {best.kkt_residual:.2g} left by "
                        f"round-off moves {stiff} (error estimate {best.error_estimate:.3g} > error_tol = "
                        f"{error_tol:.3g}). Π is nearly flat along the free boundary, a (nearly) neutral family of "
                        f"equilibria; a finer mesh does not help (for {_fmt_params(values)})"
                    )
                raise SolveError(
                    f"error estimate {best.error_estimate:.3g} exceeds error_tol = {error_tol:.3g}: refine the mesh "
                    f"(--intervals/--degree) or raise error_tol"
                )
            sols = good
    sol = min(sols, key=lambda s: s.energy)  # of several equilibria, the one of lowest energy
    sol.solve_time = time.perf_counter() - t0
    return sol


def _start(nlp: NLP, values: dict, start: Solution | None) -> tuple[np.ndarray, np.ndarray]:
    if start is None:
        return nlp.default_start(values), np.zeros(nlp.ng)
    if start.nlp is nlp:
        return start.x.copy(), start.lam.copy()
    if start.nlp.structure.key() != nlp.structure.key():
        return nlp.default_start(values), np.zeros(nlp.ng)
    return transfer(start, nlp), start.lam.copy()


def transfer(sol: Solution, nlp: NLP) -> np.ndarray:
    """Interpolate a solution onto another mesh of the same structure."""
    return _transfer_x(sol.nlp, sol.x, nlp)


def _transfer_x(src: NLP, x_src: np.ndarray, dst: NLP) -> np.ndarray:
    x = np.zeros(dst.nx)
    T = transfer_matrix(src.mesh, dst.mesh)
    for name, sl in dst.theta_slices.items():
        x[sl] = T @ x_src[src.theta_slices[name]]
    for name, i in dst.free_index.items():
        x[i] = x_src[src.free_index[name]]
    x[dst.aux_slice] = x_src[src.aux_slice]  # positions and pinned lengths: mesh independent
    return x


def _ipopt(nlp: NLP, values: dict, x0, lam0, pv):
    lbx, ubx = nlp.bounds(values)
    x0 = np.clip(x0, lbx, ubx)
    res = nlp.ipopt(x0=x0, p=pv, lbg=0.0, ubg=0.0, lbx=lbx, ubx=ubx, lam_g0=lam0)
    stats = nlp.ipopt.stats()
    status = stats["return_status"]
    if status not in _IPOPT_OK:
        raise SolveError(f"IPOPT did not converge: {status} after {stats['iter_count']} iterations")
    x = np.array(res["x"]).ravel()
    _check_interior(nlp, values, x)
    return x, np.array(res["lam_g"]).ravel(), int(stats["iter_count"]), status


def _scan(nlp: NLP, values: dict, pv, points: int = 12):
    """Stationary points of the reduced energy Π(γ) = min_θ Π(θ, γ) over one free boundary.

    θ is minimized at fixed γ on a grid of the free boundary's range (warm: Newton on the held
    KKT system where it verifiably finds a minimum, else IPOPT); the reduced gradient dΠ/dγ is
    ∂L/∂γ there. The grid is swept twice, up from the lower end and then back down, because the
    minimizing branch at fixed γ need not be unique: each sweep follows the branch it is on, and
    where the upward one jumps to another, the downward one, started from the upward one's last
    solution, follows that branch back (it gives up after two failed minimizations in a row). The
    second sweep is skipped when the first provably stayed on one branch (every step a verified
    Newton continuation). A sign change brackets an equilibrium; Brent's method narrows it and
    Newton on the KKT system converges.
    Returns all distinct equilibria found ([(x, λ, KKT residual)], iterations, status).
    """
    if len(nlp.free_index) != 1:
        raise SolveError("the reduced-energy scan needs exactly one free boundary; give a start")
    (name, i), = nlp.free_index.items()
    lbx, ubx = nlp.bounds(values)
    # linear in the free boundary's range, and geometric toward both ends (where a phase is short, its
    # equilibrium may sit within a boundary-layer width of the end: large loads)
    span = ubx[i] - lbx[i]
    geometric = span * np.geomspace(1e-4, 0.5 / points, 8)
    grid = np.unique(np.concatenate([lbx[i] + geometric, np.linspace(lbx[i], ubx[i], points + 2)[1:-1],
                                     ubx[i] - geometric[::-1]]))
    iters = 0
    candidates, flat, forward = [], [], None
    for sweep in (0, 1):
        if sweep == 0:
            samples, it, one_branch = _sweep(nlp, values, pv, name, grid)
            forward = samples
        else:  # back down from the top of the upward sweep, along the branch it ended on
            top = next((k for k in range(len(grid) - 1, -1, -1) if forward[k] is not None), None)
            if one_branch or top is None or top == 0:
                break  # (the upward sweep never left its branch: going back down would retrace it)
            down, it, _ = _sweep(nlp, values, pv, name, grid[:top][::-1], give_up=2,
                                 start=(forward[top][2], forward[top][3]))
            samples = down[::-1] + [forward[top]] + [None] * (len(grid) - top - 1)  # ascending in γ
        iters += it
        found, it, flats = _brackets(nlp, values, pv, name, samples, lbx[i], ubx[i])
        iters += it
        flat += flats
        for x, lam, res in found:
            if not any(abs(x[i] - c[0][i]) <= 1e-7 * span and np.max(np.abs(x - c[0])) <= 1e-6 for c in candidates):
                candidates.append((x, lam, res))
    if not candidates and flat:
        lo, hi, ga, gb = flat[0]
        raise SolveError(
            f"the equilibrium is ill-conditioned: dΠ/d{name} changes sign between {name} = {lo:.6g} and {hi:.6g} "
            f"({ga:.3g}, {gb:.3g}) but its sign there is not reproducible: Π is flat to round-off along {name}, a "
            f"(nearly) neutral family of equilibria; a finer mesh does not help (for {_fmt_params(values)})"
        )
    if not candidates:
        raise NoEquilibrium(
            f"no equilibrium with the free boundary {name} inside the rod: the reduced energy Π({name}) = min_θ Π "
            f"has no stationary point for {name} in ({lbx[i]:.3g}, {ubx[i]:.3g}): {_why_none(nlp, name, forward)} "
            f"(for {_fmt_params(values)})"
        )
    return candidates, iters, f"stationary (reduced-energy scan, {len(candidates)} found)"


def _sweep(nlp: NLP, values: dict, pv, name: str, order, give_up: int | None = None,
           start: tuple | None = None) -> tuple[list, int, bool]:
    """Fixed-γ minimizations along `order`, each warm from the last: [(γ, dΠ/dγ, x, λ) or None],
    iterations, and whether the sweep provably stayed on one branch: every step after the first a
    held Newton continuation accepted at a verified minimum (no IPOPT, no failure).

    give_up: stop after that many failed minimizations in a row (the rest is None).
    start: (x, λ) to start from; else the scene's guess."""
    if start is not None:
        x_prev, lam_prev = start
    else:
        # slightly off the scene's guess: a guess that is a stationary point by symmetry (a straight
        # rod along a load) would otherwise stay put, even where it is a saddle
        x_prev, lam_prev = nlp.default_start(values), None
        for sl in nlp.theta_slices.values():
            x_prev[sl] += 1e-4
    samples, iters, failed, one_branch = [], 0, 0, True
    for k, gam in enumerate(order):
        out = None
        if lam_prev is not None:
            out = _held_newton(nlp, pv, {name: gam}, np.array(x_prev, dtype=float), np.array(lam_prev, dtype=float))
        if out is None:
            one_branch = one_branch and k == 0
            out = fixed_boundary_solve(nlp, values, pv, {name: gam}, x_prev)
        if out is None:
            samples.append(None)
            lam_prev, failed = None, failed + 1
            if give_up is not None and failed >= give_up:
                samples += [None] * (len(order) - len(samples))
                break
            continue
        x_prev, lam_prev, dpi, it = out
        iters += it
        failed = 0
        samples.append((gam, dpi, x_prev, lam_prev))
    return samples, iters, one_branch


def _brackets(nlp: NLP, values: dict, pv, name: str, samples: list, lo: float, hi: float):
    """The equilibria in the sign changes of dΠ/dγ between neighbouring samples (ascending in γ):
    ([(x, λ, KKT residual)], iterations, [brackets whose sign does not reproduce])."""
    i = nlp.free_index[name]
    candidates, flat, iters = [], [], 0
    for a, b in zip(samples[:-1], samples[1:]):
        if a is None or b is None or np.sign(a[1]) == np.sign(b[1]):
            continue
        cache: dict[float, tuple] = {}

        def reduced_gradient(g: float, warm=a, cache=cache) -> float:
            near = min(cache.values(), key=lambda e: abs(e[0][i] - g)) if cache else (warm[2], warm[3])
            # a warm held Newton, else IPOPT polished by Newton (IPOPT's bound multiplier alone can be
            # off by its tolerance, which decides signs where Π(γ) is flat)
            out = _held_newton(nlp, pv, {name: g}, np.array(near[0], dtype=float), np.array(near[1], dtype=float))
            if out is None:
                out = fixed_boundary_solve(nlp, values, pv, {name: g}, near[0], polish=True)
            if out is None:
                raise SolveError(f"the fixed-{name} solve failed at {name} = {g:.6g}")
            cache[g] = out
            return out[2]

        try:
            root = scipy.optimize.brentq(reduced_gradient, a[0], b[0], xtol=1e-9 * (hi - lo), maxiter=60)
        except SolveError:
            continue
        except ValueError:  # re-evaluated, the bracket's ends have one sign: dΠ/dγ is at round-off level there
            flat.append((a[0], b[0], a[1], b[1]))
            continue
        g_best = min(cache, key=lambda g: abs(g - root))
        out = cache[g_best]
        iters += sum(c[3] for c in cache.values())
        x, lam, it, res = _newton(nlp, out[0], out[1], pv, maxiter=40)
        iters += it
        if res <= KKT_TOL and lo < x[i] < hi:
            candidates.append((x, lam, res))
            continue
        # Newton on the full system can run off where Π(γ) is nearly flat (a nearly neutral equilibrium):
        # the held solution at the root is then the equilibrium if it satisfies the full KKT system
        res_held = kkt_residual(nlp, out[0], out[1], pv)
        if res_held <= KKT_TOL:
            candidates.append((out[0], out[1], res_held))
    return candidates, iters, flat


def _why_none(nlp: NLP, name: str, samples: list) -> str:
    """Why a scan found no equilibrium: the sign of dΠ/dγ over the samples, and where Π decreases to."""
    ok = [smp for smp in samples if smp is not None]
    failed = len(samples) - len(ok)
    note = f"; {failed} of {len(samples)} fixed-{name} solves failed (refine the mesh?)" if failed else ""
    if not ok:
        return "every fixed-" + name + " solve failed" + note
    grads = np.array([smp[1] for smp in ok])
    phases = nlp.structure.phases
    owner = next(ph.name for ph in phases if ph.free == name)
    other = next((ph.name for ph in phases if ph.length == "remainder"), "the rest of the rod")
    if np.all(grads > 0):
        where = f"{name} → its lower bound, where the phase {owner} vanishes"
        sign = ">"
    elif np.all(grads < 0):
        where = f"{name} → its upper bound, where the phase {other} vanishes"
        sign = "<"
    else:
        return "dΠ/d" + name + " changes sign, but no bracket converged to an equilibrium" + note
    return (f"dΠ/d{name} {sign} 0 at all {len(ok)} sampled points (from {grads[0]:.4g} to {grads[-1]:.4g}), "
            f"so Π decreases monotonically toward {where}{note}")


def fixed_boundary_solve(nlp: NLP, values: dict, pv, fixed: dict[str, float], x0, polish: bool = False):
    """Minimize Π over θ with the free boundaries held at `fixed` (IPOPT from x0).

    Returns (x, λ, dΠ_red/dγ for the first fixed boundary, iterations), or None on failure.
    polish: Newton steps on the KKT system with the boundaries held, so that the reduced
    gradient (∂L/∂γ there) is accurate to round-off (for finite differences of Π(γ)).
    """
    lbx, ubx = nlp.bounds(values)
    x0 = np.array(x0, dtype=float)
    for name, val in fixed.items():
        j = nlp.free_index[name]
        lbx[j] = ubx[j] = x0[j] = val
    res = nlp.ipopt(x0=x0, p=pv, lbg=0.0, ubg=0.0, lbx=lbx, ubx=ubx)
    stats = nlp.ipopt.stats()
    if stats["return_status"] not in _IPOPT_OK:
        return None
    j = nlp.free_index[next(iter(fixed))]
    x, lam = np.array(res["x"]).ravel(), np.array(res["lam_g"]).ravel()
    grad = -float(res["lam_x"][j])
    if polish:
        held = [nlp.free_index[n] for n in fixed]
        keep = np.setdiff1d(np.arange(nlp.nx + nlp.ng), held)
        z = np.concatenate([x, lam])
        for _ in range(4):
            r, K = nlp.eval_kkt(z[: nlp.nx], z[nlp.nx :], pv)
            Kk = K[np.ix_(keep, keep)] if isinstance(K, np.ndarray) else K[keep][:, keep].tocsc()
            dz = _kkt_solve(Kk, -r[keep])
            if dz is None:
                return None
            z[keep] += dz
        r, _ = nlp.eval_kkt(z[: nlp.nx], z[nlp.nx :], pv)
        x, lam, grad = z[: nlp.nx], z[nlp.nx :], float(r[j])
    return x, lam, grad, int(stats["iter_count"])


def _held_newton(nlp: NLP, pv, fixed: dict[str, float], x: np.ndarray, lam: np.ndarray, maxiter: int = 12):
    """Newton on the KKT system with the free boundaries held; (x, λ, ∂L/∂γ, iterations) at a
    minimum of the fixed-γ problem (checked by the inertia of the held KKT matrix), else None.

    Dense systems (up to 400 rows) are factored by Bunch–Kaufman, which gives the step and the
    inertia at once; larger ones by a sparse LU, and the inertia at the end by the banded LDLᵀ of
    the θ block (ocp_elastica.inertia)."""
    held = [nlp.free_index[n] for n in fixed]
    for name, val in fixed.items():
        x[nlp.free_index[name]] = val
    keep = np.setdiff1d(np.arange(nlp.nx + nlp.ng), held)
    z = np.concatenate([x, lam])
    norm, fac, Kk = np.inf, None, None
    for it in range(1, maxiter + 1):
        r, K = nlp.eval_kkt(z[: nlp.nx], z[nlp.nx :], pv)
        rk = r[keep]
        new = float(np.max(np.abs(rk)))
        if not np.isfinite(new) or (it > 2 and new > 0.5 * norm and new > 1e-9):
            return None  # not converging quadratically from here: leave it to IPOPT
        dense = isinstance(K, np.ndarray)
        Kk = K[np.ix_(keep, keep)] if dense else K[keep][:, keep].tocsc()
        norm = new
        converged = norm <= 1e-11 * max(1.0, float(np.max(np.abs(r[: nlp.nx])))) or norm <= 1e-13
        if dense:
            fac = factor(Kk)
        if converged:
            break
        try:
            dz = solve_factored(fac, rk) if dense else scipy.sparse.linalg.splu(Kk).solve(rk)
        except (Singular, RuntimeError):
            return None
        if not np.all(np.isfinite(dz)):
            return None
        z[keep] -= dz
    else:
        return None
    try:
        if fac is not None and isinstance(Kk, np.ndarray):
            neg = negatives_factored(fac)
        else:  # the θ nodes come first in x and keep their indices in the held matrix
            neg = negatives(Kk, nlp.theta_index)
    except (Singular, RuntimeError):
        return None
    if neg != nlp.ng:
        return None  # a saddle of the fixed-γ problem: not the reduced energy's minimum
    return z[: nlp.nx], z[nlp.nx :], float(r[held[0]]), it


def _check_interior(nlp: NLP, values: dict, x: np.ndarray) -> None:
    lbx, ubx = nlp.bounds(values)
    for name, i in nlp.free_index.items():
        span = ubx[i] - lbx[i]
        if x[i] <= lbx[i] + 1e-7 * span or x[i] >= ubx[i] - 1e-7 * span:
            side = "lower" if x[i] <= lbx[i] + 1e-7 * span else "upper"
            what = {"lower": "the phase it bounds vanishes", "upper": "it reaches the end of the rod"}[side]
            raise NoEquilibrium(
                f"no equilibrium with the free boundary {name} inside the rod: {name} = {x[i]:.6g} hit its "
                f"{side} bound ({what}) for {_fmt_params(values)}"
            )


def _fmt_params(values: dict) -> str:
    items = (f"{k} = {v:.6g}" if isinstance(v, float) else f"{k} = {v}" for k, v in values.items() if v is not None)
    return ", ".join(items)


def _newton(nlp: NLP, x, lam, pv, tol: float = 1e-12, maxiter: int = 8):
    """Damped Newton on the KKT system r(x, λ) = 0; returns the last iterate.

    Stops at ‖r‖∞ ≤ tol, or at the round-off floor (a full step that no longer halves
    a residual already below 1e-9), or when no step along the Newton direction helps.
    """
    z = np.concatenate([x, lam])
    nx = nlp.nx
    r, K = nlp.eval_kkt(z[:nx], z[nx:], pv)
    norm = np.max(np.abs(r)) if r.size else 0.0
    it = 0
    while it < maxiter and norm > tol:
        dz = _kkt_solve(K, -r)
        if dz is None or not np.all(np.isfinite(dz)):
            break
        t, accepted = 1.0, None
        while t >= 1e-4:
            zt = z + t * dz
            rt, Kt = nlp.eval_kkt(zt[:nx], zt[nx:], pv)
            nt = np.max(np.abs(rt))
            if np.isfinite(nt) and nt < (1 - 1e-4 * t) * norm:
                accepted = (zt, rt, Kt, nt)
                break
            if norm < 1e-9:
                break  # round-off floor: no line search there
            t *= 0.5
        it += 1
        if accepted is None:
            break
        floor = norm < 1e-9 and accepted[3] > 0.5 * norm
        z, r, K, norm = accepted
        if floor:
            break
    return z[:nx], z[nx:], it, norm


def _kkt_solve(K, rhs: np.ndarray) -> np.ndarray | None:
    try:
        if isinstance(K, np.ndarray):
            return np.linalg.solve(K, rhs)
        return scipy.sparse.linalg.splu(K).solve(rhs)
    except (np.linalg.LinAlgError, RuntimeError, ValueError):
        return None


def kkt_residual(nlp: NLP, x, lam, pv) -> float:
    r, _ = nlp.eval_kkt(x, lam, pv)
    return float(np.max(np.abs(r))) if r.size else 0.0


def _certify(scene, values, nlp, x, lam, res, pv, status, method, iters, t0) -> Solution:
    if not np.all(np.isfinite(x)) or not res <= KKT_TOL:
        raise SolveError(
            f"{method} solve of {scene.name} did not reach an equilibrium: KKT residual {res:.3g} > {KKT_TOL:g} "
            f"after {iters} iterations ({status}) for {_fmt_params(values)}"
        )
    _check_interior(nlp, values, x)
    energy = float(nlp.eval_fg(x, pv)[0][0])
    return Solution(
        scene=scene.name,
        params=dict(values),
        nlp=nlp,
        x=x,
        lam=lam,
        energy=energy,
        kkt_residual=res,
        status=status,
        method=method,
        iterations=iters,
        solve_time=time.perf_counter() - t0,
    )


def _error_estimate(scene, values, nlp: NLP, sol: Solution) -> float:
    """Discretization error estimate of the free boundaries and end angles.

    Companion stationary solves on the coarsened mesh (every other breakpoint) and on its
    coarsening give the differences Δ1 (fine − coarse) and Δ2 (coarse − coarser) of the
    reported quantities. With the nodal order p = 2d − 1 of Radau collocation (observed, see
    tests/test_convergence.py), Richardson's Δ1/(2^p − 1) is the fine error in the asymptotic
    range. The estimate credits that order only when the observed ratio Δ2/Δ1 shows it (at least
    2^(p−2)), and then is Δ1/2^(p−2), about 4× Richardson's, so that it stays an upper bound.
    Otherwise, before the asymptotic range (an unresolved boundary layer), it is Δ1/(ρ − 1) with
    the observed ratio ρ (and Δ1 when ρ < 2). On two intervals, where there is no coarser mesh to
    check the ratio on, the order is credited unchecked. With Δ1 within 1e3 of the round-off level
    ε·n·scale, or on a single interval (the companion one degree lower), Δ1 itself is the estimate.
    Floored at the round-off level.
    """
    mesh = nlp.mesh
    pv = nlp.pvec(values)
    ell = sol.length
    scale = max(1.0, *(abs(v) for v in sol._ends), *(abs(v) for v in sol.free.values()))
    floor = np.finfo(float).eps * nlp.nx * scale
    if mesh.intervals > 1:
        coarse = mesh.coarsened()
    elif mesh.degree > 1:
        coarse = Mesh(mesh.breaks, mesh.degree - 1)
    else:
        return float("nan")
    q_fine = _quantities(nlp, sol.x, sol._ends, ell)
    cnlp = get_nlp(nlp.structure, coarse)
    xc = _companion_from(nlp, cnlp, sol.x, sol.lam, pv, sol.kkt_residual)
    if xc is None:
        return float("inf")
    q_coarse = _quantities(cnlp, xc, cnlp.eval_ends(xc, pv)[0], ell)
    d1 = float(np.max(np.abs(q_fine - q_coarse)))
    if mesh.intervals == 1 or d1 <= 1e3 * floor:
        return float(max(d1, floor))  # (with Δ1 at the round-off level there is no order to check)
    p = 2 * mesh.degree - 1
    ratio = mesh.intervals / coarse.intervals
    credit = ratio ** (p - 2)
    d2 = None
    if coarse.intervals > 1:
        c2 = get_nlp(nlp.structure, coarse.coarsened())
        x2 = _companion_from(cnlp, c2, xc, sol.lam, pv, sol.kkt_residual)
        if x2 is not None:
            d2 = float(np.max(np.abs(q_coarse - _quantities(c2, x2, c2.eval_ends(x2, pv)[0], ell))))
    if d2 is None:
        est = d1 / credit  # two intervals (or a failed coarser solve): the order cannot be checked
    else:
        rho = d2 / d1
        est = d1 / credit if rho >= credit else (d1 / (rho - 1) if rho >= 2 else d1)
    return float(max(est, floor))


def _roundoff_estimate(nlp: NLP, sol: Solution) -> tuple[float, dict[str, float]]:
    """The error the achieved KKT residual ‖r‖∞ leaves in the reported quantities through the free
    boundaries' rows: ‖r‖∞ |K⁻¹ e_γ| on the free boundaries (units of ℓ) and end angles, and per free
    boundary ‖r‖∞ |(K⁻¹)_γγ| = ‖r‖∞/|d²Π/dγ²|. Small for a well-conditioned equilibrium; large where
    Π is nearly flat in γ (a nearly neutral family of equilibria)."""
    if not nlp.free_index:
        return 0.0, {}
    pv = nlp.pvec(sol.params)
    _, K = nlp.eval_kkt(sol.x, sol.lam, pv)  # dense up to 400 rows, else sparse
    r = max(sol.kkt_residual, np.finfo(float).eps)
    rows = list(nlp.free_index.values())
    scale = [1 / sol.length] * len(rows)
    for ph, first in ((nlp.structure.phases[0], True), (nlp.structure.phases[-1], False)):
        if ph.kind == "free":
            sl = nlp.theta_slices[ph.name]
            rows.append(sl.start if first else sl.stop - 1)
            scale.append(1.0)
    E = np.zeros((K.shape[0], len(nlp.free_index)))
    for k, i in enumerate(nlp.free_index.values()):
        E[i, k] = 1.0
    try:
        Y = np.linalg.solve(K, E) if isinstance(K, np.ndarray) else scipy.sparse.linalg.splu(K.tocsc()).solve(E)
    except (RuntimeError, np.linalg.LinAlgError):  # singular: a neutral direction
        return float("inf"), {name: float("inf") for name in nlp.free_index}
    if not np.all(np.isfinite(Y)):
        return float("inf"), {name: float("inf") for name in nlp.free_index}
    worst = float(r * np.max(np.abs(Y[rows]) * np.array(scale)[:, None]))
    return worst, {name: float(r * abs(Y[i, k])) / sol.length for k, (name, i) in enumerate(nlp.free_index.items())}


def _quantities(nlp: NLP, x: np.ndarray, ends: np.ndarray, ell: float) -> np.ndarray:
    """The quantities the error estimate compares: free boundaries (units of ℓ) and end angles."""
    return np.concatenate([[x[i] / ell for i in nlp.free_index.values()], ends])


def _companion_from(nlp: NLP, cnlp: NLP, x, lam, pv, res0: float) -> np.ndarray | None:
    """The equilibrium on the mesh of `cnlp`, by Newton from (x, λ) on the mesh of `nlp`.

    When the residual r0 of the transferred point is small, one step leaves a residual O(r0²)
    far below the difference estimated; else iterate."""
    xc = _transfer_x(nlp, x, cnlp)
    lc = np.array(lam, dtype=float)
    r0, K0 = cnlp.eval_kkt(xc, lc, pv)
    n0 = np.max(np.abs(r0)) if r0.size else 0.0
    if n0 <= 10 * res0 + 1e-13:
        return xc  # an equilibrium of the coarse mesh to round-off (e.g. a straight state)
    if n0 < 1e-6:
        dz = _kkt_solve(K0, -r0)
        return None if dz is None else xc + dz[: cnlp.nx]
    xc, lc, _, res = _newton(cnlp, xc, lc, pv, maxiter=20)
    return xc if res <= 1e-7 else None
