"""Robustness of the background C compile (solvers/ccode.py) as a user meets it: threads re-solving while the C
code is adopted, a fork while the symbolic lock is held, a damaged cache entry, a compiler that hangs, a cache
that cannot be written, no home directory. Every check of the compile is bitwise against the virtual machine's
results; every physics check against the peel quadrature (4.203).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import threading
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

import ocp_elastica as oe
from ocp_elastica.nlp import SYMBOLIC, Buffered
from ocp_elastica.solvers import ccode, fused, warm
from ocp_elastica.validation.references import peel_quadrature

HAS_CC = shutil.which(os.environ.get("CC", "cc")) is not None
PEEL = {"f1": -3.0, "f2": -1.0, "w": 6.0, "m0": -3.0}
ROOT = Path(__file__).resolve().parents[2]


def _same(a, b) -> bool:
    return np.array_equal(a.x, b.x) and np.array_equal(a.lam, b.lam) and a.error_estimate == b.error_estimate


def _kernel_fn(degree: int):
    sol = oe.solve("peel", PEEL, intervals=1, degree=degree, error_tol=None)
    return sol, fused.build(warm.kernel(sol.nlp), fused.STEPS, fused.STEPS, True).fn


def _outputs(fn, sol) -> np.ndarray:
    return np.asarray(fn(sol.x, sol.lam, sol.nlp.pvec(sol.params))).ravel()


# ---- threads ------------------------------------------------------------------------------------------------


@pytest.mark.skipif(not HAS_CC, reason="no C compiler")
def test_threads_resolving_while_the_c_code_is_adopted_give_the_serial_bits(cache, monkeypatch):
    """Four threads re-solve one NLP while its fused Function's compile runs and is adopted: every answer equals
    the serial sequence's on the virtual machine bit for bit (x, λ, error estimate), round after round, before,
    during and after the switch. (The serial reference is a second pass: the first grows the fused step counts,
    which moves some answers by round-off, fused._grow: history, not the compile.)"""
    monkeypatch.setattr(fused, "COMPILE_AFTER", 10**9)
    kw = dict(intervals=1, degree=7, error_tol=None)
    start = oe.solve("peel", PEEL, **kw)
    points = [dict(PEEL, f1=-3.0 + 1e-3 * (j + 1)) for j in range(60)]

    def one(q):
        return oe.solve("peel", q, method="stationary", start=start, **kw)

    for q in points:  # (the step counts settle)
        one(q)
    serial = [one(q) for q in points]
    monkeypatch.setattr(fused, "COMPILE_AFTER", 0)
    rounds = 0
    with ThreadPoolExecutor(4) as pool:
        while rounds < 2 or (ccode.pending() and rounds < 400):
            got = list(pool.map(one, points, timeout=120))
            assert all(_same(a, b) for a, b in zip(got, serial))
            rounds += 1
        assert ccode.wait(120)
        got = list(pool.map(one, points, timeout=120))
    assert all(_same(a, b) for a, b in zip(got, serial))
    fns = warm.kernel(start.nlp).__dict__["_fused"].values()
    assert any(f.fn.class_name() == "External" for f in fns)
    ref = peel_quadrature(points[-1]["f1"], -1.0, 6.0, -3.0)
    assert abs(got[-1].free["gamma"] - ref["gamma"]) <= 1e-8 * ref["gamma"]


class _SlowDone:
    """A finished job whose `done` lets two callers pass the check together (the interleaving a thread switch
    can make between Buffered.__call__'s check and its swap)."""

    def __init__(self, result):
        self.result, self._meet = result, threading.Barrier(2, timeout=10)

    @property
    def done(self) -> bool:
        self._meet.wait()
        return True


def test_two_threads_meeting_the_adoption_both_evaluate(cache):
    """Two threads that both see the job done: both calls evaluate (no AttributeError on a job taken by the other),
    with the virtual machine's bits."""
    sol, fn = _kernel_fn(4)
    buffered = Buffered(fn)
    buffered.adopt(_SlowDone(fn))
    args = (sol.x, sol.lam, sol.nlp.pvec(sol.params))
    with ThreadPoolExecutor(2) as pool:
        outs = [f.result(timeout=60) for f in [pool.submit(buffered, *args) for _ in range(2)]]
    ref = _outputs(fn, sol)
    assert all(np.array_equal(np.asarray(o[0]).ravel(), ref, equal_nan=True) for o in outs)


# ---- fork ---------------------------------------------------------------------------------------------------


@pytest.mark.skipif(not hasattr(os, "fork"), reason="no fork")
def test_a_fork_while_another_thread_holds_the_symbolic_lock_leaves_the_child_a_free_lock():
    """A thread holds the symbolic lock (as the compile thread does while CasADi generates code) when the main
    thread forks: the fork waits for it (ccode's at-fork hooks), and the child can take the lock."""
    held, go = threading.Event(), threading.Event()

    def hold():
        with SYMBOLIC:
            held.set()
            go.wait(10)

    t = threading.Thread(target=hold)
    t.start()
    held.wait(10)
    threading.Timer(0.2, go.set).start()  # (released soon: the fork waits for it, not the test)
    pid = os.fork()
    if pid == 0:  # the child: exit 0 only if the lock is free
        os._exit(0 if SYMBOLIC.acquire(timeout=5) else 1)
    _, status = os.waitpid(pid, 0)
    t.join(10)
    assert os.waitstatus_to_exitcode(status) == 0
    assert SYMBOLIC.acquire(timeout=5)  # (and the parent's too)
    SYMBOLIC.release()


# ---- a damaged cache entry ----------------------------------------------------------------------------------


def test_whole_tells_a_truncated_shared_object(tmp_path):
    """_whole: the system's libc is whole; its first half, an empty file, garbage and a missing file are not
    (the check that keeps a truncated object from being mapped, which ends the process with SIGBUS)."""
    import ctypes.util

    name = ctypes.util.find_library("m") or ""
    libs = [p for p in ("/lib/x86_64-linux-gnu/libm.so.6", "/usr/lib/x86_64-linux-gnu/libm.so.6", name)
            if p and Path(p).is_file()]
    if not libs or not sys.platform.startswith("linux"):
        pytest.skip("no ELF libm to read")
    data = Path(libs[0]).read_bytes()
    whole, half, empty, junk = (tmp_path / n for n in ("whole.so", "half.so", "empty.so", "junk.so"))
    whole.write_bytes(data)
    half.write_bytes(data[: len(data) // 2])
    empty.write_bytes(b"")
    junk.write_bytes(b"garbage" * 100)
    assert ccode._whole(whole)
    assert not any(ccode._whole(p) for p in (half, empty, junk, tmp_path / "missing.so"))


@pytest.mark.skipif(not HAS_CC, reason="no C compiler")
@pytest.mark.parametrize("damage", ["garbage", "empty"])
def test_a_damaged_cache_entry_is_recompiled(cache, damage):
    """Garbage or an empty file in the cache under the code's name: compiled() removes it, compiles again, and
    the loaded C code gives the virtual machine's bits; a background job then finds the new entry cached."""
    sol, fn = _kernel_fn(4)
    _, so = ccode._source(fn)
    so.write_bytes(b"garbage" * 100 if damage == "garbage" else b"")
    c = ccode.compiled(fn)
    assert c is not None and c.class_name() == "External" and ccode._whole(so)
    assert np.array_equal(_outputs(c, sol), _outputs(fn, sol), equal_nan=True)
    so.unlink()  # (a new file: the loaded one stays mapped, as a rename leaves it)
    so.write_bytes(b"")
    job = ccode.background(fn)
    assert ccode.wait(120) and job.done and job.result is not None and not job.cached
    assert np.array_equal(_outputs(job.result, sol), _outputs(fn, sol), equal_nan=True)
    assert not [p for p in cache.iterdir() if p.name.startswith(".build_")]


_TRUNCATED = """
import numpy as np, ocp_elastica as oe
from ocp_elastica.solvers import ccode, fused, warm
sol = oe.solve("peel", {"f1": -3.0, "f2": -1.0, "w": 6.0, "m0": -3.0}, intervals=1, degree=3, error_tol=None)
fn = fused.build(warm.kernel(sol.nlp), fused.STEPS, fused.STEPS, True).fn
code, so = ccode._source(fn)
assert ccode._compile_now(fn, code, so)
data = so.read_bytes()
args = (sol.x, sol.lam, sol.nlp.pvec(sol.params))
ref = np.asarray(fn(*args)).ravel()
for use in ("compiled", "background"):
    so.unlink()  # (a new file: the loaded one stays mapped)
    so.write_bytes(data[: len(data) // 2])
    c = ccode.compiled(fn) if use == "compiled" else (ccode.background(fn), ccode.wait(120))[0].result
    assert c is not None and np.array_equal(np.asarray(c(*args)).ravel(), ref, equal_nan=True), use
print("ok")
"""


@pytest.mark.skipif(not HAS_CC, reason="no C compiler")
def test_a_truncated_cache_entry_is_recompiled_not_mapped(tmp_path):
    """Half a shared object under the code's name (a copy cut short, a crash before the data reached the disk):
    compiled() and a background job recompile it, the C code gives the virtual machine's bits. In a separate
    process: a regression (dlopen of the truncated file) ends it with SIGBUS."""
    env = dict(os.environ, OCP_ELASTICA_CACHE=str(tmp_path), OCP_ELASTICA_COMPILE="background",
               PYTHONPATH=str(ROOT), OPENBLAS_NUM_THREADS="1")
    run = subprocess.run([sys.executable, "-c", _TRUNCATED], env=env, capture_output=True, text=True, timeout=300)
    assert run.returncode == 0 and run.stdout.strip() == "ok", run.stderr[-2000:]


# ---- a compiler that hangs, a cache that cannot be written, no home -----------------------------------------


_HANGS = """
import os, sys, numpy as np, ocp_elastica as oe
from ocp_elastica.solvers import ccode, fused, warm
fused.COMPILE_AFTER = 2
kw = dict(intervals=1, degree=6, error_tol=None)
start = oe.solve("peel", {"f1": -3.0, "f2": -1.0, "w": 6.0, "m0": -3.0}, **kw)
for j in range(30):
    sol = oe.solve("peel", {"f1": -3.0 + 1e-3 * (j + 1), "f2": -1.0, "w": 6.0, "m0": -3.0}, method="stationary",
                   start=start, **kw)
print(ccode.pending(), ccode.wait(timeout=0.5), repr(sol.free["gamma"]), repr(-3.0 + 1e-3 * 30))
fns = warm.kernel(start.nlp).__dict__["_fused"].values()
assert all(f.fn.class_name() != "External" for f in fns)
"""


def test_a_hanging_compiler_leaves_the_solves_on_the_virtual_machine_and_the_exit_free(tmp_path):
    """$CC waits (until the test releases it): the re-solves run on the virtual machine (γ against the quadrature),
    ccode.wait(timeout) says False, and the process exits at once with code 0 (the compile thread is a daemon,
    the compiler runs in its own session); released, the compiler's process removes its temporary directory."""
    gate, cache = tmp_path / "go", tmp_path / "cache"
    cc = tmp_path / "cc"
    cc.write_text(f"#!/bin/sh\nwhile [ ! -e {gate} ]; do sleep 0.05; done\nexit 1\n")
    cc.chmod(0o755)
    env = dict(os.environ, OCP_ELASTICA_CACHE=str(cache), OCP_ELASTICA_COMPILE="background", CC=str(cc),
               PYTHONPATH=str(ROOT), OPENBLAS_NUM_THREADS="1")
    try:
        run = subprocess.run([sys.executable, "-c", _HANGS], env=env, capture_output=True, text=True, timeout=120)
        assert run.returncode == 0, run.stderr[-2000:]
        pending, waited, gamma, f1 = run.stdout.split()
        assert int(pending) >= 1 and waited == "False"
        ref = peel_quadrature(float(f1), -1.0, 6.0, -3.0)
        assert abs(float(gamma) - ref["gamma"]) <= 1e-8 * ref["gamma"]
    finally:
        gate.write_text("")
    for _ in range(600):  # (the released compiler's process cleans up; a bounded wait, not a timed assertion)
        if not [p for p in cache.iterdir() if p.name.startswith(".build_")]:
            break
        threading.Event().wait(0.05)
    assert not [p for p in cache.iterdir() if p.name.startswith(".build_")]
    assert not list(cache.glob("*.so"))


@pytest.mark.skipif(os.geteuid() == 0 if hasattr(os, "geteuid") else True, reason="root writes anywhere")
def test_a_read_only_cache_leaves_the_virtual_machine(cache):
    """A cache directory without write permission (chmod 555): no job result, no error, nothing written."""
    _, fn = _kernel_fn(4)
    cache.chmod(0o555)
    try:
        job = ccode.background(fn)
        assert ccode.wait(120) and job.result is None and not ccode.usable()
        assert ccode.compiled(fn) is None
        assert not list(cache.iterdir())
    finally:
        cache.chmod(0o755)


def test_a_cache_path_that_is_a_file_leaves_the_virtual_machine(cache, monkeypatch):
    """$OCP_ELASTICA_CACHE names a file: the background job ends without a result, compiled() returns None, the
    file is untouched."""
    blocker = cache / "file"
    blocker.write_text("x")
    monkeypatch.setenv("OCP_ELASTICA_CACHE", str(blocker))
    _, fn = _kernel_fn(4)
    job = ccode.background(fn)
    assert ccode.wait(120) and job.done and job.result is None
    assert ccode.compiled(fn) is None and blocker.read_text() == "x"


def test_no_home_directory_leaves_the_virtual_machine(cache, monkeypatch):
    """Neither $OCP_ELASTICA_CACHE nor a home directory (Path.home raises, as without HOME and a passwd entry):
    compiled() returns None and a background job ends without a result; a compiled=True re-solve runs on the
    virtual machine (γ against the quadrature)."""
    monkeypatch.delenv("OCP_ELASTICA_CACHE")
    monkeypatch.delenv("HOME", raising=False)

    def nohome():
        raise RuntimeError("Could not determine home directory.")

    monkeypatch.setattr(Path, "home", staticmethod(nohome))
    sol, fn = _kernel_fn(6)
    assert ccode.compiled(fn) is None
    job = ccode.background(fn)
    assert ccode.wait(120) and job.done and job.result is None
    kw = dict(intervals=1, degree=6, error_tol=None)
    again = oe.solve("peel", dict(PEEL, f1=-2.99), method="stationary", start=sol, compiled=True, **kw)
    ref = peel_quadrature(-2.99, -1.0, 6.0, -3.0)
    assert abs(again.free["gamma"] - ref["gamma"]) <= 1e-8 * ref["gamma"]



# ---- a process that ends while its compiler runs ------------------------------------------------------------


_EXITS = """
import os, pathlib, sys, time, ocp_elastica as oe
from ocp_elastica.solvers import ccode, fused, warm
fused.COMPILE_AFTER = 12
kw = dict(intervals=2, degree=4, error_tol=None)
P = {"f1": -3.0, "f2": -1.0, "w": 6.0, "m0": -3.0}
start = oe.solve("peel", P, **kw)
for j in range(1, 14):
    sol = oe.solve("peel", dict(P, f1=-3 + 1e-3 * j), method="stationary", start=start, **kw)
cache = pathlib.Path(os.environ["OCP_ELASTICA_CACHE"])
if sys.argv[1:] == ["again"]:  # (the next process: the entry found, adopted)
    assert ccode.wait(120)
    last = ccode.finished()[-1]
    again = oe.solve("peel", dict(P, f1=-3 + 1e-3 * 13), method="stationary", start=start, **kw)
    adopted = any(f.fn.class_name() == "External" for f in warm.kernel(start.nlp).__dict__["_fused"].values())
    same = (again.x == sol.x).all() and (again.lam == sol.lam).all() and again.error_estimate == sol.error_estimate
    print(last["ok"], last["cached"], adopted, same, last["name"], repr(again.free["gamma"]))
    sys.exit()
for _ in range(2000):  # (until the compiler's process has made its directory: then exit, mid-compile)
    if list(cache.glob(".build_*")) or list(cache.glob("*.so")):
        break
    time.sleep(0.005)
print(ccode.pending())
"""


@pytest.mark.skipif(not HAS_CC, reason="no C compiler")
def test_a_process_that_exits_mid_compile_leaves_a_whole_entry_for_the_next(cache):
    """A script asks for the compile (warm re-solves past COMPILE_AFTER) and exits while the compiler runs: the
    compiler's process finishes alone (no .build_ directory left, a whole shared object), and the next process,
    the same sequence run, finds it in the cache (ccode.finished(): cached), adopts it, and re-solves the last
    point with the bits it had on the virtual machine; γ against the quadrature."""
    env = dict(os.environ, OCP_ELASTICA_CACHE=str(cache), OCP_ELASTICA_COMPILE="background",
               PYTHONPATH=str(ROOT), OPENBLAS_NUM_THREADS="1")
    run = subprocess.run([sys.executable, "-c", _EXITS], env=env, capture_output=True, text=True, timeout=120)
    assert run.returncode == 0 and run.stdout.split() == ["1"], run.stderr[-2000:]
    for _ in range(1200):  # (the orphaned compiler finishes; a bounded wait, not a timed assertion)
        if list(cache.glob("*.so")) and not list(cache.glob(".build_*")):
            break
        threading.Event().wait(0.05)
    sos = list(cache.glob("*.so"))
    assert len(sos) == 1 and ccode._whole(sos[0]) and not list(cache.glob(".build_*"))
    run = subprocess.run([sys.executable, "-c", _EXITS, "again"], env=env, capture_output=True, text=True,
                         timeout=120)
    assert run.returncode == 0, run.stderr[-2000:]
    ok, cached, adopted, same, name, gamma = run.stdout.split()
    assert (ok, cached, adopted, same) == ("True",) * 4 and sos[0].name.startswith(name)
    assert list(cache.glob("*.so")) == sos
    ref = peel_quadrature(-3 + 1e-3 * 13, -1.0, 6.0, -3.0)
    assert abs(float(gamma) - ref["gamma"]) <= 1e-6 * ref["gamma"]


# ---- process pools ------------------------------------------------------------------------------------------


_FORKED: dict = {}


def _in_child(points: list[dict]) -> tuple[list, list, bool, list]:
    """In a forked worker: the warm re-solves (the compile asked for at the first), the compile waited for, the
    same re-solves again; their (x, λ, estimate), whether the C code was adopted, the compiles of this process."""
    start, kw = _FORKED["start"], _FORKED["kw"]

    def run():
        out = [oe.solve("peel", q, method="stationary", start=start, **kw) for q in points]
        return [(s.x, s.lam, s.error_estimate) for s in out]

    before = run()
    done = ccode.wait(120)
    after = run()
    adopted = any(f.fn.class_name() == "External" for f in warm.kernel(start.nlp).__dict__["_fused"].values())
    return before, after, done and adopted, ccode.finished()


@pytest.mark.skipif(not HAS_CC or not hasattr(os, "fork"), reason="no C compiler or no fork")
def test_forked_workers_compiling_the_same_code_at_once_give_the_serial_bits(cache, monkeypatch):
    """A fork pool of two workers, each compiling the same fused Function at the same time (two compilers, one
    atomic rename): one whole shared object in the cache, no .build_ directory, both workers adopt it, and every
    answer before and after equals the parent's serial re-solves on the virtual machine bit for bit."""
    import multiprocessing

    kw = dict(intervals=1, degree=9, error_tol=None)  # (a mesh no other test compiles)
    monkeypatch.setattr(fused, "COMPILE_AFTER", 10**9)
    start = oe.solve("peel", PEEL, **kw)
    points = [dict(PEEL, f1=-3.0 + 1e-3 * (j + 1)) for j in range(24)]
    for q in points:  # (the step counts settle)
        oe.solve("peel", q, method="stationary", start=start, **kw)
    serial = [oe.solve("peel", q, method="stationary", start=start, **kw) for q in points]
    monkeypatch.setattr(fused, "COMPILE_AFTER", 0)
    _FORKED.update(start=start, kw=kw)
    try:
        with multiprocessing.get_context("fork").Pool(2) as pool:
            results = pool.map_async(_in_child, [points, points[::-1]]).get(timeout=300)
    finally:
        _FORKED.clear()
    for (before, after, adopted, done), order in zip(results, (serial, serial[::-1])):
        assert adopted and done and all(d["ok"] for d in done)  # (the child's own compiles only)
        for got in (before, after):
            assert all(np.array_equal(x, s.x) and np.array_equal(lam, s.lam) and e == s.error_estimate
                       for (x, lam, e), s in zip(got, order))
    sos = list(cache.glob("*.so"))
    assert len(sos) == 1 and ccode._whole(sos[0]) and not list(cache.glob(".build_*"))
    ref = peel_quadrature(points[-1]["f1"], -1.0, 6.0, -3.0)
    assert abs(serial[-1].free["gamma"] - ref["gamma"]) <= 1e-8 * ref["gamma"]


def _settled(cache: Path) -> list[Path]:
    """The cache's shared objects once no compiler's directory is left (orphaned compilers finish alone; a
    bounded wait, not a timed assertion)."""
    for _ in range(1200):
        if not list(cache.glob(".build_*")):
            break
        threading.Event().wait(0.05)
    assert not list(cache.glob(".build_*"))
    return list(cache.glob("*.so"))


@pytest.mark.slow
@pytest.mark.skipif(not HAS_CC, reason="no C compiler")
def test_a_spawned_sweep_compiling_in_both_workers_gives_the_records_without_it(cache, monkeypatch):
    """ocp_elastica.sweep with two local (spawned) workers, each warm-solving a 230-point line (past fused's
    COMPILE_AFTER in each process: two compilers of the same code at once): the records equal, bit for bit,
    those of the same sweep with OCP_ELASTICA_COMPILE=never, and again once the cache holds the object; one
    whole object in the cache; γ against the quadrature."""
    from ocp_elastica.sweep import Axis, sweep

    axes = [Axis("m0", (-3.0, -3.1)), Axis("f1", tuple(np.linspace(-2.0, -5.0, 230)))]
    kw = dict(intervals=1, degree=8, stability=False, workers=2, batch=False)
    base = {"f2": -1.0, "w": 6.0}
    monkeypatch.setenv("OCP_ELASTICA_COMPILE", "never")
    never = sweep("peel", axes, base, **kw)
    monkeypatch.setenv("OCP_ELASTICA_COMPILE", "background")
    first = sweep("peel", axes, base, **kw)
    sos = _settled(cache)
    assert len(sos) == 1 and ccode._whole(sos[0])
    again = sweep("peel", axes, base, **kw)
    assert list(cache.glob("*.so")) == sos
    for recs in (first, again):
        assert [repr(r) for r in recs] == [repr(r) for r in never]
    ref = peel_quadrature(-5.0, -1.0, 6.0, -3.1)
    assert again[-1]["status"] == "ok" and abs(again[-1]["gamma"] - ref["gamma"]) <= 1e-8 * ref["gamma"]


_SWEEP = ["sweep", "peel", "--set", "f2=-1", "--set", "w=6", "--set", "m0=-3", "--grid", "f1=-2:-5:400", "--no-batch",
          "--no-stability", "--no-progress", "--intervals", "1", "--degree", "8"]


@pytest.mark.skipif(not HAS_CC, reason="no C compiler")
def test_the_cli_sweep_with_background_compiles_writes_the_csv_without_them(cache, tmp_path):
    """`ocp-elastica sweep` over 400 warm-started points (the compile asked for at the 200th): exit code 0, the
    CSV byte for byte the one written with OCP_ELASTICA_COMPILE=never, before and once the cache holds the
    object (then adopted: the same bytes); γ of the last row against the quadrature."""
    import csv

    env = dict(os.environ, OCP_ELASTICA_CACHE=str(cache / "c"), PYTHONPATH=str(ROOT), OPENBLAS_NUM_THREADS="1")
    outs = []
    for i, compile_ in enumerate(("never", "background", "background")):
        out = tmp_path / f"{i}.csv"
        cmd = [sys.executable, "-m", "ocp_elastica.cli", *_SWEEP, "--out", str(out)]
        run = subprocess.run(cmd, env=dict(env, OCP_ELASTICA_COMPILE=compile_), capture_output=True, text=True,
                             timeout=300)
        assert run.returncode == 0, run.stderr[-2000:]
        outs.append(out.read_bytes())
        if i == 1:
            assert len(_settled(cache / "c")) == 1
    assert outs[1] == outs[0] and outs[2] == outs[0]
    last = list(csv.DictReader(outs[0].decode().splitlines()))[-1]
    ref = peel_quadrature(float(last["f1"]), -1.0, 6.0, -3.0)
    assert abs(float(last["gamma"]) - ref["gamma"]) <= 1e-8 * ref["gamma"]
