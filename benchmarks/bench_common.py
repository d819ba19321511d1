"""What the benchmarks share: interleaved timing with medians (min–max), the certified mesh choice,
the solve_bvp tolerance scan, and the work-precision table and plot.

Honest comparison (issue 11): every time is the median of rounds interleaved in one process (so a
busy machine slows all contenders alike); the toolkit runs at one mesh fixed before timing, the
coarsest whose own error estimate certifies the target; solve_bvp runs at the tolerance of its scan
that reaches the target (the largest such tolerance of a scan 1e-3 … 1e-12 in steps 1, 3, with the
error measured against the independent reference), cold from its guess and warm from its solution
at the previous parameter.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy.integrate import solve_bvp

BVP_TOLS = (1e-3, 3e-4, 1e-4, 3e-5, 1e-5, 3e-6, 1e-6, 3e-7, 1e-7, 3e-8, 1e-8, 3e-9, 1e-9, 3e-10, 1e-10, 3e-11,
            1e-11, 3e-12, 1e-12)


def stats(times: list[float]) -> dict[str, float]:
    a = np.asarray(times, dtype=float)
    return {"median": float(np.median(a)), "min": float(a.min()), "max": float(a.max()), "n": int(a.size)}


def ms(s: dict[str, float]) -> str:
    """'median (min–max)' in ms."""
    return f"{s['median'] * 1e3:.3g} ({s['min'] * 1e3:.3g}–{s['max'] * 1e3:.3g})"


IN_A_ROW = 10  # consecutive warm re-solves per round of the headline's sequence rows (a sweep's, a continuation's)


def interleaved(fns: dict[str, Callable[[], Any]], rounds: int) -> dict[str, dict[str, float]]:
    """Each function once per round, in turn, `rounds` rounds (one warm-up round first): stats per name."""
    for fn in fns.values():
        fn()
    times: dict[str, list[float]] = {k: [] for k in fns}
    for _ in range(rounds):
        for k, fn in fns.items():
            t0 = time.perf_counter()
            fn()
            times[k].append(time.perf_counter() - t0)
    return {k: stats(v) for k, v in times.items()}


def run_bvp(fun, bc, guess, tol: float, start=None):
    """solve_bvp from `guess` = (t, y, p), or warm from a previous result; RuntimeError if it fails."""
    t, y, q = (start.x, start.y, start.p) if start is not None else guess
    res = solve_bvp(fun, bc, t, y, p=q, tol=tol, max_nodes=200000)
    if res.status != 0:
        raise RuntimeError(res.message)
    return res


@dataclass
class Problem:
    """A benchmark problem: the toolkit's solve and solve_bvp's on it, and their errors against a reference.

    toolkit(p, mesh, start, estimate) -> Solution; tk_error(sol, ref) -> float;
    bvp(p, tol, start) -> solve_bvp result; bvp_error(res, ref) -> float."""

    name: str
    p: dict
    p_next: dict
    ref: dict
    ref_next: dict
    toolkit: Callable
    tk_error: Callable
    bvp: Callable
    bvp_error: Callable
    target: float = 1e-10
    nudge: Callable | None = None  # (params, k) -> params a hair off p_next (new values each round), or None


def toolkit_rows(pb: Problem, meshes, rounds: int) -> list[dict]:
    """Per mesh (intervals, degree): error, estimate, cold / warm / warm-without-estimate medians."""
    from ocp_elastica.solvers import clear_cache

    rows = []
    for n, d in meshes:
        mesh = (n, d)
        try:
            clear_cache()
            t0 = time.perf_counter()
            sol = pb.toolkit(pb.p, mesh, None, True)
            t_first = time.perf_counter() - t0
            nxt = pb.toolkit(pb.p_next, mesh, sol, True)
            st = interleaved({"cold": lambda m=mesh: pb.toolkit(pb.p, m, None, True),
                              "warm": lambda m=mesh, s=sol: pb.toolkit(pb.p_next, m, s, True),
                              "warm_ne": lambda m=mesh, s=sol: pb.toolkit(pb.p_next, m, s, False)}, rounds)
        except Exception as exc:  # noqa: BLE001 - a failed configuration is a row of the table
            rows.append({"method": f"toolkit d={d}", "N": n, "degree": d, "failed": str(exc)[:80]})
            continue
        rows.append({"method": f"toolkit d={d}", "N": n, "degree": d, "unknowns": sol.nlp.nx,
                     "error": pb.tk_error(sol, pb.ref), "estimate": sol.error_estimate,
                     "error_warm": pb.tk_error(nxt, pb.ref_next), "estimate_warm": nxt.error_estimate,
                     "t_first_inproc": t_first, **{f"t_{k}": v for k, v in st.items()}})
    return rows


def bvp_rows(pb: Problem, rounds: int, tols=BVP_TOLS) -> list[dict]:
    """solve_bvp at each tolerance: errors cold and warm (from its solution at p), and median times."""
    rows = []
    for tol in tols:
        try:
            res = pb.bvp(pb.p, tol, None)
            res2 = pb.bvp(pb.p_next, tol, res)
            st = interleaved({"cold": lambda t=tol: pb.bvp(pb.p, t, None),
                              "warm": lambda t=tol, r=res: pb.bvp(pb.p_next, t, r)}, rounds)
        except RuntimeError as exc:
            rows.append({"method": "solve_bvp", "tol": tol, "failed": str(exc)[:80]})
            continue
        rows.append({"method": "solve_bvp", "tol": tol, "nodes": len(res.x), "nodes_warm": len(res2.x),
                     "error": pb.bvp_error(res, pb.ref), "error_warm": pb.bvp_error(res2, pb.ref_next),
                     **{f"t_{k}": v for k, v in st.items()}})
    return rows


def certified_mesh(rows: list[dict], target: float) -> dict | None:
    """The coarsest mesh (fewest unknowns, then lowest degree) whose own estimates, cold and warm,
    certify the target."""
    ok = [r for r in rows if "estimate" in r and r["estimate"] <= target and r["estimate_warm"] <= target]
    return min(ok, key=lambda r: (r["unknowns"], r["degree"])) if ok else None


def best_bvp(rows: list[dict], target: float, key: str) -> dict | None:
    """The solve_bvp row at the largest tolerance whose error (`key`: 'error' cold, 'error_warm' warm)
    reaches the target: the cheapest tolerance a user who knows the error would pick (chosen from the
    errors, not from timings, which a busy machine makes noisy)."""
    ok = [r for r in rows if r["method"] == "solve_bvp" and key in r and r[key] <= target]
    return max(ok, key=lambda r: r["tol"]) if ok else None


def headline(pb: Problem, mesh: dict, bvp_cold: dict, bvp_warm: dict, rounds: int) -> dict[str, Any]:
    """The certified toolkit mesh against solve_bvp at its best tolerances, interleaved `rounds` rounds."""
    from steady import describe, on_vm, settle

    m = (mesh["N"], mesh["degree"])
    sol = pb.toolkit(pb.p, m, None, True)
    res = pb.bvp(pb.p, bvp_warm["tol"], None)
    count = iter(range(1, 10**9))
    warm = [lambda: pb.toolkit(pb.p_next, m, sol, True), lambda: pb.toolkit(pb.p_next, m, sol, False)]
    info = settle(warm, sol.nlp)  # (a long sequence's later re-solves: the background compile adopted)
    fns = {
        "toolkit cold": lambda: pb.toolkit(pb.p, m, None, True),
        "solve_bvp cold": lambda: pb.bvp(pb.p, bvp_cold["tol"], None),
        "toolkit warm": warm[0],
        "toolkit warm, no estimate": warm[1],
        "toolkit warm, virtual machine": on_vm(sol.nlp, warm[0]),
        "solve_bvp warm": lambda: pb.bvp(pb.p_next, bvp_warm["tol"], res),
    }
    if pb.nudge is not None:  # parameter values never seen before in every round: no lookup is remembered
        fns["toolkit warm, new values"] = lambda: pb.toolkit(pb.nudge(pb.p_next, next(count)), m, sol, True)
    new = fns.get("toolkit warm, new values", warm[0])
    fns[f"toolkit warm, {IN_A_ROW} in a row"] = lambda: [new() for _ in range(IN_A_ROW)]
    fns[f"solve_bvp warm, {IN_A_ROW} in a row"] = lambda: [fns["solve_bvp warm"]() for _ in range(IN_A_ROW)]
    st = interleaved(fns, rounds)
    for k in st:
        if k.endswith(" in a row"):  # (per re-solve)
            st[k] = {q: v / IN_A_ROW if q != "n" else v for q, v in st[k].items()}
    med = {k: v["median"] for k, v in st.items()}
    out = {"rounds": rounds, "mesh": {"intervals": m[0], "degree": m[1], "unknowns": mesh["unknowns"]},
           "bvp_tol_cold": bvp_cold["tol"], "bvp_tol_warm": bvp_warm["tol"], "times": st,
           "steady": describe(info), "compiles": info["compiles"],
           "ratio_cold": med["solve_bvp cold"] / med["toolkit cold"],
           "ratio_warm": med["solve_bvp warm"] / med["toolkit warm"],
           "ratio_warm_vm": med["solve_bvp warm"] / med["toolkit warm, virtual machine"],
           "ratio_warm_no_estimate": med["solve_bvp warm"] / med["toolkit warm, no estimate"],
           "ratio_warm_in_a_row": (med[f"solve_bvp warm, {IN_A_ROW} in a row"]
                                   / med[f"toolkit warm, {IN_A_ROW} in a row"])}
    if "toolkit warm, new values" in med:
        out["ratio_warm_new_values"] = med["solve_bvp warm"] / med["toolkit warm, new values"]
    return out


def quick_rows(pb: Problem, meshes, rounds: int, tols=BVP_TOLS) -> list[dict]:
    """The rows the headline needs, found with early stops: meshes by increasing unknowns (then degree) up to the
    first whose estimates certify the target, solve_bvp tolerances from the largest down to the first that
    reaches it cold and warm (the same choice as the full tables make: certified_mesh, best_bvp)."""
    rows: list[dict] = []
    for mesh in meshes:
        rows += toolkit_rows(pb, [mesh], rounds)
        if certified_mesh(rows, pb.target) is not None:
            break
    for tol in tols:
        rows += bvp_rows(pb, rounds, (tol,))
        if best_bvp(rows, pb.target, "error") and best_bvp(rows, pb.target, "error_warm"):
            break
    return rows


def table(rows: list[dict], s: dict) -> str:
    """The work-precision table (medians, min–max) and the headline comparison."""
    from ocp_elastica.solvers.fused import COMPILE_AFTER

    lines = ["| method | N / tol | unknowns / nodes | error | estimate | cold [ms] | warm [ms] "
             "| warm, no estimate [ms] |", "|---|---|---|---|---|---|---|---|"]
    for x in rows:
        if "failed" in x:
            lines.append(f"| {x['method']} | {x.get('N', x.get('tol'))} | failed: {x['failed']} | | | | | |")
        elif x["method"] == "solve_bvp":
            lines.append(f"| solve_bvp | tol {x['tol']:.0e} | {x['nodes']} | {x['error']:.1e} (warm "
                         f"{x['error_warm']:.1e}) | | {ms(x['t_cold'])} | {ms(x['t_warm'])} | |")
        else:
            lines.append(f"| {x['method']} | N {x['N']} | {x['unknowns']} | {x['error']:.1e} | {x['estimate']:.1e} | "
                         f"{ms(x['t_cold'])} | {ms(x['t_warm'])} | {ms(x['t_warm_ne'])} |")
    h = s.get("headline")
    lines.append("")
    if h is None:
        lines.append(f"no certified mesh or no solve_bvp tolerance reaches {s['target_error']:g}")
        return "\n".join(lines) + "\n"
    m, t = h["mesh"], h["times"]
    lines += [
        f"At error ≤ {s['target_error']:g}, {h['rounds']} interleaved rounds (the warm re-solves: "
        f"{h['steady']}), medians (min–max) [ms]; toolkit at the "
        f"coarsest mesh its own estimate certifies (N = {m['intervals']}, d = {m['degree']}, {m['unknowns']} "
        f"unknowns), solve_bvp at its largest tolerance reaching the target (cold {h['bvp_tol_cold']:g}, "
        f"warm {h['bvp_tol_warm']:g}):", "",
        "| | toolkit | solve_bvp | solve_bvp / toolkit |", "|---|---|---|---|",
        f"| cold | {ms(t['toolkit cold'])} | {ms(t['solve_bvp cold'])} | {h['ratio_cold']:.2f} |",
        f"| warm (estimate included) | {ms(t['toolkit warm'])} | {ms(t['solve_bvp warm'])} | {h['ratio_warm']:.2f} |",
        f"| warm, on the virtual machine (the first {COMPILE_AFTER} re-solves of an NLP) | "
        f"{ms(t['toolkit warm, virtual machine'])} | | {h['ratio_warm_vm']:.2f} |",
        f"| warm, no estimate | {ms(t['toolkit warm, no estimate'])} | | {h['ratio_warm_no_estimate']:.2f} |",
    ]
    if "ratio_warm_new_values" in h:
        lines.append(f"| warm, new parameter values every round | {ms(t['toolkit warm, new values'])} | | "
                     f"{h['ratio_warm_new_values']:.2f} |")
    if "ratio_warm_in_a_row" in h:
        lines.append(f"| warm, {IN_A_ROW} re-solves in a row per round (new values each), per re-solve | "
                     f"{ms(t[f'toolkit warm, {IN_A_ROW} in a row'])} | "
                     f"{ms(t[f'solve_bvp warm, {IN_A_ROW} in a row'])} | "
                     f"{h['ratio_warm_in_a_row']:.2f} |")
    for k in ("fresh_process_toolkit", "fresh_process_bvp"):
        if k in s:
            f = s[k]
            lines.append(f"- first solve in a fresh process, {k.split('_')[-1]}: {ms(f['first_solve'])} "
                         f"(import {ms(f['import'])})")
    return "\n".join(lines) + "\n"


def plot(rows: list[dict], s: dict, path: Path, title: str) -> None:
    """Error against median wall time (min–max bars), cold and warm, toolkit per degree and solve_bvp."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), sharey=True)
    degrees = sorted({x["degree"] for x in rows if "degree" in x})
    for ax, key, err_key, name in ((axes[0], "t_cold", "error", "cold solve (NLP built)"),
                                   (axes[1], "t_warm", "error_warm", "warm re-solve (estimate included)")):
        groups = [(f"ocp-elastica d={d}", "o-", [x for x in rows if x.get("degree") == d and "error" in x])
                  for d in degrees] + [("scipy solve_bvp", "ks--", [x for x in rows if x["method"] == "solve_bvp"
                                                                    and "error" in x])]
        for label, style, pts in groups:
            if not pts:
                continue
            t = np.array([x[key]["median"] for x in pts]) * 1e3
            lo = t - np.array([x[key]["min"] for x in pts]) * 1e3
            hi = np.array([x[key]["max"] for x in pts]) * 1e3 - t
            e = np.maximum([x[err_key] for x in pts], 1e-17)
            ax.errorbar(t, e, xerr=[lo, hi], fmt=style, ms=4, capsize=2, lw=1, label=label)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.axhline(s["target_error"], color="r", lw=0.8, ls=":", label=f"target {s['target_error']:g}")
        h = s.get("headline")
        if h is not None:
            tk = h["times"]["toolkit cold" if key == "t_cold" else "toolkit warm"]["median"] * 1e3
            ax.axvline(tk, color="g", lw=0.8, ls=":", label="certified mesh (headline median)")
        ax.set_xlabel("wall time [ms], median (min–max)")
        ax.set_title(name)
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("error against the reference")
    axes[1].legend(fontsize=7, loc="upper right")
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
