"""The default warm path in its steady state, and on the virtual machine, for the benchmarks.

A long warm sequence of one NLP has its fused Function (solvers/fused.py) compiled to C in the background from
the fused.COMPILE_AFTER-th re-solve on (solvers/ccode.py; the same bits) and adopted once the compiler is done.
`settle` runs the re-solves a sequence would run until then and waits for the compile, so that a benchmark
times what a sweep's later re-solves see; it keeps a twin of each fused Function on the virtual machine (before
the compile replaced it), which `on_vm` puts back for one call: the same re-solve as with
OCP_ELASTICA_COMPILE=never (or as the first COMPILE_AFTER re-solves of an NLP), timed in the same rounds.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any


def _table(nlp) -> dict:
    from ocp_elastica.solvers import warm

    k = warm.kernel(nlp)
    return {} if k is None else k.__dict__.setdefault("_fused", {})


def settle(calls: list[Callable[[], Any]], nlp, timeout: float = 900.0) -> dict[str, Any]:
    """Run the `calls` (warm re-solves on nlp) in turn until every fused Function of nlp's kernel has asked
    for its C code, keeping the virtual-machine twins; wait for the compiles, adopt them. Returns {"calls",
    "compiles": ccode.finished() entries of these compiles, "seconds": the wall time}."""
    from ocp_elastica.nlp import Buffered
    from ocp_elastica.solvers import ccode, fused

    t0, n = time.perf_counter(), 0
    twins = nlp.__dict__.setdefault("_bench_twins", {})  # (kept on the NLP for on_vm, across settles)
    seen = len(ccode.finished())
    while n < 10 * fused.COMPILE_AFTER + 100:
        for call in calls:
            call()
            n += 1
        for key, b in _table(nlp).items():
            if key not in twins and b.fn.class_name() != "External":
                twin = Buffered(b.fn)
                twin.slices, twin.kept, twin.asked = b.slices, b.kept, True
                twins[key] = twin
        table = _table(nlp)
        if table and all(b.asked for b in table.values()) and n > fused.COMPILE_AFTER:
            break
    ccode.wait(timeout)
    for call in calls:
        call()  # (adopted on this call)
    return {"calls": n, "compiles": ccode.finished()[seen:], "seconds": time.perf_counter() - t0}


def on_vm(nlp, call: Callable[[], Any]) -> Callable[[], Any]:
    """`call` with nlp's fused Functions swapped for their virtual-machine twins (kept by `settle`) for the
    duration of the call."""
    twins = nlp.__dict__.get("_bench_twins", {})

    def run() -> Any:
        table = _table(nlp)
        kept = {key: table[key] for key in twins if key in table}
        table.update(twins)
        try:
            return call()
        finally:
            table.update(kept)

    return run


def describe(info: dict[str, Any]) -> str:
    """One line: how the steady state was reached."""
    parts = [f"{c['name']} {'from the cache' if c['cached'] else 'compiled'} in {c['seconds']:.2f} s"
             + ("" if c["ok"] else " (failed: the virtual machine)") for c in info["compiles"]]
    return (f"steady state after {info['calls']} warm re-solves and {info['seconds']:.2f} s: "
            + ("; ".join(parts) if parts else "no background compile (OCP_ELASTICA_COMPILE=never or no compiler)"))


def batch_on_vm(call: Callable[[], Any]) -> Callable[[], Any]:
    """`call` (a solve_batch) with every cached NLP's mapped Functions (solvers/batch.py) swapped for ones kept on
    the virtual machine for the duration of the call: solve_batch as with OCP_ELASTICA_COMPILE=never (or its
    first batch.COMPILE_AFTER points of a structure). The NLPs must exist already (run the default first)."""
    from ocp_elastica.solvers import cache

    def run() -> Any:
        nlps = [e.value for e in list(cache._CACHE._data.values())]
        saved = []
        for nlp in nlps:
            vm = nlp.__dict__.setdefault("_bench_vm_batch", {(w, "job"): None for w in ("kkt", "r", "extras")})
            saved.append((nlp, nlp.__dict__.get("_batch_functions")))
            nlp.__dict__["_batch_functions"] = vm  # (a job key present: no background compile asked)
        try:
            return call()
        finally:
            for nlp, table in saved:
                if table is None:
                    nlp.__dict__.pop("_batch_functions", None)
                else:
                    nlp.__dict__["_batch_functions"] = table

    return run
