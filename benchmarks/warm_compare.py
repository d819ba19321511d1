"""The certified warm re-solve against solve_bvp and against another checkout of the toolkit, in one process.

Used by peel_work_precision.py and armscale_work_precision.py (--base CHECKOUT): after the headline, the
warm re-solve at the headline's certified mesh is timed once more, interleaved round by round with
solve_bvp warm at the headline's tolerance, in variants of this checkout and, where a base checkout is given,
its own warm re-solve (the same calls, imported from that checkout under another package name, so that both
run in one process on the same load). The variants: the default warm path in the steady state of a long warm
sequence (its fused Function compiled to C in the background and adopted: steady.settle), the same re-solve
on CasADi's virtual machine (the first fused.COMPILE_AFTER re-solves of an NLP, or OCP_ELASTICA_COMPILE=never:
steady.on_vm), `compiled=True`, and without the estimate. Each contender runs IN_A_ROW consecutive calls per
round (at the same point; solve_bvp from the same previous solution), timed per call, solve_bvp first and the
variants in an order rotated by one each round (`rotated`): the calls right after solve_bvp's pay for the
caches it flushed (~15-30 µs per call over a block of 10 on these 40-200 µs re-solves, whichever variant it
is), which in a fixed order would rank the variants by their position. Medians
(min–max) of the rounds; ratios are solve_bvp's median over each median.
"""

from __future__ import annotations

import importlib
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from bench_common import IN_A_ROW, ms, stats
from steady import on_vm, settle


def load_base(checkout: str) -> Any:
    """The package `ocp_elastica` of another checkout (a directory holding ocp_elastica/ and problems/),
    imported as `ocp_elastica_base` (its imports are relative; its scene catalogue is found through the real
    path of the package)."""
    src = Path(checkout).resolve() / "ocp_elastica"
    if not (src / "__init__.py").is_file():
        raise SystemExit(f"--base: no ocp_elastica package in {checkout}")
    root = Path(tempfile.mkdtemp(prefix="ocp_base_"))
    (root / "ocp_elastica_base").symlink_to(src, target_is_directory=True)
    sys.path.insert(0, str(root))
    return importlib.import_module("ocp_elastica_base")


def solve_of(package: Any, scene: str) -> Callable[..., Any]:
    """(params, mesh, start, estimate, **kw) -> Solution of `package` (this checkout's or the base's), as the
    work-precision scripts call it: error_tol None, the factorization memo cleared before every solve."""
    clear = importlib.import_module(f"{package.__name__}.solvers.linalg").clear_memo

    def run(p: dict, mesh: tuple, start, estimate: bool, **kw) -> Any:
        clear()
        kw.update(intervals=mesh[0], degree=mesh[1], error_tol=None, estimate_error=estimate)
        if start is None:
            return package.solve(scene, p, **kw)
        return package.solve(scene, p, method="stationary", start=start, **kw)

    return run


def compare(scene: str, oe: Any, base: Any | None, p: dict, p_next: dict, mesh: tuple,
            bvp_warm: Callable[[], Any], rounds: int) -> dict[str, Any]:
    """Interleaved rounds of the warm variants of `scene` from its solution at p to p_next on `mesh`
    (intervals, degree). Returns {"times": stats per name, "ratios": solve_bvp's median / each median}."""
    solve_of_scene = lambda package: solve_of(package, scene)  # noqa: E731
    here = solve_of_scene(oe)
    s0 = here(p, mesh, None, True)
    here(p_next, mesh, s0, True, compiled=True)  # (compiles the kernels before timing, or loads them)
    warm = [lambda: here(p_next, mesh, s0, True), lambda: here(p_next, mesh, s0, False)]
    settle(warm, s0.nlp)  # (the default path's steady state: its background compile adopted)
    fns = {
        "solve_bvp warm": bvp_warm,
        "toolkit warm": warm[0],
        "toolkit warm, virtual machine": on_vm(s0.nlp, warm[0]),
        "toolkit warm, compiled": lambda: here(p_next, mesh, s0, True, compiled=True),
        "toolkit warm, no estimate": lambda: here(p_next, mesh, s0, False),
        "toolkit warm, compiled, no estimate": lambda: here(p_next, mesh, s0, False, compiled=True),
    }
    if base is not None:
        there = solve_of_scene(base)
        b0 = there(p, mesh, None, True)
        fns["base warm"] = lambda: there(p_next, mesh, b0, True)
        fns["base warm, no estimate"] = lambda: there(p_next, mesh, b0, False)
    st = rotated({k: (lambda f=f: [f() for _ in range(IN_A_ROW)]) for k, f in fns.items()}, rounds)
    st = {k: {q: v / IN_A_ROW if q != "n" else v for q, v in d.items()} for k, d in st.items()}  # (per call)
    bvp = st["solve_bvp warm"]["median"]
    ratios = {k: bvp / v["median"] for k, v in st.items() if k != "solve_bvp warm"}
    return {"rounds": rounds, "in_a_row": IN_A_ROW, "times": st, "ratios": ratios}


def rotated(fns: dict[str, Callable[[], Any]], rounds: int) -> dict[str, dict[str, float]]:
    """bench_common.interleaved with the first contender (solve_bvp) first in every round and the others in an
    order rotated by one each round: every variant follows solve_bvp equally often (the call right after it
    pays for the caches it flushed), so that the variants' medians compare their work, not their positions."""
    names = list(fns)
    head, rest = names[0], names[1:]
    for fn in fns.values():
        fn()
    times: dict[str, list[float]] = {k: [] for k in names}
    for i in range(rounds):
        j = i % len(rest) if rest else 0
        for k in [head, *rest[j:], *rest[:j]]:
            t0 = time.perf_counter()
            fns[k]()
            times[k].append(time.perf_counter() - t0)
    return {k: stats(v) for k, v in times.items()}


def table(c: dict[str, Any], base: str | None) -> str:
    """The comparison as a markdown table."""
    lines = ["", f"Warm re-solve variants, {c['rounds']} interleaved rounds with solve_bvp warm, "
             f"{c.get('in_a_row', 1)} consecutive calls per contender and round (solve_bvp first, the variants in "
             "an order rotated each round), per call: medians (min–max) "
             f"[ms]{f'; base = {base}' if base else ''}:", "", "| | time | solve_bvp / it |", "|---|---|---|"]
    for k, v in c["times"].items():
        ratio = f"{c['ratios'][k]:.2f}" if k in c["ratios"] else ""
        lines.append(f"| {k} | {ms(v)} | {ratio} |")
    return "\n".join(lines) + "\n"
