"""A long warm sequence's re-solves: the default path before and after its background compile (solvers/ccode.py).

One process: the certified warm re-solve (peel 4.9.3 at N = 1, d = 8, f1 moved by 1e-3 plus k·1e-14 in call k:
new values every call; the arm scale at N = 2, d = 8, p2 moved likewise) run until the fused Function's C code
is adopted (steady.settle: the count, the compile's seconds, whether the per-machine cache held it), then
--rounds interleaved rounds of --calls consecutive re-solves per variant: the default (C code adopted), the
virtual machine (steady.on_vm: the first fused.COMPILE_AFTER re-solves of an NLP, or OCP_ELASTICA_COMPILE=never),
compiled=True; medians (min–max) of the per-call time [µs]. Also checks that the default's answers equal the
virtual machine's bit for bit at the same points.

    OPENBLAS_NUM_THREADS=1 python benchmarks/warm_steady.py [--rounds 21] [--calls 200]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from bench_common import stats
from steady import describe, on_vm, settle

import ocp_elastica as oe

CASES = {
    "peel": ({"f1": -3.0, "f2": -1.0, "w": 6.0, "m0": -3.0}, "f1", (1, 8)),
    "armscale": ({"p1": 20.0, "p2": 40.0, "alpha_deg": 60.0, "sleeve": 0.3644}, "p2", (2, 8)),
}


def case(name: str, rounds: int, calls: int) -> str:
    p, key, (n, d) = CASES[name]
    kw = dict(intervals=n, degree=d, error_tol=None)
    start = oe.solve(name, p, **kw)
    count = iter(range(10**9))

    def point() -> dict:
        return dict(p, **{key: p[key] + 1e-3 + next(count) * 1e-14})

    def run(**extra):
        return lambda: oe.solve(name, point(), method="stationary", start=start, **kw, **extra)

    default = run()
    info = settle([default, run(estimate_error=False)], start.nlp)
    variants = {"default (C code adopted)": default, "virtual machine": on_vm(start.nlp, default),
                "compiled=True": run(compiled=True)}
    for fn in variants.values():
        for _ in range(20):
            fn()
    times: dict[str, list[float]] = {k: [] for k in variants}
    for _ in range(rounds):
        for k, fn in variants.items():
            t0 = time.perf_counter()
            for _ in range(calls):
                fn()
            times[k].append((time.perf_counter() - t0) / calls)
    q = dict(p, **{key: p[key] + 2e-3})
    a = oe.solve(name, q, method="stationary", start=start, **kw)
    b = on_vm(start.nlp, lambda: oe.solve(name, q, method="stationary", start=start, **kw))()
    same = np.array_equal(a.x, b.x) and np.array_equal(a.lam, b.lam) and a.error_estimate == b.error_estimate
    lines = [f"{name} (N = {n}, d = {d}): {describe(info)}; default = virtual machine bit for bit: {same}", "",
             "| variant | per re-solve [µs] | virtual machine / it |", "|---|---|---|"]
    st = {k: stats(v) for k, v in times.items()}
    vm = st["virtual machine"]["median"]
    for k, v in st.items():
        lines.append(f"| {k} | {v['median'] * 1e6:.1f} ({v['min'] * 1e6:.1f}–{v['max'] * 1e6:.1f}) | "
                     f"{vm / v['median']:.2f} |")
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--rounds", type=int, default=21)
    ap.add_argument("--calls", type=int, default=200, help="consecutive re-solves per variant and round")
    ap.add_argument("--case", choices=sorted(CASES), action="append")
    args = ap.parse_args()
    for name in args.case or sorted(CASES, reverse=True):
        print(case(name, args.rounds, args.calls))


if __name__ == "__main__":
    main()
