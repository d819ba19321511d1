"""The per-call overhead of a certified warm re-solve outside warm_solve's numerics (issue 11, part 3).

    OPENBLAS_NUM_THREADS=1 python benchmarks/warm_overhead.py peel [--against /work/main] [--calls 3000]

Each call is `oe.solve(scene, params', method="stationary", start=prev, error_tol=None, estimate_error=True)` on
peel 4.9.3 (N = 1, d = 8) or the arm scale (N = 2, d = 8), with new parameter values every call (f1, or p2, nudged
by k·1e-14: nothing is found by value from an earlier call). The numerics are timed inside the call: warm._route
(the fused or the lean route) where the tree has it, less the interior check it makes (ipopt._check_interior,
counted as overhead), else warm.newton, _kkt_ratio, discretization, roundoff and warm_solve's own Kernel.extras
(each counted once where nested); the overhead is the call's time less theirs (it includes the timers' own calls,
~0.3 µs each). With --against, a second source tree is loaded in the same process (both packages imported under
other names) and the two are called in turn, call by call: an interleaved A/B. Prints the 10th percentile (a call
that was not preempted, on a loaded machine) and the median over the calls, and the ratios of the two trees.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import tempfile
import time
from pathlib import Path

CASES = {"peel": ({"f1": -3.0, "f2": -1.0, "w": 6.0, "m0": -3.0}, "f1", (1, 8)),
         "armscale": ({"p1": 20.0, "p2": 40.0, "alpha_deg": 60.0, "sleeve": 0.3644}, "p2", (2, 8))}
NUMERICS = ("newton", "_kkt_ratio", "discretization", "roundoff")


def _package(tree: Path, alias: str, where: Path) -> str:
    """Import the package of a source tree under another name (a link in `where`): its modules import each other
    relatively, so two trees live side by side."""
    (where / alias).symlink_to(tree / "ocp_elastica", target_is_directory=True)
    return alias


def _caller(pkg: str, name: str):
    """A function making one warm re-solve of `pkg` and returning (its time, the time of its numerics) [s]."""
    oe = importlib.import_module(pkg)
    warm = importlib.import_module(pkg + ".solvers.warm")
    clear_memo = importlib.import_module(pkg + ".solvers.linalg").clear_memo
    acc, depth = [0.0], [0]

    def timed(fn):
        def wrapper(*args, **kwargs):
            if depth[0]:
                return fn(*args, **kwargs)
            depth[0] += 1
            t0 = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                acc[0] += time.perf_counter() - t0
                depth[0] -= 1
        return wrapper

    if hasattr(warm, "_route"):
        warm._route = timed(warm._route)
        for mod in (warm, sys.modules.get(pkg + ".solvers.fused") or importlib.import_module(pkg + ".solvers.fused")):
            mod._check_interior = _untimed(mod._check_interior, acc)
    else:
        for fname in NUMERICS:
            setattr(warm, fname, timed(getattr(warm, fname)))
        warm.Kernel.extras = timed(warm.Kernel.extras)
    params, key, (intervals, degree) = CASES[name]
    kw = {"intervals": intervals, "degree": degree, "error_tol": None, "estimate_error": True}
    start = oe.solve(name, params, **kw)
    count = [0]

    def call() -> tuple[float, float]:
        count[0] += 1
        q = dict(params)
        q[key] = params[key] + 1e-3 + count[0] * 1e-14
        clear_memo()
        acc[0] = 0.0
        t0 = time.perf_counter()
        oe.solve(name, q, method="stationary", start=start, **kw)
        return time.perf_counter() - t0, acc[0]

    return call


def _untimed(fn, acc: list):
    """fn with its time taken off the numerics' (a check inside the timed route that is overhead)."""
    def wrapper(*args, **kwargs):
        t0 = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            acc[0] -= time.perf_counter() - t0
    return wrapper


def ab_rounds(calls: dict, warm: int, count: int) -> dict[str, list]:
    """`warm` untimed calls of each tree's caller in turn, then `count` rounds, each caller once per round in
    turn: {tag: [the caller's result per round]}."""
    for _ in range(warm):
        for call in calls.values():
            call()
    rows: dict[str, list] = {tag: [] for tag in calls}
    for _ in range(count):
        for tag, call in calls.items():
            rows[tag].append(call())
    return rows


def _quantile(xs: list[float], q: float) -> float:
    xs = sorted(xs)
    return xs[int(q * (len(xs) - 1))]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scene", choices=sorted(CASES))
    ap.add_argument("--against", type=Path, help="another source tree, called in turn (interleaved A/B)")
    ap.add_argument("--calls", type=int, default=3000)
    args = ap.parse_args()
    here = Path(__file__).resolve().parent.parent
    trees = {"this": here} | ({"against": args.against.resolve()} if args.against else {})
    with tempfile.TemporaryDirectory() as tmp:
        sys.path.insert(0, tmp)
        calls = {tag: _caller(_package(tree, f"oe_{tag}", Path(tmp)), args.scene) for tag, tree in trees.items()}
        rows = ab_rounds(calls, 300, args.calls)  # (warm: kernels built, evaluations expanded, warm.EXPAND_AFTER)
    out = {}
    for tag, got in rows.items():
        total = [t * 1e6 for t, _ in got]
        over = [(t - n) * 1e6 for t, n in got]
        out[tag] = {q: (_quantile(total, q), _quantile(over, q)) for q in (0.1, 0.5)}
        for q, (t, o) in out[tag].items():
            print(f"{args.scene} {tag:8s} p{int(100 * q):02d}: call {t:7.1f} us, overhead {o:6.1f} us  ({trees[tag]})")
    if "against" in out:
        for q in (0.1, 0.5):
            (t1, o1), (t0, o0) = out["this"][q], out["against"][q]
            print(f"{args.scene} p{int(100 * q):02d}: overhead this/against {o1 / o0:.3f}, "
                  f"call this/against {t1 / t0:.3f}")


if __name__ == "__main__":
    main()
