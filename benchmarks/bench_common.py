"""Helpers the benchmarks share: best-of-n timing and a solve_bvp call with a warm start."""

from __future__ import annotations

import math
import time

from scipy.integrate import solve_bvp


def best_time(fn, repeat: int) -> tuple[float, object]:
    """The shortest wall time of `repeat` calls of fn, and fn's last result."""
    best, out = math.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def run_bvp(fun, bc, guess, tol: float, start=None):
    """solve_bvp from `guess` = (t, y, p), or warm from a previous result; RuntimeError if it fails."""
    t, y, q = (start.x, start.y, start.p) if start is not None else guess
    res = solve_bvp(fun, bc, t, y, p=q, tol=tol, max_nodes=200000)
    if res.status != 0:
        raise RuntimeError(res.message)
    return res


def bvp_rows(solve, p: dict, p_next: dict, tols, repeat: int, error) -> list[dict]:
    """solve_bvp at each tolerance: cold (`solve(p, tol)`) and warm (`solve(p_next, tol, previous)`);
    error(result, warm) is the error against the reference of p (warm: of p_next)."""
    rows = []
    for tol in tols:
        try:
            t_cold, res = best_time(lambda tol=tol: solve(p, tol), repeat)
            t_warm, res2 = best_time(lambda tol=tol, res=res: solve(p_next, tol, res), repeat)
        except RuntimeError as exc:
            rows.append({"method": "solve_bvp", "tol": tol, "failed": str(exc)[:80]})
            continue
        rows.append({"method": "solve_bvp", "tol": tol, "nodes": len(res.x), "error": error(res, False),
                     "error_warm": error(res2, True), "t_cold": t_cold, "t_warm": t_warm})
    return rows
