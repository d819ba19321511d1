"""The Python part of a certified warm re-solve: the call's time less its fused kernel call's (issue 11, part 3).

    OPENBLAS_NUM_THREADS=1 python benchmarks/warm_python.py peel [--against /path/to/other/checkout] [--calls 3000]
        [--repeat]

Each call is `oe.solve(scene, params', method="stationary", start=prev, intervals=N, degree=8, error_tol=None)` on
peel 4.9.3 (N = 1) or the arm scale (N = 2), params' with f1 (p2) moved by 1e-3 + k·1e-14 (new values every call:
nothing is found by value from an earlier call), or by 1e-3 exactly (--repeat: the same values every call). The
fused Function's call (solvers/fused.py `function(k, estimate)(x0, λ0, p)`, the Buffered call: the kernel) is timed
in place, in the call; the Python part is the call's time less the kernel's. With --against, a second source tree
is loaded in the same process (both packages imported under other names, as benchmarks/warm_overhead.py does) and
the two are called in turn, call by call: an interleaved A/B. Prints the medians and 10th percentiles over the
calls (after 2300 warm-up calls each: kernels built, the SX expansions, the CSE'd Function, a background compile).
"""

from __future__ import annotations

import argparse
import importlib
import sys
import tempfile
import time
from pathlib import Path

from warm_overhead import _quantile, ab_rounds

CASES = {"peel": ({"f1": -3.0, "f2": -1.0, "w": 6.0, "m0": -3.0}, "f1", 1),
         "armscale": ({"p1": 20.0, "p2": 40.0, "alpha_deg": 60.0, "sleeve": 0.3644}, "p2", 2)}
WARM = 2300  # warm-up calls per tree (past fused.CSE_AFTER)


class _Timed:
    """A fused Function with its calls timed into `acc` (its slices and kept read by attempt)."""

    def __init__(self, fn, acc: list):
        self.fn, self.acc, self.slices, self.kept = fn, acc, fn.slices, fn.kept

    def __call__(self, *args):
        t0 = time.perf_counter()
        out = self.fn(*args)
        self.acc[0] += time.perf_counter() - t0
        return out

    def __getattr__(self, name):
        return getattr(self.fn, name)


def _caller(tree: Path, alias: str, where: Path, name: str, repeat: bool):
    """A function making one warm re-solve with the package of `tree` and returning (its time, its kernel's) [s]."""
    (where / alias).symlink_to(tree / "ocp_elastica", target_is_directory=True)
    oe = importlib.import_module(alias)
    fused = importlib.import_module(alias + ".solvers.fused")
    acc, timed, real = [0.0], {}, fused.function

    def function(k, estimate):
        fn = real(k, estimate)
        hit = timed.get(id(fn))
        if hit is None or hit.fn is not fn:
            hit = timed[id(fn)] = _Timed(fn, acc)
        return hit

    fused.function = function
    params, key, intervals = CASES[name]
    kw = {"intervals": intervals, "degree": 8, "error_tol": None}
    start = oe.solve(name, params, **kw)
    count = [0]

    def call() -> tuple[float, float]:
        count[0] += 1
        q = dict(params)
        q[key] = params[key] + 1e-3 + (0.0 if repeat else count[0] * 1e-14)
        acc[0] = 0.0
        t0 = time.perf_counter()
        oe.solve(name, q, method="stationary", start=start, **kw)
        return time.perf_counter() - t0, acc[0]

    return call


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scene", choices=sorted(CASES))
    ap.add_argument("--against", type=Path, help="another source tree, called in turn (interleaved A/B)")
    ap.add_argument("--calls", type=int, default=3000)
    ap.add_argument("--repeat", action="store_true", help="the same parameter values every call")
    args = ap.parse_args()
    here = Path(__file__).resolve().parent.parent
    trees = {"this": here} | ({"against": args.against.resolve()} if args.against else {})
    with tempfile.TemporaryDirectory() as tmp:
        sys.path.insert(0, tmp)
        calls = {tag: _caller(tree, f"oe_py_{tag}", Path(tmp), args.scene, args.repeat) for tag, tree in trees.items()}
        rows = ab_rounds(calls, WARM, args.calls)
    med = {}
    for tag, got in rows.items():
        total, kern, py = ([1e6 * v for v in col] for col in ([t for t, _ in got], [k for _, k in got],
                                                               [t - k for t, k in got]))
        med[tag] = (_quantile(total, 0.5), _quantile(py, 0.5))
        print(f"{args.scene} {'repeat' if args.repeat else 'new'} {tag:8s}: call p50 {_quantile(total, 0.5):6.1f} "
              f"p10 {_quantile(total, 0.1):6.1f} us, kernel p50 {_quantile(kern, 0.5):6.1f} us, Python p50 "
              f"{_quantile(py, 0.5):6.1f} p10 {_quantile(py, 0.1):6.1f} us  ({trees[tag]})")
    if "against" in med:
        (t1, p1), (t0, p0) = med["this"], med["against"]
        print(f"{args.scene}: Python this/against {p1 / p0:.3f}, call this/against {t1 / t0:.3f}")


if __name__ == "__main__":
    main()
