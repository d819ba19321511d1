"""Start-up cost: `import ocp_elastica` and a whole `ocp-elastica solve peel --json` process against a
script that imports scipy and runs solve_bvp once on the same peel problem; and the first solve in a fresh
process with the imports excluded (`oe.solve("peel")`, build included, against that solve_bvp call).

Each measurement is a fresh process, the kinds interleaved, --rounds rounds; medians (min–max).
--pythonpath points at the checkout to measure (default: this one), to compare two versions.
Bytecode: the checkout's package is byte-compiled first (`compileall`, into its __pycache__), as an install
does (pip compiles at install; scipy's and numpy's bytecode is installed too): an environment with
PYTHONDONTWRITEBYTECODE (this machine's) would otherwise compile every module of ours in every process,
~100 ms that no installed copy pays. --no-bytecode measures a copy of the package without bytecode instead.
--phases adds the per-phase breakdown of the first solve (one more child process, wrappers around the
solver's stages; the stages nest: the companion NLP's build is inside the estimate).
Writes benchmarks/out/startup[_TAG].{md,json}.

    python benchmarks/startup.py [--rounds 11] [--pythonpath DIR] [--tag TAG] [--no-bytecode] [--phases]
"""

from __future__ import annotations

import argparse
import compileall
import json
import os
import re
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench_common import ms, stats

OUT = Path(__file__).resolve().parent / "out"
HERE = str(Path(__file__).resolve().parent)
CLI = "import sys; from ocp_elastica.cli import main; sys.argv = ['ocp-elastica'] + sys.argv[1:]; sys.exit(main())"
BVP = """
import numpy as np
from scipy.integrate import solve_bvp
f1, f2, w, m0 = 0.0, 4.0, 2.0, 0.0  # the peel scene's defaults, as `ocp-elastica solve peel`
fun = lambda t, y, q: np.vstack([q[0] * y[1], q[0] * (f2 * np.cos(y[0]) - f1 * np.sin(y[0]))])
bc = lambda ya, yb, q: np.array([ya[1] + m0, yb[0], 0.5 * yb[1] ** 2 - (w + f1)])
t = np.linspace(0, 1, 11)
res = solve_bvp(fun, bc, t, np.vstack([np.zeros_like(t), np.ones_like(t)]), p=[0.5], tol=1e-6)
assert res.status == 0, res.message
"""  # self-contained: imports scipy (and numpy) only


FIRST_OE = """
import time
import scipy.integrate  # the solve_bvp script's imports, excluded from both (our solve needs none of it)
import ocp_elastica as oe
t0, c0 = time.perf_counter(), time.process_time()
oe.solve("peel")
print(time.perf_counter() - t0, time.process_time() - c0)
"""
FIRST_BVP = "import time\n" + BVP.replace(
    "assert res.status", "print(time.perf_counter() - t0, time.process_time() - c0)\nassert res.status").replace(
    "from scipy.integrate import solve_bvp",
    "from scipy.integrate import solve_bvp\nt0, c0 = time.perf_counter(), time.process_time()")
FIRST_KINDS = ("first solve, fresh process, imports excluded: oe.solve('peel')",
               "first solve, fresh process, imports excluded: solve_bvp")
PHASES = """
import functools, json, time
import scipy.integrate  # (as FIRST_OE)
import ocp_elastica as oe
from ocp_elastica.solvers import cache, certificate, driver
from ocp_elastica import nlp as nlpmod
T = {}
def wrap(owner, name, label):
    f = getattr(owner, name, None)
    if f is None:
        return
    @functools.wraps(f)
    def g(*a, **k):
        t = time.perf_counter()
        try:
            return f(*a, **k)
        finally:
            T[label] = T.get(label, 0.0) + time.perf_counter() - t
    setattr(owner, name, g)
wrap(driver, "load_scene", "scene file: read, parse, validate")
wrap(driver, "_resolve_plain", "parameters: validate, configure the structure")
wrap(cache, "_build", "NLP builds (the solve's mesh and the companion's)")
wrap(nlpmod.NLP, "_ipopt_structured", "nlpsol construction (IPOPT plugin load on first use included)")
wrap(driver, "_ipopt", "minimization (IPOPT, construction included)")
wrap(driver, "_scan", "reduced-energy scan")
wrap(driver, "_concave_at_start", "concavity of Π(γ) at the start (one held Newton; KKT Function build included)")
wrap(driver, "estimates", "error estimate (companion NLP build included)")
t0 = time.perf_counter()
oe.solve("peel")
T["total"] = time.perf_counter() - t0
print(json.dumps(T))
"""
NEUTRAL = tempfile.gettempdir()  # the children's working directory, not a checkout: python -c puts it first


def run(args: list[str], env: dict) -> tuple[float, float]:
    """Wall time and CPU time (user + system, less sensitive to a busy machine) of a child process."""
    r0, t0 = resource.getrusage(resource.RUSAGE_CHILDREN), time.perf_counter()
    subprocess.run([sys.executable, *args], env=env, check=True, capture_output=True, cwd=NEUTRAL)
    t1, r1 = time.perf_counter(), resource.getrusage(resource.RUSAGE_CHILDREN)
    return t1 - t0, (r1.ru_utime + r1.ru_stime) - (r0.ru_utime + r0.ru_stime)


def first_solve(code: str, env: dict) -> tuple[float, float]:
    """The in-process wall and CPU (process) times [s] the child prints (its last line)."""
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True, cwd=NEUTRAL)
    wall, cpu = out.stdout.strip().splitlines()[-1].split()
    return float(wall), float(cpu)


def import_time(env: dict) -> float:
    """The cumulative import time of ocp_elastica that `python -X importtime` reports [s]."""
    out = subprocess.run([sys.executable, "-X", "importtime", "-c", "import ocp_elastica"], env=env,
                         capture_output=True, text=True, check=True, cwd=NEUTRAL).stderr
    m = re.search(r"\|\s*(\d+) \| ocp_elastica\s*$", out, re.M)
    return int(m.group(1)) * 1e-6


IMPORTTIME = "import ocp_elastica (-X importtime, cumulative)"
HEAVY = ("scipy.optimize", "scipy.integrate", "matplotlib", "scipy.special")


CLI_RUN = ("import contextlib, io; from ocp_elastica.cli import main\n"
           "with contextlib.redirect_stdout(io.StringIO()): main(['solve', 'peel', '--json'])")


def loaded(env: dict, run: str = "import ocp_elastica") -> list[str]:
    """The modules of HEAVY in sys.modules after `run` in a fresh process."""
    code = f"import sys\n{run}\nprint(' '.join(m for m in {HEAVY!r} if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True, cwd=NEUTRAL)
    return out.stdout.split()


def checkout(path: str, bytecode: bool) -> str:
    """The directory to put on PYTHONPATH: the checkout with its package byte-compiled, or (bytecode False) a
    temporary copy of the package without bytecode."""
    if bytecode:
        compileall.compile_dir(str(Path(path) / "ocp_elastica"), quiet=1)
        return path
    tmp = Path(tempfile.mkdtemp(prefix="startup_nobytecode_"))
    shutil.copytree(Path(path) / "ocp_elastica", tmp / "ocp_elastica",
                    ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    for extra in ("problems",):  # the catalogue's scene files, if the package reads them from the checkout
        if (Path(path) / extra).is_dir():
            shutil.copytree(Path(path) / extra, tmp / extra)
    return str(tmp)


def phases(env: dict, rounds: int) -> list[str]:
    """The per-phase breakdown of the first solve: medians over `rounds` fresh processes [ms]."""
    runs = []
    for _ in range(rounds):
        out = subprocess.run([sys.executable, "-c", PHASES], env=env, capture_output=True, text=True, check=True,
                             cwd=NEUTRAL)
        runs.append(json.loads(out.stdout.strip().splitlines()[-1]))
    lines = ["", f"first solve oe.solve('peel') by phase ({rounds} fresh processes, medians [ms]; phases nest):", "",
             "| phase | time [ms] |", "|---|---|"]
    for k in runs[0]:
        lines.append(f"| {k} | {ms(stats([r.get(k, 0.0) for r in runs]))} |")
    return lines


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--rounds", type=int, default=11)
    ap.add_argument("--pythonpath", default=str(Path(HERE).parent))
    ap.add_argument("--tag", default="")
    ap.add_argument("--no-bytecode", action="store_true", help="measure a copy of the package without bytecode")
    ap.add_argument("--phases", action="store_true", help="add the per-phase breakdown of the first solve")
    ap.add_argument("--baseline", default=None,
                    help="another checkout (e.g. an export of the branch point): its CLI solve and first solve are "
                         "measured in the same interleaved rounds, rows marked [baseline]")
    args = ap.parse_args()
    path = checkout(args.pythonpath, not args.no_bytecode)
    env = dict(os.environ, PYTHONPATH=path)
    kinds = {
        IMPORTTIME: lambda: import_time(env),
        "python -c 'import ocp_elastica'": lambda: run(["-c", "import ocp_elastica"], env),
        "ocp-elastica solve peel --json": lambda: run(["-c", CLI, "solve", "peel", "--json"], env),
        "python: import scipy, solve_bvp once": lambda: run(["-c", BVP], env),
        FIRST_KINDS[0]: lambda: first_solve(FIRST_OE, env),
        FIRST_KINDS[1]: lambda: first_solve(FIRST_BVP, env),
    }
    if args.baseline:
        benv = dict(os.environ, PYTHONPATH=checkout(args.baseline, not args.no_bytecode))
        kinds["ocp-elastica solve peel --json [baseline]"] = lambda: run(["-c", CLI, "solve", "peel", "--json"], benv)
        kinds[FIRST_KINDS[0] + " [baseline]"] = lambda: first_solve(FIRST_OE, benv)
    times: dict[str, list[float]] = {k: [] for k in kinds}
    single = (IMPORTTIME,)  # one number per run (no CPU time)
    cpu: dict[str, list[float]] = {k: [] for k in kinds if k not in single}
    for _ in range(args.rounds):
        for k, fn in kinds.items():
            out = fn()
            if k in single:
                times[k].append(out)
            else:
                times[k].append(out[0])
                cpu[k].append(out[1])
    res = {k: stats(v) for k, v in times.items()}
    res_cpu = {k: stats(v) for k, v in cpu.items()}
    cli, bvp = res["ocp-elastica solve peel --json"], res["python: import scipy, solve_bvp once"]
    ccli, cbvp = res_cpu["ocp-elastica solve peel --json"], res_cpu["python: import scipy, solve_bvp once"]
    mode = "without bytecode (a copy of the package)" if args.no_bytecode else "byte-compiled first, as installed"
    lines = [f"checkout: {args.pythonpath} ({mode}); {args.rounds} interleaved rounds, fresh processes; medians "
             f"(min–max); OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS', 'unset')}; load average "
             f"{os.getloadavg()[0]:.1f} at the end", "",
             "| measurement | wall time [ms] | CPU time [ms] |", "|---|---|---|"]
    lines += [f"| {k} | {ms(v)} | {ms(res_cpu[k]) if k in res_cpu else ''} |" for k, v in res.items()]
    lines += ["", f"whole process, ocp-elastica solve peel --json / (import scipy + solve_bvp once): wall "
                  f"{cli['median'] / bvp['median']:.2f} (medians), {cli['min'] / bvp['min']:.2f} (minima); CPU "
                  f"{ccli['median'] / cbvp['median']:.2f} (medians), {ccli['min'] / cbvp['min']:.2f} (minima)",
              f"first solve in a fresh process (imports excluded), oe.solve('peel') / solve_bvp: wall "
              f"{res[FIRST_KINDS[0]]['median'] / res[FIRST_KINDS[1]]['median']:.2f} (medians), "
              f"{res[FIRST_KINDS[0]]['min'] / res[FIRST_KINDS[1]]['min']:.2f} (minima); CPU "
              f"{res_cpu[FIRST_KINDS[0]]['median'] / res_cpu[FIRST_KINDS[1]]['median']:.2f} (medians), "
              f"{res_cpu[FIRST_KINDS[0]]['min'] / res_cpu[FIRST_KINDS[1]]['min']:.2f} (minima)",
              f"modules `import ocp_elastica` loads among {HEAVY}: {loaded(env)}",
              f"modules `ocp-elastica solve peel --json` loads among {HEAVY}: {loaded(env, CLI_RUN)}"]
    if args.baseline:
        b, bf = res["ocp-elastica solve peel --json [baseline]"], res[FIRST_KINDS[0] + " [baseline]"]
        cbf = res_cpu[FIRST_KINDS[0] + " [baseline]"]
        lines.append(f"baseline {args.baseline}: its whole process / (import scipy + solve_bvp once): wall "
                     f"{b['median'] / bvp['median']:.2f} (medians); its first solve / solve_bvp: wall "
                     f"{bf['median'] / res[FIRST_KINDS[1]]['median']:.2f} (medians), "
                     f"{bf['min'] / res[FIRST_KINDS[1]]['min']:.2f} (minima); CPU "
                     f"{cbf['median'] / res_cpu[FIRST_KINDS[1]]['median']:.2f} (medians), "
                     f"{cbf['min'] / res_cpu[FIRST_KINDS[1]]['min']:.2f} (minima)")
    if args.phases:
        lines += phases(env, args.rounds)
    md = "\n".join(lines) + "\n"
    OUT.mkdir(exist_ok=True)
    suffix = f"_{args.tag}" if args.tag else ""
    (OUT / f"startup{suffix}.json").write_text(json.dumps({"pythonpath": args.pythonpath, "wall": res, "cpu": res_cpu},
                                                           indent=1))
    (OUT / f"startup{suffix}.md").write_text(md)
    print(md)


if __name__ == "__main__":
    main()
