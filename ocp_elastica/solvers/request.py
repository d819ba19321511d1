"""A solve request resolved into (scene, validated values, structure, NLP), every check made, cheaply for a run of
requests of one shape (a warm re-solve, a sweep, a continuation: one scene, mesh, `vary` and transcription, new
parameter values each time).

What depends on the shape alone (the checked mesh, the checked `vary`) is worked out once per thread (a `Plan`);
each request then checks its values (Scene.params, then a ValuesCheck: the parts of the scene whose names changed
since the last passing request are checked again, with the same messages) and finds its structure by the
decisions that fix it (`Plan.decisions`: those structure.configure makes from the values — the choices and unset
parameters, every term's `when`, whether a load or the weight vanishes), each decision made again only where a name
it reads changed. The NLP is looked up in the NLP cache every time (its clearing or eviction is seen).
A request whose shape is not hashable (a mesh with array breaks, a generator of names) or fails its checks (a bad
mesh, an unknown name in `vary`) takes driver._resolve_plain, which raises the plain errors in their order.
"""

from __future__ import annotations

import threading
from typing import Any

from ..formulation.structure import Structure, _check_vary, _depends, _num, configure
from ..limits import check_mesh
from ..nlp import NLP
from ..scene import expr, quick
from ..scene.model import Scene, pick
from ..scene.validate import QUICK_AFTER, ValuesCheck, _names_of, _same
from ..transcription.radau import Mesh
from .cache import get_nlp, nlp_key

PLANS_KEPT = 16  # plans kept per thread (one per request shape)
STRUCTURES_KEPT = 32  # structures kept per plan (one per pattern of decisions)
_PLANS = threading.local()  # per thread: {shape key: Plan} (a Plan's ValuesCheck holds state)
_EPOCH = [0]  # plans of an earlier epoch are not used (forget)


def forget() -> None:
    """Forget every thread's plans (cache.clear_cache: a cold solve validates and configures again)."""
    _EPOCH[0] += 1


class Plan:
    """What requests of one shape share: the scene, the checked mesh and `vary`, a ValuesCheck, and the structures
    met, by their decisions. Not thread-safe (one per thread: `plan`)."""

    def __init__(self, scene: Scene, intervals: int, degree: int, mesh: Mesh | None, vary, transcription: str | None):
        mesh = check_mesh(mesh or Mesh.uniform(intervals, degree))
        if transcription is not None and transcription != mesh.family:  # the scheme on that mesh
            mesh = Mesh(mesh.breaks, mesh.degree, transcription)
        self.scene, self.mesh, self.vary = scene, mesh, _check_vary(scene, vary)
        self.check = ValuesCheck(scene)
        self.reads = [_names_of(t.when if t.kind not in ("force", "moment") else [t.when, t.value])
                      for t in scene.terms] + [_names_of(scene.rod.weight)]  # the names each decision reads
        # the decisions compiled (scene/quick.py), where they compile, from the QUICK_AFTER-th request on (a single
        # solve does not pay for compiling them)
        self._fast, self._calls = not quick.clash(scene), 0
        self.quick = [_slow] * (len(scene.terms) + 1)
        self._last: tuple | None = None  # (the values' kinds, the decisions, {name: kind}, the key) of the last request
        self._schedules: dict[frozenset[str], tuple[int, ...]] = {}
        self._structures: dict[tuple, tuple[Structure, tuple]] = {}
        self._key: tuple | None = None  # the decisions of the last request (the tuple `decisions` returned) ...
        self._hit: tuple | None = None  # ... and its (structure, NLP cache key)
        # Plan._lane: (the parameters given, the ValuesCheck's values) of the last request that passed the check, each
        # parameter's test of a float that its check returns as it is, the parameters that replace others
        self._given: tuple | None = None
        self._passes = {name: spec.passes() for name, spec in scene.parameters.items()}
        self._replacing = frozenset(name for name, spec in scene.parameters.items() if spec.replaces)
        self.epoch = _EPOCH[0]

    def _compile(self) -> None:
        scene = self.scene
        self.quick = [_decision_function(t, self.vary) or _slow for t in scene.terms]
        self.quick.append(_weight_function(scene.rod.weight, self.vary) or _slow)

    def __call__(self, params: dict | None) -> tuple[Scene, dict, Structure, NLP]:
        """(scene, validated values, structure, NLP) of a request with these parameters."""
        self._calls += 1
        if self._calls == QUICK_AFTER and self._fast:
            self._compile()
        scene, check = self.scene, self.check
        lane = self._lane(params)
        if lane is not None:
            values, changed = lane
            check.checked(values, changed)
        else:
            values = scene.params(params)
            check(values)
        self._given = (dict(params), check._last) if type(params) is dict else None
        key = self.decisions(values, check.changed)
        if key is not None and key is self._key:  # (the decisions of the last request: its structure)
            hit = self._hit
        else:
            hit = self._structures.get(key) if key is not None else None
        if hit is None:
            structure = configure(scene, values, self.vary)
            hit = (structure, nlp_key(structure, self.mesh))
            if key is not None:
                if len(self._structures) >= STRUCTURES_KEPT:
                    self._structures.clear()
                self._structures[key] = hit
        self._key, self._hit = key, hit
        return scene, values, hit[0], get_nlp(hit[0], self.mesh, hit[1])

    def _lane(self, params: Any) -> tuple[dict[str, Any], set[str]] | None:
        """(values, the names changed) of a request that gives the same names as the last one that passed the
        check, each with the same value (the same immutable object) or a float its parameter accepts as it is
        (ParamSpec.passes: check returns it) and that replaces no other: scene.params(params) is then the last
        values with those replaced, and the names changed (ValuesCheck._changed's) among them. None for any other
        request (scene.params then reads it, with its errors)."""
        last = self._given
        if last is None or type(params) is not dict:
            return None
        given, prev = last
        if prev is not self.check._last or len(params) != len(given):
            return None
        values, changed = None, set()
        for name, v in params.items():
            w = given.get(name, _ABSENT)
            if v is w and (type(v) is float or type(v) in _IMMUTABLE):
                continue
            if w is _ABSENT or type(v) is not float or name in self._replacing:
                return None
            ok = self._passes[name]
            if ok is None or not ok(v):
                return None
            if values is None:
                values = dict(prev)
            values[name] = v
            if v is not prev[name] and not _same(v, prev[name]):
                changed.add(name)
        return (dict(prev) if values is None else values), changed

    def decisions(self, values: dict[str, Any], changed: set[str] | None) -> tuple | None:
        """What structure.configure decides from these values: the kind of every value (None, a choice, a
        number), whether each term applies (its `when`; a load: and is not exactly zero, unless varied), whether
        the weight is kept; those whose names did not change (`changed`: since the last request) kept. None where
        a decision fails to evaluate (configure then raises, or decides, itself)."""
        last = self._last if changed is not None else None
        if last is not None and not changed and last[3] is not None:
            return last[3]  # (no name changed: the decisions and kinds of the last request)
        out = list(last[1]) if last is not None else [None] * len(self.reads)
        same = last is not None  # (every decision as at the last request)
        try:
            for j in range(len(self.reads)) if last is None else self._redo(changed):
                made = self.quick[j](values)
                made = self._decide(j, values) if made is quick.SLOW else made
                if made is not out[j]:  # (decisions are True, False or None: the same objects where equal)
                    same = False
                out[j] = made
        except Exception:  # noqa: BLE001 - (configure's own error, raised by configure itself)
            self._last = None
            return None
        kinds = last[0] if last is not None else None
        if kinds is not None:
            kind = last[2]
            for k in changed:  # (the kinds of the names that did not change are the same)
                if _kind(values[k]) != kind[k]:
                    kinds = None
                    break
        if kinds is None:
            kind = {k: _kind(v) for k, v in values.items()}
            kinds = tuple(kind.values())
        elif same and kinds is last[0] and last[3] is not None:
            self._last = (kinds, out, kind, last[3])
            return last[3]  # (the very tuple returned for the last request: Plan.__call__ knows its structure)
        key = (kinds, tuple(out))
        self._last = (kinds, out, kind, key)
        return key

    def _redo(self, changed: set[str]) -> tuple[int, ...]:
        """The decisions that read a changed name (or unknown names), kept per set of names."""
        key = frozenset(changed)
        hit = self._schedules.get(key)
        if hit is None:
            hit = tuple(j for j, reads in enumerate(self.reads) if reads is None or not changed.isdisjoint(reads))
            if len(self._schedules) >= 64:
                self._schedules.clear()
            self._schedules[key] = hit
        return hit

    def _decide(self, j: int, values: dict[str, Any]) -> Any:
        """Decision j, as structure._configure makes it: term j applies (True / False), or the weight (the last):
        None where there is none, else whether it is dropped."""
        scene = self.scene
        if j == len(scene.terms):
            w = pick(scene.rod.weight, values)
            return None if w is None else bool(expr.is_zero(_num(w, values)) and not _depends(w, self.vary))
        t = scene.terms[j]
        if t.when is not None and not expr.evaluate(pick(t.when, values), values):
            return False
        if t.kind in ("force", "moment"):
            value = pick(t.value, values)
            numeric = {k: v for k, v in values.items() if v is not None}
            return not (expr.is_zero(_num(value, numeric)) and not _depends(value, self.vary))
        return True


_ABSENT = object()  # (Plan._lane: a name the last request did not give)
_IMMUTABLE = frozenset({float, int, str, bool, type(None)})  # (the same object: the same value)


def _kind(v: Any) -> Any:
    """What structure.configure reads of a value beyond the decisions: None, a choice (its string), or its type."""
    return v if v is None or isinstance(v, str) else type(v)


def _decision_function(t, vary: frozenset[str]) -> Any:
    """Plan._decide for term t compiled (scene/quick.py): True / False, or quick.SLOW where Plan._decide must decide;
    None where it does not compile."""
    when = quick.when_source(t.when)
    if when is None:
        return None
    body = ["try:"]
    if t.when is not None:
        body += [f"    w = {when}", "    if type(w) is not bool:", "        return _SLOW", "    if not w:",
                 "        return False"]
    if t.kind in ("force", "moment"):
        if isinstance(t.value, dict):
            return None
        comps = list(t.value) if isinstance(t.value, (list, tuple)) else [t.value]
        srcs, names = [quick.source(c, "v") for c in comps], [quick.names(c) for c in comps]
        if None in srcs or None in names:
            return None
        for name in sorted(frozenset().union(*names)):  # (the plain route evaluates without the unset names)
            body += [f"    if v[{name!r}] is None:", "        return _SLOW"]
        for k, src in enumerate(srcs):
            body += [f"    x{k} = {src}", f"    if type(x{k}) is not float or x{k} - x{k} != 0.0:",
                     "        return _SLOW"]
        zero = " and ".join(f"x{k} == 0.0" for k in range(len(srcs)))
        body += [f"    return not ({zero} and not {_depends(t.value, vary)})"]
    else:
        body += ["    return True"]
    body += ["except Exception:", "    return _SLOW"]
    return quick.function("decide", "v", body)


def _weight_function(weight: Any, vary: frozenset[str]) -> Any:
    """Plan._decide for the weight compiled: None (no weight), whether it is dropped, or quick.SLOW; None where it
    does not compile."""
    if weight is None:
        return quick.function("decide", "v", ["return None"])
    src = None if isinstance(weight, dict) else quick.source(weight, "v")
    if src is None:
        return None
    return quick.function("decide", "v", ["try:", f"    x = {src}", "except Exception:", "    return _SLOW",
                                          "if type(x) is not float or x - x != 0.0:", "    return _SLOW",
                                          f"return bool(x == 0.0 and not {_depends(weight, vary)})"])


def _slow(values: dict[str, Any]) -> Any:
    return quick.SLOW


def plan(scene: Scene, intervals, degree, mesh, vary, transcription) -> Plan | None:
    """This thread's Plan for requests of this shape, None where the shape is not hashable or fails its checks."""
    last = getattr(_PLANS, "last", None)  # (the arguments of the last request, its plan): a run repeats them
    if (last is not None and last[0] is scene and last[1] is intervals and last[2] is degree and last[3] is mesh
            and last[4] is vary and last[5] is transcription and last[6].epoch == _EPOCH[0]):
        return last[6]
    if not isinstance(vary, str | tuple | frozenset | set | list):
        return None
    try:
        key = (id(scene), type(intervals), intervals, type(degree), degree, mesh,
               frozenset((vary,) if isinstance(vary, str) else vary), transcription)
        hash(key)
    except TypeError:
        return None
    kept = getattr(_PLANS, "kept", None)
    if kept is None:
        kept = _PLANS.kept = {}
    hit = kept.get(key)
    if hit is None or hit.scene is not scene or hit.epoch != _EPOCH[0]:
        try:
            hit = Plan(scene, intervals, degree, mesh, vary, transcription)
        except Exception:  # noqa: BLE001 - (a bad mesh, vary or scene: the plain path raises its error, in its order)
            return None
        if len(kept) >= PLANS_KEPT:
            kept.clear()
        kept[key] = hit
    if isinstance(vary, str | tuple | frozenset) and all(isinstance(v, str) for v in vary):  # (immutable)
        _PLANS.last = (scene, intervals, degree, mesh, vary, transcription, hit)
    return hit
