"""Batched sweeps (issue 11 part 4): the peel 30 × 30 grid (4.9.3 branch) at error ≤ 1e-10.

Contenders, each solving the whole grid once per round, rounds interleaved (medians with min–max):

* `solve_batch` (ocp_elastica.solve_batch): the grid's lines as lanes, batched Newton across them, the
  batched certificate (KKT residual, error estimate with its companion meshes, round-off part), with
  CasADi's virtual machine ("batch") and with the compiled C code ("batch, compiled"; compiled once
  before timing, the compile time reported apart);
* the sweep through the batch path (`sweep(..., stability=False)`, records as the CSV has them);
* the point-by-point sweep (`sweep(..., batch=False, stability=False)`: warm stationary solves along
  each line);
* scipy's solve_bvp point by point, warm-started along each line from its solution at the previous
  point, at the largest tolerance of a scan whose errors over the whole grid reach the target.

The toolkit's mesh is the coarsest (fewest unknowns) whose own error estimate certifies 1e-10 at every
point of the grid, chosen before timing. Accuracy, point by point: the batch against single solves (cold,
same mesh) and every contender against the quadrature (4.201)₁ + (4.203). Points/s per core: one process,
BLAS on one thread. Run: `python benchmarks/sweeps.py [--rounds 7] [--run 1]`; `--breakdown`: the CPU
time of the compiled batch and of its per-point validation alone (mesh 2 × 8); `--base CHECKOUT`: also
another checkout's `solve_batch` (e.g. main's, imported as a second package, benchmarks/warm_compare.py),
interleaved with this one's, and the CPU-time ratio base/this of each round (medians with min–max).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path
from typing import Any

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
from bench_common import BVP_TOLS, stats  # noqa: E402
from peel_work_precision import bvp_solve, error  # noqa: E402
from steady import batch_on_vm  # noqa: E402

import ocp_elastica as oe  # noqa: E402
from ocp_elastica.sweep import parse_axis, sweep  # noqa: E402
from ocp_elastica.validation import references as ref  # noqa: E402

BASE = {"f2": -1.0, "w": 6.0}
AXES = ("m0=-4:-3:30", "f1=-5:-3:30")
MESHES = ((2, 6), (4, 4), (1, 8), (2, 8), (4, 6), (8, 4))  # candidates, tried in order of unknowns
TARGET = 1e-10
HERE = Path(__file__).resolve().parent


def grid() -> tuple[list, list[list[dict]]]:
    axes = [parse_axis(a) for a in AXES]
    lines = [[{"m0": m, "f1": f} for f in axes[1].values] for m in axes[0].values]
    return axes, lines


def certified_mesh(lines) -> tuple[oe.Mesh, list]:
    """The coarsest candidate mesh on which every point is certified to TARGET by its own estimate."""
    tried = []
    for n, d in sorted(MESHES, key=lambda nd: (nd[0] * (nd[1] + 1), nd[1])):
        mesh = oe.Mesh.uniform(n, d)
        res = oe.solve_batch("peel", lines, BASE, mesh=mesh, error_tol=TARGET)
        worst = max((s.error_estimate for s in res.solutions if s is not None), default=np.inf)
        tried.append({"intervals": n, "degree": d, "failed": res.failed, "worst_estimate": worst})
        if res.failed == 0:
            return mesh, tried
    raise SystemExit(f"no candidate mesh certifies {TARGET:g} on the whole grid: {tried}")


def bvp_line(line: list[dict], tol: float) -> list:
    out, prev = [], None
    for p in line:
        prev = bvp_solve(dict(BASE, **p), tol, prev)
        out.append(prev)
    return out


def bvp_grid(lines, tol: float) -> list:
    return [r for line in lines for r in bvp_line(line, tol)]


def best_bvp_tol(lines, refs) -> tuple[float, float]:
    """The largest tolerance whose warm-along-the-lines solve_bvp reaches TARGET at every point (its worst error)."""
    for tol in [t for t in BVP_TOLS if t <= 1e-5]:
        try:
            res = bvp_grid(lines, tol)
        except RuntimeError:
            continue
        worst = max(error(r.p[0], r.y[0, 0], rr) for r, rr in zip(res, refs))
        if worst <= TARGET:
            return tol, worst
    raise SystemExit("solve_bvp reaches the target at no tolerance of the scan")


def accuracy(res, lines, mesh, refs) -> dict:
    """The batch point by point: against single cold solves (θ nodes, γ, θ0, energy) and the quadrature."""
    flat = [p for line in lines for p in line]
    d_single = d_ref = 0.0
    for k, p in enumerate(flat):
        sol = res.solutions[k]
        one = oe.solve("peel", dict(BASE, **p), mesh=mesh, vary=("m0", "f1"), error_tol=TARGET)
        d_single = max(d_single, float(np.max(np.abs(sol.x - one.x))), abs(sol.energy - one.energy))
        d_ref = max(d_ref, error(sol.free["gamma"], sol.theta0, refs[k]))
    est = [s.error_estimate for s in res.solutions]
    return {"vs_single": d_single, "vs_quadrature": d_ref, "estimate_max": max(est)}


def interleaved(fns: dict, rounds: int) -> dict[str, dict[str, Any]]:
    """Each contender once per round, in turn (one warm-up round first): stats of the wall time and of the
    process CPU time (time.process_time: what the process itself used, the per-core cost on a shared machine),
    and the CPU time of every round ('cpu_rounds')."""
    for fn in fns.values():
        fn()
    wall: dict[str, list[float]] = {k: [] for k in fns}
    cpu: dict[str, list[float]] = {k: [] for k in fns}
    for _ in range(rounds):
        for k, fn in fns.items():
            t0, c0 = time.perf_counter(), time.process_time()
            fn()
            wall[k].append(time.perf_counter() - t0)
            cpu[k].append(time.process_time() - c0)
    return {k: {"wall": stats(wall[k]), "cpu": stats(cpu[k]), "cpu_rounds": cpu[k]} for k in fns}


def breakdown(lines, mesh: oe.Mesh, rounds: int) -> None:
    """CPU time (medians) of the compiled batch over the grid and of its per-point validation alone
    (scene.params and check_admissible, as the single solve validates every point)."""
    from ocp_elastica.solvers.batch import _validated

    sc = oe.load("peel")
    flat = [dict(BASE, **p) for line in lines for p in line]
    oe.solve_batch(sc, lines, BASE, mesh=mesh, error_tol=TARGET, compiled=True)
    st = interleaved({"solve_batch, compiled": lambda: oe.solve_batch(sc, lines, BASE, mesh=mesh, error_tol=TARGET,
                                                                      compiled=True),
                      "validation alone": lambda: _validated(sc, flat)}, rounds)
    for k, v in st.items():
        print(f"{k:24s} CPU {_ms(v['cpu'])} ms, {1e6 * v['cpu']['median'] / len(flat):.1f} µs/point")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--run", default="1")
    ap.add_argument("--breakdown", action="store_true", help="only: CPU of the batch and of its validation")
    ap.add_argument("--base", help="another checkout (e.g. main's): its solve_batch interleaved with this one's")
    args = ap.parse_args()
    axes, lines = grid()
    if args.breakdown:
        return breakdown(lines, oe.Mesh.uniform(2, 8), args.rounds)
    flat = [p for line in lines for p in line]
    refs = [ref.peel_quadrature(p["f1"], BASE["f2"], BASE["w"], p["m0"]) for p in flat]
    mesh, tried = certified_mesh(lines)
    t0 = time.perf_counter()
    oe.solve_batch("peel", lines, BASE, mesh=mesh, error_tol=TARGET, compiled=True)
    compile_s = time.perf_counter() - t0
    tol, bvp_worst = best_bvp_tol(lines, refs)
    res = oe.solve_batch("peel", lines, BASE, mesh=mesh, error_tol=TARGET, compiled=True)
    acc = accuracy(res, lines, mesh, refs)
    n, d = mesh.intervals, mesh.degree
    default = lambda: oe.solve_batch("peel", lines, BASE, mesh=mesh, error_tol=TARGET)  # noqa: E731
    steady = settle_batch(default)
    fns = {
        "solve_batch": default,
        "solve_batch, virtual machine": batch_on_vm(default),
        "solve_batch, compiled": lambda: oe.solve_batch("peel", lines, BASE, mesh=mesh, error_tol=TARGET,
                                                        compiled=True),
        "sweep (batch path)": lambda: sweep("peel", axes, BASE, intervals=n, degree=d, stability=False, workers=1),
        "sweep, point by point": lambda: sweep("peel", axes, BASE, intervals=n, degree=d, stability=False,
                                               workers=1, batch=False),
        f"solve_bvp warm along lines (tol {tol:g})": lambda: bvp_grid(lines, tol),
    }
    if args.base:
        fns.update(base_contenders(args.base, lines, n, d))
    st = interleaved(fns, args.rounds)
    summary = {"grid": AXES, "base": BASE, "points": len(flat), "mesh": {"intervals": n, "degree": d},
               "meshes_tried": tried, "compile_s": compile_s, "steady": steady, "bvp_tol": tol,
               "bvp_worst_error": bvp_worst,
               "accuracy": acc, "fallbacks": res.fallbacks, "batched": res.batched, "rounds": args.rounds,
               "times": st, "machine": platform.platform(), "load": os.getloadavg(),
               "base_ratios": base_ratios(st) if args.base else {}, "base_checkout": args.base}
    write(summary, args.run)


def settle_batch(default) -> dict[str, Any]:
    """Run the default solve_batch until its mapped Functions' background compiles (solvers/ccode.py, from
    batch.COMPILE_AFTER points of a structure) are asked for and done: the steady state of a process that
    sweeps more than once. Returns the grids run and the compiles (ccode.finished entries)."""
    from ocp_elastica.solvers import ccode

    seen, grids = len(ccode.finished()), 0
    while grids < 8:
        res = default()
        grids += 1
        table = res.solutions[-1].nlp.__dict__.get("_batch_functions", {})
        if all((w, "job") in table for w in ("kkt", "extras")):
            break
    ccode.wait(900)
    default()  # (adopted here)
    return {"grids": grids + 1, "compiles": ccode.finished()[seen:]}


def base_contenders(checkout: str, lines, n: int, d: int) -> dict:
    """The other checkout's solve_batch (VM and compiled) on the same grid and mesh, its C code compiled first."""
    from warm_compare import load_base

    pk = load_base(checkout)
    mesh = pk.Mesh.uniform(n, d)
    out = {"base: solve_batch": lambda: pk.solve_batch("peel", lines, BASE, mesh=mesh, error_tol=TARGET),
           "base: solve_batch, compiled": lambda: pk.solve_batch("peel", lines, BASE, mesh=mesh, error_tol=TARGET,
                                                                 compiled=True)}
    out["base: solve_batch, compiled"]()
    return out


def base_ratios(st: dict) -> dict[str, dict[str, float]]:
    """CPU time base / this checkout, round by round (the rounds interleaved): stats per solve_batch mode."""
    out = {}
    for mode in ("solve_batch", "solve_batch, compiled"):
        r = np.array(st[f"base: {mode}"]["cpu_rounds"]) / np.array(st[mode]["cpu_rounds"])
        out[mode] = stats(list(r))
    return out


def write(s: dict, run: str) -> None:
    out = HERE / "results"
    out.mkdir(exist_ok=True)
    (out / f"sweeps_run{run}.json").write_text(json.dumps(s, indent=1, default=float))
    pts = s["points"]
    bvp = next(v for k, v in s["times"].items() if k.startswith("solve_bvp"))
    lines = [
        f"# Sweeps: peel {s['grid'][0]} × {s['grid'][1]} ({pts} points), f2 = -1, w = 6, error ≤ {TARGET:g}",
        "",
        f"Indicative (a shared machine, load average {s['load'][0]:.1f}): medians (min–max) of {s['rounds']} "
        "interleaved rounds, one process, BLAS on one thread. Command: `python benchmarks/sweeps.py`.",
        "",
        f"Mesh {s['mesh']['intervals']} intervals of degree {s['mesh']['degree']} (the coarsest whose estimate "
        f"certifies {TARGET:g} at every point; tried: {s['meshes_tried']}). Compiled code (`compiled=True`): "
        f"{s['compile_s']:.2f} s once (first call, C compiler), then cached. `solve_batch` (the default) in its "
        f"steady state: after {s['steady']['grids']} grids, its background compiles "
        + (", ".join(f"{c['name']} {c['seconds']:.2f} s{' (cache)' if c['cached'] else ''}"
                     for c in s["steady"]["compiles"]) or "none (OCP_ELASTICA_COMPILE=never or no compiler)")
        + " adopted; `virtual machine`: the same calls with its mapped Functions kept on CasADi's virtual machine "
        "(its first COMPILE_AFTER points of a structure, or OCP_ELASTICA_COMPILE=never).",
        "",
        "| contender | grid, wall [ms] | grid, CPU [ms] | points/s (wall) | points/s/core (CPU) | vs solve_bvp (CPU) |",
        "|---|---|---|---|---|---|",
    ]
    for k, v in s["times"].items():
        w, c = v["wall"], v["cpu"]
        lines.append(f"| {k} | {_ms(w)} | {_ms(c)} | {pts / w['median']:.0f} | {pts / c['median']:.0f} | "
                     f"{bvp['cpu']['median'] / c['median']:.1f}× |")
    a = s["accuracy"]
    lines += ["", "Accuracy, point by point: the batch against single cold solves max |Δx|, |ΔΠ| = "
              f"{a['vs_single']:.1e}; relative error of γ, θ(0) against the quadrature ≤ {a['vs_quadrature']:.1e} "
              f"(its largest estimate {a['estimate_max']:.1e}); solve_bvp at tol {s['bvp_tol']:g} ≤ "
              f"{s['bvp_worst_error']:.1e}. Points the batch certified: {s['batched']}, fallbacks to the single "
              f"solve: {s['fallbacks']}."]
    for mode, r in s.get("base_ratios", {}).items():
        lines.append(f"\n{mode}: CPU time of the base checkout ({s['base_checkout']}) / this one, round by round: "
                     f"{r['median']:.2f} ({r['min']:.2f}–{r['max']:.2f}).")
    (HERE / "results" / f"sweeps_run{run}.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


def _ms(v: dict) -> str:
    return f"{v['median'] * 1e3:.1f} ({v['min'] * 1e3:.1f}–{v['max'] * 1e3:.1f})"


if __name__ == "__main__":
    main()
