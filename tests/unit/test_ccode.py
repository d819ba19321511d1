"""C code of the fused warm kernels (solvers/ccode.py): the compiled Function's outputs are the virtual machine's
bit for bit, a background compile is adopted without changing any answer, and where it cannot run (no
compiler, OCP_ELASTICA_COMPILE=never) everything stays on the virtual machine.

The equality is exact (np.array_equal): the generated C performs the SX algorithm's operations in the virtual
machine's order (-ffp-contract=off). The re-solves are also checked against independent references: the peel
front by the quadrature (4.203), the arm scale by shooting.
"""

from __future__ import annotations

import os
import shutil

import numpy as np
import pytest

import ocp_elastica as oe
from ocp_elastica.solvers import ccode, fused, warm
from ocp_elastica.solvers.linalg import clear_memo
from ocp_elastica.validation.references import armscale_shooting, peel_quadrature

HAS_CC = shutil.which(os.environ.get("CC", "cc")) is not None
PEEL = {"f1": -3.0, "f2": -1.0, "w": 6.0, "m0": -3.0}
ARM = {"p1": 20.0, "p2": 40.0, "alpha_deg": 60.0, "sleeve": 0.3644}


def _inputs(sol, values: dict, key: str, count: int, seed: int):
    """(x0, λ0, p) triples around sol: the start moved by up to ~1e-3 relative, the parameter `key` by ~1e-2
    (what a warm re-solve's fused call sees)."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(count):
        x0 = sol.x * (1 + 1e-3 * rng.standard_normal(sol.x.size))
        lam0 = sol.lam * (1 + 1e-3 * rng.standard_normal(sol.lam.size))
        q = dict(values, **{key: values[key] * (1 + 1e-2 * rng.standard_normal())})
        out.append((x0, lam0, sol.nlp.pvec(dict(sol.params, **q))))
    return out


def _bitwise(scene: str, params: dict, key: str, mesh: tuple[int, int]) -> None:
    sol = oe.solve(scene, params, intervals=mesh[0], degree=mesh[1], error_tol=None)
    k = warm.kernel(sol.nlp)
    vm = fused.build(k, fused.STEPS, fused.STEPS, True)
    c = ccode.compiled(vm.fn)
    assert c is not None and c.class_name() == "External"
    for x0, lam0, pv in _inputs(sol, params, key, 12, 1):
        a = np.asarray(vm.fn(x0, lam0, pv)).ravel()
        b = np.asarray(c(x0, lam0, pv)).ravel()
        assert np.array_equal(a, b, equal_nan=True)


@pytest.mark.skipif(not HAS_CC, reason="no C compiler")
def test_compiled_fused_kernel_is_the_virtual_machine_bit_for_bit_peel(cache):
    _bitwise("peel", PEEL, "f1", (1, 8))


@pytest.mark.slow
@pytest.mark.skipif(not HAS_CC, reason="no C compiler")
def test_compiled_fused_kernel_is_the_virtual_machine_bit_for_bit_armscale(cache):
    _bitwise("armscale", ARM, "p2", (2, 8))


def _resolves(start, points, kw):
    out = []
    for q in points:
        clear_memo()
        out.append(oe.solve("peel", q, method="stationary", start=start, **kw))
    return out


def _twice(kw: dict, count: int):
    """(start, points, re-solves before, re-solves after): `count` warm re-solves of the peel from one start,
    the background compiles waited for, the same re-solves again."""
    start = oe.solve("peel", PEEL, **kw)
    points = [dict(PEEL, f1=-3.0 + 1e-3 * (j + 1)) for j in range(count)]
    before = _resolves(start, points, kw)
    assert ccode.wait(120)
    return start, points, before, _resolves(start, points, kw)


@pytest.mark.skipif(not HAS_CC, reason="no C compiler")
def test_background_compile_is_adopted_and_changes_no_answer(cache, monkeypatch):
    """From the COMPILE_AFTER-th warm re-solve the fused Function is compiled in the background; once adopted,
    re-solves at the same points give the same bits as before (x, λ, Π, both estimates, every move)."""
    monkeypatch.setattr(fused, "COMPILE_AFTER", 12)
    start, points, before, after = _twice(dict(intervals=1, degree=5, error_tol=None), 20)  # (a mesh no other
    # test compiles)
    fns = list(warm.kernel(start.nlp).__dict__["_fused"].values())
    assert any(f.asked for f in fns)
    assert any(f.fn.class_name() == "External" for f in fns)
    assert list(cache.glob("fused_warm_*.so"))
    for a, b in zip(before[warm.EXPAND_AFTER + 1:], after[warm.EXPAND_AFTER + 1:]):  # (both on the fused route)
        assert np.array_equal(a.x, b.x) and np.array_equal(a.lam, b.lam) and a.energy == b.energy
        assert a.error_estimate == b.error_estimate and a.certificate.roundoff_moves == b.certificate.roundoff_moves
    ref = peel_quadrature(points[-1]["f1"], -1.0, 6.0, -3.0)
    assert abs(after[-1].free["gamma"] - ref["gamma"]) <= 1e-8 * ref["gamma"]


def test_no_background_compile_where_it_is_off(monkeypatch, tmp_path):
    """OCP_ELASTICA_COMPILE=never (the test suite's default), or a value it does not know: no job."""
    monkeypatch.setenv("OCP_ELASTICA_CACHE", str(tmp_path))
    monkeypatch.setattr(ccode, "_BROKEN", [])
    sol = oe.solve("peel", PEEL, intervals=1, degree=4, error_tol=None)
    fn = fused.build(warm.kernel(sol.nlp), fused.STEPS, fused.STEPS, True).fn
    for value in ("never", "sometimes"):
        monkeypatch.setenv("OCP_ELASTICA_COMPILE", value)
        assert ccode.mode() == "never" and ccode.background(fn) is None
    assert not list(tmp_path.iterdir())


def test_a_failed_background_compile_keeps_the_virtual_machine(cache, monkeypatch):
    """No working compiler: the job finishes without a result, the Buffered keeps the virtual machine (the same
    answers), and no further compile is tried in this process."""
    monkeypatch.setenv("CC", "/bin/false")
    monkeypatch.setattr(fused, "COMPILE_AFTER", 10)
    start, points, before, after = _twice(dict(intervals=2, degree=3, error_tol=None), 16)  # (a mesh no other
    # test compiles)
    fns = list(warm.kernel(start.nlp).__dict__["_fused"].values())
    assert fns and all(f.fn.class_name() != "External" for f in fns)
    assert ccode._BROKEN and not ccode.usable()
    assert not [p for p in cache.iterdir() if p.name.startswith(".build_")]  # (the child cleaned up)
    for a, b in zip(before[warm.EXPAND_AFTER + 1:], after[warm.EXPAND_AFTER + 1:]):
        assert np.array_equal(a.x, b.x) and a.error_estimate == b.error_estimate
    ref = peel_quadrature(points[-1]["f1"], -1.0, 6.0, -3.0)
    assert abs(after[-1].free["gamma"] - ref["gamma"]) <= 1e-4 * ref["gamma"]  # (N = 2, d = 3: its own error)


@pytest.mark.skipif(not HAS_CC, reason="no C compiler")
def test_compiled_armscale_resolve_against_shooting(cache):
    """compiled=True on the arm scale's fused kernel (the C code from the cache of the bit-for-bit test where it
    ran): the sleeve entry by shooting."""
    kw = dict(intervals=2, degree=8, error_tol=1e-10)
    start = oe.solve("armscale", ARM, **kw)
    q = dict(ARM, p2=40.5)
    sol = oe.solve("armscale", q, method="stationary", start=start, compiled=True, **kw)
    ref = armscale_shooting(q["p1"], q["p2"], q["alpha_deg"], q["sleeve"])
    assert abs(sol.free["a1"] - ref["a1"]) <= 1e-10


def test_an_unwritable_cache_leaves_the_virtual_machine(monkeypatch, tmp_path):
    """A cache directory that cannot be created (a file in its way): compiled=True evaluates on the virtual
    machine, no error reaches the caller; the answer against the quadrature."""
    blocker = tmp_path / "file"
    blocker.write_text("")
    monkeypatch.setenv("OCP_ELASTICA_CACHE", str(blocker / "cache"))
    monkeypatch.setattr(ccode, "_BROKEN", [])
    kw = dict(intervals=1, degree=6, error_tol=None)
    start = oe.solve("peel", PEEL, **kw)
    sol = oe.solve("peel", dict(PEEL, f1=-2.99), method="stationary", start=start, compiled=True, **kw)
    assert warm.kernel(sol.nlp, True)._kkt is None
    ref = peel_quadrature(-2.99, -1.0, 6.0, -3.0)
    assert abs(sol.free["gamma"] - ref["gamma"]) <= 1e-8 * ref["gamma"]


@pytest.mark.skipif(not HAS_CC, reason="no C compiler")
def test_batch_background_compile_changes_no_answer(cache, monkeypatch):
    """solve_batch: from batch.COMPILE_AFTER points the mapped Functions' bases are compiled in the background;
    the next batch runs on the C code with the same bits (x, λ, Π, estimates); γ against the quadrature."""
    from ocp_elastica.solvers import batch

    monkeypatch.setattr(batch, "COMPILE_AFTER", 8)
    mesh = oe.Mesh.uniform(3, 3)  # (a mesh no other test compiles)
    line = [{"m0": -3.0, "f1": -3.0 + 0.05 * j} for j in range(12)]
    base = {"f2": -1.0, "w": 6.0}
    first = oe.solve_batch("peel", line, base, mesh=mesh, error_tol=None)
    assert ccode.wait(120)
    table = first.solutions[-1].nlp.__dict__["_batch_functions"]
    jobs = [v for k, v in table.items() if k[1] == "job"]
    assert jobs and all(j is not None and j.done and j.result is not None for j in jobs)
    vm = {k: v.fn for k, v in table.items() if len(k) == 3 and k[2] is False}
    again = oe.solve_batch("peel", line, base, mesh=mesh, error_tol=None)
    assert any(table[k].fn is not f for k, f in vm.items())  # (switched to the C code's maps)
    for a, b in zip(first.solutions, again.solutions):
        assert np.array_equal(a.x, b.x) and np.array_equal(a.lam, b.lam) and a.energy == b.energy
        assert a.error_estimate == b.error_estimate
    ref = peel_quadrature(line[-1]["f1"], -1.0, 6.0, -3.0)
    assert abs(again.solutions[-1].free["gamma"] - ref["gamma"]) <= 1e-4 * ref["gamma"]
