"""The per-request fast path of a warm re-solve (solvers/request.py, scene/quick.py, the compiled checks of
scene/validate.py ValuesCheck, Scene.params' plan, NLP.kept_bounds, Solution.build, threads.limited) changes
costs only. References, each computed another way: expr.evaluate on the same text (the compiled expressions, to
the bit), structure.configure itself (the structures found by their decisions), the plain request path
driver._resolve_plain (values, structure and errors with their messages), the reference Scene.params below (the
rule as documented: unknown names, each value checked in the parameters' order, `replaces`), NLP._bounds, the
dataclass constructor (Solution fields), threadpoolctl's reading of the thread counts."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from threadpoolctl import threadpool_limits

import ocp_elastica as oe
from ocp_elastica.errors import SceneError
from ocp_elastica.formulation.structure import configure
from ocp_elastica.scene import expr, quick
from ocp_elastica.scene.loading import catalogue
from ocp_elastica.solution import Solution
from ocp_elastica.solvers import driver, request, threads
from ocp_elastica.solvers.cache import get_nlp
from ocp_elastica.transcription.radau import Mesh

PEEL = {"f1": -3.0, "f2": -1.0, "w": 6.0, "m0": -3.0}


def _outcome(fn, *args):
    try:
        return ("ok", fn(*args))
    except (SceneError, ValueError, TypeError) as exc:
        return (type(exc), str(exc))


def _points(scene, rng, n=40):
    """Value dicts of a scene: the defaults with one or two numeric values changed (to zero, negative, huge, back),
    choices flipped and optional ones set or unset."""
    base = scene.params({})
    numeric = [k for k in scene.numeric_names() if base.get(k) is not None]
    cur: dict = {}
    for _ in range(n):
        if rng.random() < 0.4:
            cur = {}
        for name in rng.choice(numeric, size=min(len(numeric), int(rng.integers(1, 3))), replace=False):
            v = float(base[name])
            cur[name] = [v * (1 + 0.3 * rng.standard_normal()), 0.0, -abs(v) - 1.0, 1e9, v][int(rng.integers(0, 5))]
        for name, spec in scene.parameters.items():
            if spec.choices and rng.random() < 0.2:
                cur[name] = str(rng.choice(list(spec.choices)))
            if spec.optional and rng.random() < 0.2:
                cur[name] = None if cur.get(name) is not None else 0.3
                for other in spec.replaces:
                    cur.pop(other, None)
        yield dict(cur)


def _sites(scene):
    for t in scene.terms:
        yield t.when
        yield from (t.value if isinstance(t.value, (list, tuple)) else [t.value])
    for r in scene.rules:
        yield from (r.when, r.min, r.max)
    yield scene.rod.weight


@pytest.mark.parametrize("name", sorted(catalogue()))
def test_compiled_expressions_equal_evaluate_bitwise(name):
    scene, rng = oe.load(name), np.random.default_rng(3)
    texts = [t for t in _sites(scene) if isinstance(t, str)]
    fns = {t: quick.function("f", "v", [f"return {quick.source(t, 'v')}"]) for t in texts}
    assert not quick.clash(scene) and all(quick.source(t, "v") is not None for t in texts)
    for values in _points(scene, rng):
        try:
            values = scene.params(values)
        except SceneError:
            continue
        for text, fn in fns.items():
            want = _outcome(expr.evaluate, text, values)
            try:
                got = fn(values)
            except Exception:  # noqa: BLE001 - (the caller then takes expr.evaluate)
                assert want[0] != "ok" or want[1] is None or isinstance(want[1], (str, bool)), (text, values)
                continue
            if want[0] == "ok" and isinstance(want[1], float):
                assert type(got) is float and (got == want[1] or math.isnan(got) and math.isnan(want[1]))
                assert math.copysign(1.0, got) == math.copysign(1.0, want[1])
            elif want[0] == "ok":
                assert got == want[1] or got is want[1]


@pytest.mark.parametrize("name", sorted(catalogue()))
@pytest.mark.parametrize("vary", [(), "first"])
def test_plan_resolves_as_the_plain_path(name, vary):
    """Values, structure (by key) and NLP of every request of a run, or the same error with the same message."""
    scene, rng = oe.load(name), np.random.default_rng(abs(hash((name, vary))) % 2**32)
    vary = (scene.numeric_names()[0],) if vary else ()
    shape = request.plan(scene, 1, 4, None, vary, None)
    assert shape is not None
    seen = set()
    for params in _points(scene, rng):
        want = _outcome(lambda p: driver._resolve_plain(scene, p, 1, 4, None, vary, None), params)
        got = _outcome(shape, params)
        assert got[0] == want[0], params
        if got[0] != "ok":
            assert got[1] == want[1]
            continue
        seen.add("ok")
        _, values, structure, nlp = got[1]
        _, pvalues, pstructure, pmesh, _ = want[1]
        assert values == pvalues and structure.key() == pstructure.key()
        assert structure.key() == configure(scene, values, vary).key() and nlp.mesh == pmesh
    assert seen


def test_structure_follows_vanishing_loads_and_switched_terms():
    """peel: the force term drops out at f1 = f2 = 0, the moment term at m0 = 0 and with theta0 set; each request
    of a run alternating them gets configure's structure."""
    scene = oe.load("peel")
    shape = request.plan(scene, 1, 4, None, (), None)
    clamp = {"f1": 0.0, "f2": 0.0, "w": 6.0, "theta0": 0.3}
    runs = [dict(PEEL), clamp, dict(PEEL, m0=0.0, w=0.5, f1=-0.25), dict(clamp, f1=-3.0, f2=-1.0), dict(clamp, f1=-0.0),
            dict(PEEL), dict(PEEL, m0=0.0, w=0.5, f1=0.0), dict(PEEL, m0=0.0, w=1.0, f1=-0.5)]
    kinds = set()
    for params in runs * 2:
        values = scene.params(params)
        structure = shape(params)[2]
        assert structure.key() == configure(scene, values).key()
        kinds.add(tuple(t.kind for t in structure.terms))
    assert len(kinds) >= 4


def test_the_compiled_checks_are_taken(monkeypatch):
    """A warm re-solve's checks run compiled: no plain rule or term check, no plain decision after the first."""
    from ocp_elastica.scene import validate

    calls = []
    for fname in ("check_rule", "_check_term_values"):
        plain = getattr(validate, fname)
        monkeypatch.setattr(validate, fname, lambda *a, _p=plain, _n=fname: calls.append(_n) or _p(*a))
    plain_decide = request.Plan._decide
    monkeypatch.setattr(request.Plan, "_decide", lambda self, *a: calls.append("decide") or plain_decide(self, *a))
    scene = oe.load("peel")
    shape = request.Plan(scene, 1, 8, None, (), None)
    shape(PEEL)
    calls.clear()
    for k in range(5):
        shape(dict(PEEL, f1=-3.0 + 1e-3 * k))
    assert calls == []
    with pytest.raises(SceneError) as exc:  # the front condition (4.64): refused by the plain check, its message
        shape(dict(PEEL, f1=-7.0))
    assert "check_rule" in calls and "f1 = -7 is outside the admissible range [-6, inf]" in str(exc.value)


def _params_reference(scene, overrides):
    """Scene.params as documented: unknown names refused, each value checked in the parameters' order (defaults
    where not given, None where optional), then `replaces`."""
    overrides = dict(overrides or {})
    unknown = sorted(set(overrides) - set(scene.parameters))
    if unknown:
        raise SceneError(f"unknown parameter {unknown[0]!r} for scene {scene.name!r}; "
                         f"known: {', '.join(scene.parameters)}")
    values = {}
    for name, spec in scene.parameters.items():
        if overrides.get(name) is not None:
            values[name] = spec.check(overrides[name])
        else:
            values[name] = None if spec.optional else spec.check(spec.default)
    for name, spec in scene.parameters.items():
        if values[name] is not None and name in overrides:
            for other in spec.replaces:
                if other in overrides:
                    raise SceneError(f"parameter {name} replaces {other}: give one of them, not both")
    return values


def test_params_equal_the_reference():
    scene, rng = oe.load("peel"), np.random.default_rng(5)
    bad = [float("nan"), "x", None, -1.0, 1e9, [1.0], True]
    for _ in range(300):
        over = {k: float(rng.normal()) for k in rng.choice(list(scene.parameters)[:4], size=2, replace=False)}
        if rng.random() < 0.5:
            over[str(rng.choice(["w", "EI", "f1", "length", "front"]))] = bad[int(rng.integers(0, len(bad)))]
        if rng.random() < 0.2:
            over["theta0"] = 0.2
        if rng.random() < 0.1:
            over["zz"] = 1.0
        assert _outcome(scene.params, over) == _outcome(_params_reference, scene, over), over
    first = _outcome(scene.params, {"EI": -1.0, "w": -1.0})  # (two refused: the first in the parameters' order)
    assert first == _outcome(_params_reference, scene, {"EI": -1.0, "w": -1.0}) and "parameter w = -1" in first[1]


def test_params_of_a_scene_with_a_bad_default_raise_where_it_is_used():
    from dataclasses import replace

    scene = oe.load("peel")
    broken = replace(scene, parameters=dict(scene.parameters, w=replace(scene.parameters["w"], default=-1.0)))
    with pytest.raises(SceneError, match="parameter w = -1 is outside"):
        broken.params({})
    assert broken.params({"w": 2.0})["w"] == 2.0


def test_kept_bounds_follow_the_names_they_read():
    scene = oe.load("peel")
    nlp = get_nlp(configure(scene, scene.params(PEEL)), Mesh.uniform(1, 8))
    for f1, length in ((-3.0, 1.0), (-2.5, 1.0), (-2.5, 2.0), (-3.0, 2.0), (-3.0, 1.0)):
        values = scene.params(dict(PEEL, f1=f1, length=length))
        lb, ub, free = nlp.kept_bounds(values)
        plain = nlp._bounds(values)
        assert np.array_equal(lb, plain[0]) and np.array_equal(ub, plain[1])
        i = nlp.free_index["gamma"]
        assert free == (("gamma", i, 1e-6 * length, 1.0 * length),)
    assert nlp._bounds_names == ("length",)  # the rod length's, the default phase bounds are numbers


def test_solution_build_sets_the_dataclass_fields():
    sol = oe.solve("peel", PEEL, intervals=1, degree=8)
    built = Solution.build(sol.nlp, sol.structure, sol.params, sol.x, sol.lam, sol.energy, sol.certificate)
    plain = Solution(sol.scene, dict(sol.params), sol.x, sol.lam, sol.energy, sol.certificate, sol.structure,
                     sol.mesh)
    for f in Solution.__dataclass_fields__:
        a, b = getattr(built, f), getattr(plain, f)
        assert (np.array_equal(a, b) if isinstance(a, np.ndarray) else a == b), f
    assert not built.x.flags.writeable and built.nlp is sol.nlp


def test_the_warm_certificate_is_the_dataclass_constructors():
    """warm._certificate (the fields set at once) gives what Certificate(**fields) gives: equal, the same fields in
    the same order, frozen; and Certificate has no __post_init__ it would skip."""
    from dataclasses import FrozenInstanceError

    from ocp_elastica.solvers import warm
    from ocp_elastica.solvers.certificate import Certificate

    assert not hasattr(Certificate, "__post_init__")
    for kw in ({"kkt_residual": 1e-13, "status": "converged", "method": "stationary", "iterations": 2,
                "solve_time_s": 1e-4},
               {"kkt_residual": 2e-13, "status": "converged", "method": "stationary", "iterations": 1,
                "solve_time_s": 2e-4, "discretization": 1e-9, "roundoff": 1e-12, "error_estimate": 1e-9,
                "roundoff_moves": {"gamma": 1e-12}}):
        fast, plain = warm._certificate(**kw), Certificate(**kw)
        assert fast == plain and list(vars(fast).items()) == list(vars(plain).items())
        assert fast.to_dict() == plain.to_dict()
        with pytest.raises(FrozenInstanceError):
            fast.kkt_residual = 0.0


def test_limited_sets_the_threads_where_the_environment_does_not_pin_them(monkeypatch):
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "GOTO_NUM_THREADS", "OCP_ELASTICA_BLAS_THREADS"):
        monkeypatch.delenv(var, raising=False)
    seen = []
    inner = threads.limited(lambda: seen.append([lib.num_threads for lib in threads._libs()]))
    outer = threads.limited(lambda: (inner(), seen.append([lib.num_threads for lib in threads._libs()])))
    with threadpool_limits(2, user_api="blas"):
        outer()
        after = [lib.num_threads for lib in threads._libs()]
    assert seen and all(n == 1 for counts in seen for n in counts) and after and all(n == 2 for n in after)
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "1")
    assert threads._getenv("OPENBLAS_NUM_THREADS", "") == "1" and threads._getenv("NO_SUCH_VARIABLE_X", "d") == "d"


def test_the_planned_warm_resolve_gives_the_plain_answer_bitwise(monkeypatch):
    """The same warm re-solve through its plan and through _resolve_plain (plan disabled): the same bits."""
    from ocp_elastica.solvers import warm
    from ocp_elastica.solvers.linalg import clear_memo

    monkeypatch.setattr(warm, "FUSED", False)  # (both by one route, whatever re-solves earlier tests made: not the
    monkeypatch.setattr(warm, "EXPAND_AFTER", 10**9)  # fused one, no switch to the SX expansions between the two)
    start = oe.solve("peel", PEEL, intervals=1, degree=8)
    out = []
    for planned in (True, False):
        if not planned:
            monkeypatch.setattr(driver, "plan", lambda *a: None)
        clear_memo()
        out.append(oe.solve("peel", dict(PEEL, f1=-2.99), method="stationary", start=start, intervals=1, degree=8,
                            error_tol=None))
    a, b = out
    assert np.array_equal(a.x, b.x) and np.array_equal(a.lam, b.lam) and a.energy == b.energy
    assert a.error_estimate == b.error_estimate and a.certificate.roundoff_moves == b.certificate.roundoff_moves


def _lane_run():
    """peel requests each differing from the one before in one given value: accepted floats, then values the full
    checks refuse (a rule's bound, a parameter's range and magnitude, NaN, a string, None, an int), names added and
    removed, a replacing name, and a 0-d array changed in place."""
    bound = float(np.hypot(-3.0, -1.0)) + 4.5  # (w's upper bound at m0 = -3: m0²/2 + |P|)
    box = np.array(3.5)
    runs = [dict(PEEL), dict(PEEL, f1=-3.0 + 1e-14), dict(PEEL, f1=-3.0 + 2e-14), dict(PEEL, w=bound + 1e-9),
            dict(PEEL, f1=-3.0 + 3e-14), dict(PEEL, w=-1.0), dict(PEEL, f1=2e7), dict(PEEL, f1=float("nan")),
            dict(PEEL, f1="x"), dict(PEEL, f1=None), dict(PEEL, f1=-3), dict(PEEL, EI=2.0), dict(PEEL),
            dict(PEEL, theta0=0.3), dict(PEEL, theta0=None), dict(PEEL, theta0=0.3), dict(PEEL, f1=-2.5),
            dict(PEEL, unknown=1.0), dict(PEEL, w=box)]
    yield from runs
    box[()] = bound + 1.0  # (the same object, another value: refused)
    yield dict(runs[-1])
    yield dict(PEEL, w=4.0)


def test_the_lane_of_a_run_accepts_and_refuses_as_the_plain_path(monkeypatch):
    """Plan._lane (a request giving the names of the last one, new values as accepted floats): every request of a
    run gives the plain path's values and structure, or its error with its message, whatever came before it."""
    scene = oe.load("peel")
    lanes = []
    real = request.Plan._lane
    monkeypatch.setattr(request.Plan, "_lane", lambda self, p: lanes.append(real(self, p)) or lanes[-1])
    shape = request.Plan(scene, 1, 4, None, (), None)  # (its checks compiled from the QUICK_AFTER-th request)
    for params in itertools.chain(_lane_run(), _lane_run()):  # (twice: the second run after the first's last)
        want = _outcome(lambda p: driver._resolve_plain(scene, p, 1, 4, None, (), None), dict(params))
        got = _outcome(shape, params)
        assert got[0] == want[0], params
        if got[0] != "ok":
            assert got[1] == want[1], params
            continue
        values, structure = got[1][1], got[1][2]
        assert list(values.items()) == list(want[1][1].items())
        assert all(v is w or _same_bits(v, w) for v, w in zip(values.values(), want[1][1].values()))
        assert structure.key() == want[1][2].key()
    assert sum(lane is not None for lane in lanes) >= 6  # (the lane was taken, for accepted and refused values)
    shape.check(scene.params(dict(PEEL, f1=-2.0)))  # (the check used alone: the lane's last values are not its own)
    assert shape._lane(dict(PEEL, w=4.0 + 1e-12)) is None
    assert shape(dict(PEEL, w=4.0 + 1e-12))[1] == scene.params(dict(PEEL, w=4.0 + 1e-12))


def _same_bits(a, b) -> bool:
    return type(a) is type(b) and (a == b if not isinstance(a, float) else a.hex() == b.hex())


def test_a_warm_run_refuses_a_bad_value_as_a_cold_solve(monkeypatch):
    """After a run of warm re-solves (the lane and the compiled checks taken), a value outside a rule's range and one
    outside the parameter's range raise the errors, with the messages, of the plain check."""
    kw = {"intervals": 1, "degree": 8, "error_tol": None}
    start = oe.solve("peel", PEEL, **kw)
    for k in range(12):
        oe.solve("peel", dict(PEEL, f1=-3.0 + 1e-3 + k * 1e-14), method="stationary", start=start, **kw)
    scene = oe.load("peel")
    for bad in (dict(PEEL, w=20.0), dict(PEEL, w=-1.0), dict(PEEL, f1=float("inf"))):
        with pytest.raises(SceneError) as plain:
            values = scene.params(bad)
            scene.check_admissible(values)
        with pytest.raises(SceneError) as warm:
            oe.solve("peel", bad, method="stationary", start=start, **kw)
        assert type(warm.value) is type(plain.value) and str(warm.value) == str(plain.value)
    again = oe.solve("peel", dict(PEEL, f1=-3.0 + 1e-3), method="stationary", start=start, **kw)
    assert again.certificate.kkt_residual <= 1e-10
