"""Scene validation: the keys every table may have, the type and shape of every value, the names
every expression may use (at load), and the numbers the expressions give for parameter values
(at load for the defaults, and at solve time for the values given).

Messages name the place — the file and `table.key` (or `file:line` for an unknown key) — and
what is allowed; a misspelled key or table suggests the near name. To add a table or key,
extend TOP_LEVEL or the key sets below (they are data).
"""

from __future__ import annotations

import difflib
import math
import re
from collections.abc import Iterator
from dataclasses import MISSING, fields
from typing import Any

import numpy as np

from ..errors import ExpressionError, SceneError
from . import expr, quick
from .rod import Rod

# the top-level keys of a scene file: key -> what it holds (`functions` is reserved for scene-level
# functions of arc length; its entries are names that expressions may call)
TOP_LEVEL: dict[str, str] = {
    "name": "string", "title": "string", "parameters": "table", "rod": "table", "phases": "array",
    "anchor": "value", "terms": "array", "admissible": "array", "cases": "array", "boundaries": "table",
    "outputs": "table", "reactions": "table", "functions": "table", "solver": "table",
}
CASE_KEYS = {"label", "kind", "param", "params", "mesh", "reference", "args", "compare", "index"}
REACTION_KEYS = {"basis"}
SOLVER_KEYS = {"scan_first"}
SIDES = ("start", "end")
SPAN_AT = ("X", "Y")
# names an output expression may use besides the parameters and the free boundaries
OUTPUT_NAMES = {"theta0", "thetal", "dtheta0", "dthetal", "X0", "Y0", "Xl", "Yl", "energy"}
EI_SAMPLES = 33  # points at which an EI(s) or κ0(s) that depends on s is checked
SCALE_RANGE = (1e-6, 1e6)  # the rod length and EI the solver is validated for (rescale the units otherwise)
# the bending energy scale EI/ℓ: the solver's tolerances are absolute, validated for EI/ℓ in this range
# (at EI/ℓ = 1e-4 the heavy column's θ(0) is off by 7e-8, at 1e-6 silently; at 1e5 its solve fails)
ENERGY_SCALE = (1e-3, 1e4)
MAX_GROUP = 1e7  # the largest dimensionless load, moment, weight, curvature, angle (P ℓ²/EI, M ℓ/EI, ...)


def _keys(cls, drop: tuple[str, ...] = ()) -> set[str]:
    return {f.name for f in fields(cls)} - set(drop)


def _kinds() -> set[str]:
    from .model import KINDS

    return set(KINDS)


# -- the raw data of a file ----------------------------------------------------------------------
def _line(text: str | None, key: str) -> str:
    """':LINE' of the first line where `key` appears as a key or table header ('' if not found)."""
    if not text:
        return ""
    m = re.search(rf"^[ \t]*(\[\[?[ \t]*)?(\w+\.)*{re.escape(key)}[ \t]*(=|\]|\.)", text, re.MULTILINE)
    return f":{text.count(chr(10), 0, m.start()) + 1}" if m else ""


def _unknown(where: str, text: str | None, table: str, data: dict, known: set[str]) -> None:
    for key in data:
        if key not in known:
            near = difflib.get_close_matches(str(key), sorted(known), n=1, cutoff=0.6)
            hint = f"did you mean {near[0]!r}? " if near else ""
            raise SceneError(f"{where}{_line(text, str(key))}: unknown key {key!r} in {table}; {hint}"
                             f"known: {', '.join(sorted(known))}")


def _is_expr(v: Any) -> bool:
    return isinstance(v, str) or (isinstance(v, (int, float)) and not isinstance(v, bool))


def _table(where: str, place: str, v: Any) -> dict:
    if not isinstance(v, dict):
        raise SceneError(f"{where}: {place} must be a table, got {_short(v)}")
    return v


def _array(where: str, place: str, v: Any) -> list:
    if not isinstance(v, list) or not all(isinstance(e, dict) for e in v):
        raise SceneError(f"{where}: {place} must be an array of tables ([[{place}]]), got {_short(v)}")
    return v


def _short(v: Any) -> str:
    return expr.show(repr(v), 40)[1:-1] if not isinstance(v, str) else expr.show(v, 40)


def check_data(data: dict, where: str, text: str | None = None) -> None:
    """Keys and types of the dictionary form of a scene file (before any object is built)."""
    _table(where, "the scene", data)
    if "phases" not in data or "name" not in data:
        missing = "phases" if "phases" not in data else "name"
        near = difflib.get_close_matches(missing, [str(k) for k in data if k not in TOP_LEVEL], n=1, cutoff=0.6)
        hint = f"; found the unknown key {near[0]!r}: did you mean {missing!r}?" if near else ""
        raise SceneError(f"{where}: malformed scene: no {missing!r} (required){hint}")
    _unknown(where, text, "the scene (top level)", data, set(TOP_LEVEL))
    for key in ("name", "title"):
        if key in data and not isinstance(data[key], str):
            raise SceneError(f"{where}: {key} must be a string, got {_short(data[key])}")
    _check_parameters(where, text, _table(where, "parameters", data.get("parameters", {})))
    rod = _table(where, "rod", data.get("rod", {}))
    _unknown(where, text, "[rod]", rod, _keys(Rod))
    if "gravity" in rod and not (isinstance(rod["gravity"], list) and len(rod["gravity"]) == 2):
        raise SceneError(f"{where}: rod.gravity must be a unit vector [x, y], got {_short(rod['gravity'])}")
    from .model import Phase, Rule, Term

    phases = _array(where, "phases", data["phases"])
    if not phases:
        raise SceneError(f"{where}: phases: a scene needs at least one [[phases]] table")
    for name, cls, keys in (("phases", Phase, None), ("terms", Term, None), ("admissible", Rule, None),
                            ("cases", None, CASE_KEYS)):
        for i, entry in enumerate(_array(where, name, data.get(name, []))):
            _unknown(where, text, f"{name}[{i + 1}]", entry, keys or _keys(cls))
            required = [f.name for f in fields(cls) if f.default is MISSING and f.default_factory is MISSING] if cls \
                else []
            for key in required:
                if key not in entry:
                    raise SceneError(f"{where}: {name}[{i + 1}] needs {key!r}")
    for name in ("boundaries", "outputs"):
        for k, v in _table(where, name, data.get(name, {})).items():
            if not isinstance(v, str):
                raise SceneError(f"{where}: {name}.{k} must be a string, got {_short(v)}")
    _unknown(where, text, "[reactions]", _table(where, "reactions", data.get("reactions", {})), REACTION_KEYS)
    _table(where, "functions", data.get("functions", {}))
    solver = _table(where, "solver", data.get("solver", {}))
    _unknown(where, text, "[solver]", solver, SOLVER_KEYS)
    if not isinstance(solver.get("scan_first", False), bool):
        raise SceneError(f"{where}: solver.scan_first must be true or false, got {_short(solver['scan_first'])}")


def _check_parameters(where: str, text: str | None, params: dict) -> None:
    from .model import ParamSpec

    known = _keys(ParamSpec, ("name",))
    types = {"doc": (str,), "min_open": (bool,), "max_open": (bool,), "optional": (bool,), "choices": (list,),
             "replaces": (list,)}
    for name, spec in params.items():
        place = f"parameters.{name}"
        if not str(name).isidentifier():
            raise SceneError(f"{where}: {place}: a parameter name must be an identifier")
        _table(where, place, spec)
        _unknown(where, text, place, spec, known)
        for key, allowed in types.items():
            if key in spec and (not isinstance(spec[key], allowed) or isinstance(spec[key], bool) != (bool in allowed)):
                raise SceneError(f"{where}: {place}.{key} must be a {allowed[0].__name__}, got {_short(spec[key])}")
        for key in ("min", "max"):
            if key in spec and (isinstance(spec[key], bool) or not isinstance(spec[key], (int, float))
                                or math.isnan(spec[key])):
                raise SceneError(f"{where}: {place}.{key} must be a number, got {_short(spec[key])}")
        for key in ("choices", "replaces"):
            if any(not isinstance(c, str) for c in spec.get(key, [])):
                raise SceneError(f"{where}: {place}.{key} must be a list of strings")
        if "choices" in spec and not spec["choices"]:
            raise SceneError(f"{where}: {place}.choices must not be empty")
        default = spec.get("default")
        if default is not None and not isinstance(default, (int, float, str)) or isinstance(default, bool):
            raise SceneError(f"{where}: {place}.default must be a number or a string, got {_short(default)}")


# -- the Scene: names, shapes, structure -----------------------------------------------------------
def _src(scene) -> str:
    return scene.source or f"scene {scene.name}"


def _entries(value: Any, place: str) -> Iterator[tuple[str, Any]]:
    """The alternatives of a value: itself, or every entry of a `{by = ...}` table (recursively)."""
    if isinstance(value, dict) and "by" in value:
        for key, v in value.items():
            if key != "by":
                yield from _entries(v, f"{place}.{key}")
    else:
        yield place, value


def _sites(scene) -> Iterator[tuple[str, Any, set[str], str]]:
    """(place, value, names it may use, shape) of every expression of a scene; shape 'expr' or 'vec2'."""
    params = set(scene.parameters)
    free = {p.free for p in scene.phases if p.free is not None}
    extra = {fn.name for fn in scene.functions}  # functions of arc length: NAME(s)
    geo = params | free | {"length"} | extra
    rod = scene.rod
    yield "rod.length", rod.length, params | extra, "expr"
    yield "rod.EI", rod.EI, params | {"s", "length"} | extra, "expr"
    yield "rod.kappa0", rod.kappa0, params | {"s", "length"} | extra, "expr?"
    yield "rod.weight", rod.weight, params | {"s", "length"} | extra, "expr?"
    yield "rod.gravity", list(rod.gravity), params | {"length"} | extra, "vec2"
    for i, p in enumerate(scene.phases):
        at = f"phases[{i + 1}]"
        if p.length not in ("remainder", "pins"):
            yield f"{at}.length", p.length, geo, "expr?"
        if p.free is not None:
            for key in ("init", "lower", "upper"):
                yield f"{at}.{key}", getattr(p, key), params | extra, "expr"
        yield f"{at}.angle", p.angle, geo, "expr?"
        yield f"{at}.guess", p.guess, params | {"s"} | extra, "expr?"
    for i, t in enumerate(scene.terms):
        shape = "vec2" if t.kind in ("force", "pin") else "expr"
        yield f"terms[{i + 1}].value", t.value, (params | extra) if t.kind == "pin" else geo, shape
        yield f"terms[{i + 1}].when", t.when, params, "expr?"
    for i, r in enumerate(scene.rules):
        for key in ("min", "max", "when"):
            yield f"admissible[{i + 1}].{key}", getattr(r, key), params | extra, "expr?"
    bounds = {name for name, _ in scene.boundaries}
    for name, text in scene.outputs:
        yield f"outputs.{name}", text, params | free | bounds | OUTPUT_NAMES | extra, "expr"


def _check_site(scene, place: str, value: Any, allowed: set[str], shape: str) -> None:
    if value is None and shape.endswith("?"):
        return
    if shape == "vec2":
        if not (isinstance(value, (list, tuple)) and len(value) == 2):
            raise SceneError(f"{_src(scene)}: {place} must be a vector [x, y] of two expressions, got {_short(value)}")
        for k, c in enumerate(value):
            _check_site(scene, f"{place}[{k + 1}]", c, allowed, "expr")
        return
    if not _is_expr(value):
        raise SceneError(f"{_src(scene)}: {place} must be an expression (a string or a number), got {_short(value)}")
    try:
        used = expr.names(value) if isinstance(value, str) else set()
        if isinstance(value, str):
            expr._compiled(value)
    except ExpressionError as exc:
        raise ExpressionError(f"{_src(scene)}: {place}: {exc}") from None
    unknown = sorted(used - allowed)
    if unknown:
        near = difflib.get_close_matches(unknown[0], sorted(allowed), n=1, cutoff=0.6)
        hint = f" (did you mean {near[0]!r}?)" if near else ""
        raise ExpressionError(f"{_src(scene)}: {place} = {expr.show(value)}: unknown name {unknown[0]!r}{hint}; "
                              f"allowed: {', '.join(sorted(allowed)) or 'numbers only'}")


def _check_by(scene, place: str, value: Any) -> None:
    if not (isinstance(value, dict) and "by" in value):
        if isinstance(value, dict):
            raise SceneError(f"{_src(scene)}: {place} is a table without 'by'; a choice table is "
                             f"{{by = \"PARAMETER\", CHOICE = value, ...}}")
        return
    by = value["by"]
    spec = scene.parameters.get(by) if isinstance(by, str) else None
    if spec is None or spec.choices is None:
        choice = [n for n, s in scene.parameters.items() if s.choices]
        raise SceneError(f"{_src(scene)}: {place}.by = {_short(by)} must name a choice parameter: "
                         f"one of {', '.join(choice) or '(none in this scene)'}")
    keys = set(value) - {"by"}
    extra = sorted(keys - set(spec.choices) - {"unset"})
    missing = [c for c in spec.choices if c not in keys]
    if extra or missing:
        what = f"has no choice {extra[0]!r}" if extra else f"has no entry for {by} = {missing[0]!r}"
        raise SceneError(f"{_src(scene)}: {place} {what}; the choices of {by} are {', '.join(spec.choices)}")
    for key in keys:
        _check_by(scene, f"{place}.{key}", value[key])


def _boundary(scene, place: str, where: Any) -> None:
    names = [p.name for p in scene.phases]
    ok = where in SIDES
    if isinstance(where, str) and where.count(".") == 1:
        phase, side = where.split(".")
        ok = phase in names and side in SIDES
    if not ok:
        raise SceneError(f"{_src(scene)}: {place} = {_short(where)} must be start, end or PHASE.start/PHASE.end "
                         f"with PHASE one of {', '.join(names)}")


def _check_term(scene, i: int, t) -> None:
    place = f"terms[{i + 1}]"
    kinds = sorted(_kinds())
    if t.kind not in kinds:
        near = difflib.get_close_matches(str(t.kind), kinds, n=1, cutoff=0.6)
        hint = f" (did you mean {near[0]!r}?)" if near else ""
        raise SceneError(f"{_src(scene)}: {place}.kind: unknown term kind {t.kind!r}{hint}; expected one of {kinds}")
    for p_at, at in _entries(t.at, f"{place}.at"):
        if t.kind == "pin":
            _boundary(scene, p_at, at)
        elif t.kind == "adhesion":
            if at is not None:
                raise SceneError(f"{_src(scene)}: {p_at}: an adhesion term acts on a phase (phase = ...), "
                                 f"not at a point")
        else:
            allowed = SPAN_AT if t.kind == "span" else SIDES
            if at not in allowed:
                raise SceneError(f"{_src(scene)}: {p_at} = {_short(at)}: a {t.kind} term needs at = "
                                 + " or ".join(repr(a) for a in allowed))
    if t.kind == "adhesion" and t.phase is None:
        raise SceneError(f"{_src(scene)}: {place}: an adhesion term needs phase = the adhered phase's name")
    if t.value is None:
        raise SceneError(f"{_src(scene)}: {place}: a {t.kind} term needs a value")
    for key in ("phase", "when", "name"):
        v = getattr(t, key)
        if v is not None and not isinstance(v, str):
            raise SceneError(f"{_src(scene)}: {place}.{key} must be a string, got {_short(v)}")


def _check_params(scene) -> None:
    for name, spec in scene.parameters.items():
        place = f"{_src(scene)}: parameters.{name}"
        if spec.min > spec.max or (spec.min == spec.max and (spec.min_open or spec.max_open)):
            raise SceneError(f"{place}: the range {spec.range_text()} is empty (min must be below max)")
        for other in spec.replaces:
            if other not in scene.parameters:
                raise SceneError(f"{place}.replaces names an unknown parameter {other!r}")
        if spec.default is None and not spec.optional:
            raise SceneError(f"{place} needs a default (or optional = true)")
        if spec.default is not None:
            try:
                spec.check(spec.default)
            except SceneError as exc:
                raise SceneError(f"{place}.default: {exc}") from None


def check_scene(scene) -> None:
    """Everything about a Scene that can be checked without parameter values, then its numbers for the
    default parameter values (so a constant expression that fails, fails at load)."""
    _check_params(scene)
    for i, t in enumerate(scene.terms):
        _check_term(scene, i, t)
    for i, p in enumerate(scene.phases):
        if not isinstance(p.name, str) or not p.name or "." in p.name or p.name in SIDES:
            raise SceneError(f"{_src(scene)}: phases[{i + 1}].name must be a name without '.' (not start or end), "
                             f"got {_short(p.name)}")
        for key in ("kind", "length", "angle", "guess"):
            _check_by(scene, f"phases[{i + 1}].{key}", getattr(p, key))
        if p.free is not None and not (isinstance(p.free, str) and p.free.isidentifier()):
            raise SceneError(f"{_src(scene)}: phases[{i + 1}].free must be a name, got {_short(p.free)}")
    for i, t in enumerate(scene.terms):
        for key in ("at", "value"):
            _check_by(scene, f"terms[{i + 1}].{key}", getattr(t, key))
    _check_by(scene, "anchor", scene.anchor)
    for place, where in _entries(scene.anchor, "anchor"):
        _boundary(scene, place, where)
    for name, where in scene.boundaries:
        _boundary(scene, f"boundaries.{name}", where)
    for place, value, allowed, shape in _sites(scene):
        for p_alt, alt in _entries(value, place):
            _check_site(scene, p_alt, alt, allowed, shape)
    lengths = [p.length for p in scene.phases]
    if any(p.free is not None or p.length == "pins" for p in scene.phases) and "remainder" not in lengths:
        raise SceneError(f"{_src(scene)}: a scene with a free or 'pins' phase length needs one phase of length "
                         f"'remainder' (the rod length is fixed)")
    try:
        values = scene.params()
    except SceneError as exc:
        raise SceneError(f"{_src(scene)}: parameters: {exc}") from None
    check_values(scene, values)
    for i in range(len(scene.rules)):
        rule_bounds(scene, i, values)


# -- numbers: the expressions evaluated for parameter values ------------------------------------------
def _eval(scene, place: str, text: Any, env: dict[str, Any]) -> Any:
    if type(text) is str:  # the common case at once: a finite float, a bool, a string or None, as evaluate gives it
        value = quick.quick(text, env)
        if value is not quick.SLOW:
            return value
    try:
        return expr.evaluate(text, env)
    except ExpressionError as exc:
        raise ExpressionError(f"{_src(scene)}: {place}: {exc}") from None


def _number(scene, place: str, text: Any, env: dict[str, Any]) -> float:
    v = _eval(scene, place, text, env)
    if isinstance(v, bool) or not isinstance(v, float):
        raise SceneError(f"{_src(scene)}: {place} = {expr.show(text)} is {_short(v)}, not a number")
    return v


def _known(text: Any, env: dict[str, Any]) -> bool:
    """True when the expression uses only names in env (free lengths are known at solve time only)."""
    return not isinstance(text, str) or env.keys() >= expr.names(text)


def _for(values: dict[str, Any]) -> str:
    from ..errors import format_params

    text = format_params(values)
    return f" (for {text})" if text else ""


def check_values(scene, values: dict[str, Any]) -> None:
    """The rod length, EI(s), κ0(s), weight, gravity, the phase lengths and angles and the term values,
    evaluated for these parameter values: finite numbers, positive lengths and stiffness, phases that
    fit in the rod. Raises SceneError (ExpressionError) naming the place."""
    env, ell, ei_min = _rod_part(scene, values)
    _check_phases(scene, values, env, ell)
    _check_terms(scene, values, env, _scales(ell, ei_min))


def _rod_part(scene, values: dict[str, Any]) -> tuple[dict[str, Any], float, float]:
    """The rod's checks (length, EI(s), κ0(s), weight, gravity): (the expressions' environment, ℓ, least EI)."""
    from .model import pick

    env = dict(values)
    rod = scene.rod
    ell = _number(scene, "rod.length", pick(rod.length, values), env)
    if ell <= 0:
        raise SceneError(f"{_src(scene)}: rod.length = {expr.show(rod.length)} = {ell:.6g}: the rod length must be "
                         f"positive{_for(values)}")
    _in_scale(scene, "rod.length", rod.length, ell, "the rod length", values)
    env.setdefault("length", ell)
    if scene.functions:  # functions of arc length, NAME(s), on their coefficients' values
        from .functions import callables

        env.update(callables(scene.functions, env))
    ei_min, _ = _check_stiffness(scene, values, env, ell)
    scales = _scales(ell, ei_min)
    if rod.weight is not None and pick(rod.weight, values) is not None:
        for s in _weight_samples(scene, pick(rod.weight, values), ell):  # a weight varying along s: sampled
            q = _number(scene, "rod.weight", pick(rod.weight, values), dict(env, s=s))
            _group(scene, "rod.weight", rod.weight, q, scales["weight"], "|q| ℓ³/EI", values)
    g = [_number(scene, f"rod.gravity[{k + 1}]", c, env) for k, c in enumerate(rod.gravity)]
    if abs(math.hypot(*g) - 1.0) > 1e-9:
        raise SceneError(f"{_src(scene)}: rod.gravity = [{g[0]:.6g}, {g[1]:.6g}] must be a unit vector{_for(values)}")
    return env, ell, ei_min


# the dimensionless size of each kind of value (its group with ℓ and the least EI), and its symbol
_GROUPS = {"force": "|P| ℓ²/EI", "moment": "|M| ℓ/EI", "adhesion": "|w| ℓ²/EI", "clamp": "|θ|", "span": "|d|/ℓ",
           "pin": "|x|/ℓ", "weight": "|q| ℓ³/EI"}


def _scales(ell: float, ei: float) -> dict[str, float]:
    return {"force": ell**2 / ei, "moment": ell / ei, "adhesion": ell**2 / ei, "clamp": 1.0, "span": 1 / ell,
            "pin": 1 / ell, "weight": ell**3 / ei}


def _group(scene, place: str, text: Any, v: float, scale: float, what: str, values: dict[str, Any]) -> None:
    """Refuse a value whose dimensionless size exceeds MAX_GROUP (the range the solver is validated for)."""
    if abs(v) * scale > MAX_GROUP:
        raise SceneError(f"{_src(scene)}: {place} = {expr.show(text)} = {v:.6g}: its dimensionless size {what} = "
                         f"{abs(v) * scale:.3g} exceeds {MAX_GROUP:g}, the range the solver is validated for"
                         f"{_for(values)}")


def _weight_samples(scene, text: Any, ell: float) -> np.ndarray:
    """Where the weight per length is checked: EI_SAMPLES points of [0, ℓ] if it depends on s, else one."""
    along = {"s"} | {f.name for f in scene.functions}
    return np.linspace(0.0, ell, EI_SAMPLES if isinstance(text, str) and expr.names(text) & along else 1)


def _check_stiffness(scene, values: dict[str, Any], env: dict[str, Any], ell: float) -> tuple[float, float]:
    """EI(s) > 0 within SCALE_RANGE and EI/ℓ within ENERGY_SCALE, κ0(s) bounded, at EI_SAMPLES points of
    [0, ℓ]; returns the least and largest EI."""
    from .model import pick

    rod, seen = scene.rod, []
    texts = (pick(rod.EI, values), pick(rod.kappa0, values) if rod.kappa0 is not None else None)
    # EI(s) and κ0(s) are sampled along the rod; once where neither depends on s (or on a function of s)
    along = {"s"} | {f.name for f in scene.functions}
    varies = any(isinstance(v, str) and expr.names(v) & along for v in texts)
    for s in np.linspace(0.0, ell, EI_SAMPLES if varies else 1):
        e_env = dict(env, s=float(s))
        EI = _number(scene, "rod.EI", pick(rod.EI, values), e_env)
        if EI <= 0:
            where = f" at s = {s:.6g}" if isinstance(rod.EI, str) and "s" in expr.names(rod.EI) else ""
            raise SceneError(f"{_src(scene)}: rod.EI = {expr.show(rod.EI)} = {EI:.6g}{where}: the flexural rigidity "
                             f"must be positive{_for(values)}")
        _in_scale(scene, "rod.EI", rod.EI, EI, "the flexural rigidity", values)
        seen.append(EI)
        if rod.kappa0 is not None:
            k0 = _number(scene, "rod.kappa0", pick(rod.kappa0, values), e_env)
            _group(scene, "rod.kappa0", rod.kappa0, k0, ell, "|κ0| ℓ", values)
    for ei in (min(seen), max(seen)):
        if not ENERGY_SCALE[0] <= ei / ell <= ENERGY_SCALE[1]:
            raise SceneError(f"{_src(scene)}: rod.EI / rod.length = {ei:.6g} / {ell:.6g} = {ei / ell:.3g}: the bending "
                             f"energy scale EI/ℓ must lie in [{ENERGY_SCALE[0]:g}, {ENERGY_SCALE[1]:g}], where the "
                             f"solver's tolerances are validated (choose other units){_for(values)}")
    return min(seen), max(seen)


def _in_scale(scene, place: str, text: Any, v: float, what: str, values: dict[str, Any]) -> None:
    lo, hi = SCALE_RANGE
    if not lo <= v <= hi:
        raise SceneError(f"{_src(scene)}: {place} = {expr.show(text)} = {v:.6g}: {what} must lie in [{lo:g}, {hi:g}], "
                         f"the range the solver is validated for (choose other units){_for(values)}")


def _check_phases(scene, values: dict[str, Any], env: dict[str, Any], ell: float) -> None:
    from .model import pick

    fixed, lower, remainder = 0.0, 0.0, None
    for i, p in enumerate(scene.phases):
        at = f"phases[{i + 1}] ({p.name})"
        kind, length, angle = pick(p.kind, values), pick(p.length, values), pick(p.angle, values)
        if kind not in ("free", "fixed"):
            raise SceneError(f"{_src(scene)}: {at}.kind = {_short(kind)}: expected 'free' or 'fixed'")
        if kind == "fixed" and angle is not None and _known(angle, env):
            v = _number(scene, f"{at}.angle", angle, env)
            _group(scene, f"{at}.angle", angle, v, 1.0, "|θ|", values)
        if length == "remainder":
            remainder = p.name
        elif p.free is not None:
            lo, hi, init = (_number(scene, f"{at}.{k}", getattr(p, k), values) for k in ("lower", "upper", "init"))
            if not 0.0 <= lo < hi <= 1.0 + 1e-12 or not lo <= init <= hi:
                raise SceneError(
                    f"{_src(scene)}: {at}: the free length {p.free} needs 0 <= lower < upper <= 1 and init between "
                    f"them (in units of the rod length), got lower = {lo:.6g}, upper = {hi:.6g}, init = {init:.6g}"
                    f"{_for(values)}")
            lower += lo * ell
        elif length != "pins" and length is not None and _known(length, env):
            L = _number(scene, f"{at}.length", length, env)
            if not 0.0 < L <= ell * (1 + 1e-12):
                raise SceneError(f"{_src(scene)}: {at}.length = {expr.show(length)} = {L:.6g}: a phase length must "
                                 f"be in (0, {ell:.6g}], the rod length{_for(values)}")
            fixed += L
    if remainder is not None and fixed + lower >= ell * (1 - 1e-12):
        raise SceneError(f"{_src(scene)}: the phases leave no length for the 'remainder' phase {remainder}: "
                         f"the other phases take {fixed + lower:.6g} of the rod length {ell:.6g}{_for(values)}")
    only_fixed = all(pick(p.length, values) not in ("remainder", "pins") and p.free is None for p in scene.phases)
    if only_fixed and all(_known(pick(p.length, values), env) for p in scene.phases) and abs(fixed - ell) > 1e-9 * ell:
        raise SceneError(f"{_src(scene)}: the phase lengths sum to {fixed:.10g}, not the rod length {ell:.10g}; "
                         f"give one phase length = 'remainder'{_for(values)}")


def _check_terms(scene, values: dict[str, Any], env: dict[str, Any], scales: dict[str, float],
                 only: int | None = None) -> None:
    """The terms' values: finite, vectors where a vector is due, of a size the solver is validated for (all
    terms, or term `only`)."""
    for i in range(len(scene.terms)) if only is None else (only,):
        _check_term_values(scene, i, values, env, scales)


def _picked(value: Any, values: dict[str, Any]) -> Any:
    """model.pick(value, values), at once where value is not a `{by = ...}` table."""
    if isinstance(value, dict):
        from .model import pick

        return pick(value, values)
    return value


def _value(scene, place: Any, text: Any, env: dict[str, Any], number: bool = True) -> Any:
    """_number(scene, place, text, env) (number) or _eval, the message's place built only where it is needed
    (place: a string or a function giving it)."""
    if type(text) is str:
        v = quick.quick(text, env)
        if type(v) is float if number else v is not quick.SLOW:
            return v
    where = place if isinstance(place, str) else place()
    return _number(scene, where, text, env) if number else _eval(scene, where, text, env)


def _check_term_values(scene, i: int, values: dict[str, Any], env: dict[str, Any], scales: dict[str, float]) -> None:
    """Term i's value: finite, a vector where a vector is due, of a size the solver is validated for."""
    t = scene.terms[i]
    if t.when is not None and not _value(scene, lambda: f"terms[{i + 1}].when", _picked(t.when, values), values,
                                         number=False):
        return
    value = _picked(t.value, values)
    comps = value if isinstance(value, (list, tuple)) else [value]
    if t.kind in ("force", "pin") and len(comps) != 2:
        raise SceneError(f"{_src(scene)}: terms[{i + 1}].value must be a vector [x, y], got {_short(value)}")
    for k, c in enumerate(comps):
        if _known(c, env):
            def where(k=k) -> str:
                return f"terms[{i + 1}].value" + (f"[{k + 1}]" if len(comps) > 1 else "")

            v = _value(scene, where, c, env)
            if t.kind in _GROUPS and abs(v) * scales[t.kind] > MAX_GROUP:  # (a kind without a group: no limit)
                _group(scene, where(), c, v, scales[t.kind], _GROUPS[t.kind], values)


def rule_bounds(scene, i: int, values: dict[str, Any], applies: bool | None = None) -> tuple[float, float] | None:
    """(lower, upper) of admissibility rule i for these values, or None where its `when` is false (applies:
    the `when`'s value where the caller knows it)."""
    rule = scene.rules[i]
    if applies is None and rule.when is not None:
        applies = bool(_value(scene, lambda: f"admissible[{i + 1}].when", _picked(rule.when, values), values,
                              number=False))
    if applies is False:
        return None
    lo = -math.inf if rule.min is None else _value(scene, lambda: f"admissible[{i + 1}].min",
                                                   _picked(rule.min, values), values)
    hi = math.inf if rule.max is None else _value(scene, lambda: f"admissible[{i + 1}].max",
                                                  _picked(rule.max, values), values)
    return lo, hi


def check_rule(scene, i: int, values: dict[str, Any], applies: bool | None = None) -> bool:
    """Raise Inadmissible when admissibility rule i fails for these values (its message names the range);
    False where the rule does not apply (its `when` is false; applies: that value where the caller knows it)."""
    rule, bounds = scene.rules[i], rule_bounds(scene, i, values, applies)
    v = values[rule.param]
    if bounds is None:
        return False
    if v is None:
        return True
    lo, hi = bounds
    if lo < v < hi if rule.open else lo <= v <= hi:
        return True
    from ..errors import Inadmissible
    from .model import _fmt

    others = ", ".join(
        f"{k} = {_fmt(x) if isinstance(x, float) else x}"
        for k, x in values.items()
        if k != rule.param and x is not None
    )
    brackets = "()" if rule.open else "[]"
    exc = Inadmissible(
        f"no equilibrium: {rule.param} = {_fmt(v)} is outside the admissible range "
        f"{brackets[0]}{_fmt(lo)}, {_fmt(hi)}{brackets[1]} for {others}" + (f" ({rule.why})" if rule.why else "")
    )
    exc.why = rule.why or f"the admissible range of {rule.param}"
    raise exc


# -- many value dicts of one scene: each part re-checked only where the names it reads changed --------------
def _names_of(value: Any) -> frozenset[str] | None:
    """The parameter names an expression (or a `{by = ...}` table, a vector of them) reads; None: unknown."""
    if value is None or isinstance(value, (bool, int, float)):
        return frozenset()
    if isinstance(value, str):
        try:
            return expr.names(value)
        except (ExpressionError, SyntaxError, ValueError):
            return None
    if isinstance(value, dict):
        parts = [frozenset([value["by"]])] if "by" in value else []
        parts += [_names_of(v) for k, v in value.items() if k != "by"]
    elif isinstance(value, (list, tuple)):
        parts = [_names_of(v) for v in value]
    else:
        return None
    return None if any(p is None for p in parts) else frozenset().union(*parts)


def _union(*parts: frozenset[str] | None) -> frozenset[str] | None:
    return None if any(p is None for p in parts) else frozenset().union(*parts)


def _same(a: Any, b: Any) -> bool:
    """a and b are the same value for an expression (type, value and the sign of a zero)."""
    if a is b:
        return True
    if type(a) is not type(b) or a != b:
        return False
    return not isinstance(a, float) or math.copysign(1.0, a) == math.copysign(1.0, b)


def _rule_function(rule) -> Any:
    """check_rule(scene, i, values, known) compiled (scene/quick.py): True where the rule applies and passes, False
    where it does not apply, None where check_rule must decide (an error to raise, a value to refuse or convert);
    None where it does not compile."""
    when = quick.when_source(rule.when)
    if when is None:
        return None
    lo = "-_INF" if rule.min is None else quick.source(rule.min, "v")
    hi = "_INF" if rule.max is None else quick.source(rule.max, "v")
    if lo is None or hi is None:
        return None
    body = ["try:"]
    if rule.when is not None:
        body += ["    if known is None:", f"        known = {when}", "        if type(known) is not bool:",
                 "            return None"]
    finite = [f"{b} - {b} != 0.0" for b, text in (("lo", rule.min), ("hi", rule.max)) if text is not None]
    body += ["    if known is False:", "        return False", f"    lo = {lo}", f"    hi = {hi}",
             f"    x = v[{rule.param!r}]", "except Exception:", "    return None",
             " or ".join(["if type(lo) is not float", "type(hi) is not float", *finite]) + ":", "    return None",
             "if x is None:", "    return True", "if type(x) is not float:", "    return None",
             f"return True if {'lo < x < hi' if rule.open else 'lo <= x <= hi'} else None"]
    return quick.function("rule", "v, known", body)


def _term_function(term) -> Any:
    """_check_term_values compiled (scene/quick.py): True where the term's values pass, False where the plain check
    must run; None where it does not compile."""
    when = quick.when_source(term.when)
    if when is None:
        return None
    comps = list(term.value) if isinstance(term.value, (list, tuple)) else [term.value]
    if term.kind in ("force", "pin") and len(comps) != 2:
        return None
    group, body, reads = term.kind in _GROUPS, ["try:"], {}
    if term.when is not None:
        body += [f"    w = {when}", "    if type(w) is not bool:", "        return False", "    if not w:",
                 "        return True"]
    if group:
        body += [f"    sc = scales[{term.kind!r}]"]
    for k, c in enumerate(comps):
        src, names = quick.source(c, "e"), quick.names(c)
        if src is None or names is None:
            return None
        reads[f"_N{k}"] = names
        body += [f"    if e.keys() >= _N{k}:", f"        x = {src}",  # (validate._known)
                 "        if type(x) is not float or x - x != 0.0:", "            return False"]
        if group:
            body += ["        if _abs(x) * sc > _MAX:", "            return False"]
    body += ["except Exception:", "    return False", "return True"]
    return quick.function("term", "v, e, scales", body, _MAX=MAX_GROUP, **reads)


QUICK_AFTER = 2  # the check of a ValuesCheck (and the request of a Plan, solvers/request.py) from which its parts
# run compiled


def _rule_never(values: dict[str, Any], known: bool | None) -> None:
    return None


def _term_never(values: dict[str, Any], env: dict[str, Any], scales: dict[str, float]) -> bool:
    return False


class ValuesCheck:
    """`scene.check_admissible(values)` for a run of value dicts of one scene (a batch, a sweep): the same checks,
    in the same order, with the same messages, but a part (the rod, the phases, each term, each rule) whose
    names all hold the same values as at the last passing check is not evaluated again (it would pass again:
    every part is a function of the names it reads). Not thread-safe: one per batch."""

    def __init__(self, scene) -> None:
        rod = scene.rod
        self.scene = scene
        rod_deps = None if scene.functions else _union(
            *(_names_of(v) for v in (rod.length, rod.EI, rod.kappa0, rod.weight, rod.gravity)))
        self.rod = rod_deps
        self.phases = _union(rod_deps, *(_names_of(getattr(p, k)) for p in scene.phases
                                         for k in ("kind", "length", "angle", "lower", "upper", "init")))
        self.terms = [_union(rod_deps, _names_of(t.when), _names_of(t.value)) for t in scene.terms]
        self.rules = [_union(frozenset([r.param]), _names_of(r.when), _names_of(r.min), _names_of(r.max))
                      for r in scene.rules]
        self.whens = [_names_of(r.when) for r in scene.rules]
        self._off = [False] * len(scene.rules)  # the rules whose `when` was false at the last passing check
        self._last: dict[str, Any] | None = None
        self._rod: tuple[float, float] | None = None  # (ℓ, least EI) at the last passing check
        self._scales: tuple | None = None  # (ℓ, least EI, _scales(ℓ, least EI)) of the last check that made them
        self.changed: set[str] | None = None  # the names changed at the last passing check (None: all)
        # the terms' and rules' checks compiled (scene/quick.py), where they compile, from the QUICK_AFTER-th check
        # on (compiling them costs ~4-7 ms, more than a few plain checks: a single solve does not pay for it)
        self._fast, self._calls = not quick.clash(scene), 0
        self._quick_terms = [_term_never] * len(scene.terms)
        self._quick_rules = [_rule_never] * len(scene.rules)
        # the parts (0 the rod, 1 the phases, 2.. the terms, then the rules) each name is read by, and those
        # whose names are unknown (re-checked always)
        parts = [self.rod, self.phases, *self.terms, *self.rules]
        self._always = frozenset(j for j, deps in enumerate(parts) if deps is None)
        self._users: dict[str, frozenset[int]] = {}
        self._schedules: dict[frozenset[str] | None, tuple] = {}
        for name in frozenset().union(*(deps for deps in parts if deps is not None)):
            self._users[name] = frozenset(j for j, deps in enumerate(parts) if deps is not None and name in deps)

    def _changed(self, values: dict[str, Any]) -> set[str] | None:
        """The names whose values differ from the last passing check's (None: all, where the names differ)."""
        last = self._last
        if last is None or values.keys() != last.keys():
            return None
        changed = set()
        for k, v in values.items():
            w = last[k]
            if v is not w and not _same(v, w):
                changed.add(k)
        return changed

    def _redo(self, deps: frozenset[str] | None, changed: set[str] | None) -> bool:
        return changed is None or deps is None or not changed.isdisjoint(deps)

    def _schedule(self, changed: set[str] | None) -> tuple:
        """What to check again for these changed names (None: all): (the rod?, the phases?, the terms, the rules
        each with whether its `when` is evaluated again), kept per set of names (a run changes the same few)."""
        key = None if changed is None else frozenset(changed)
        hit = self._schedules.get(key)
        if hit is None:
            parts = range(2 + len(self.terms) + len(self.rules)) if changed is None else \
                self._always.union(*(self._users.get(k, ()) for k in changed))
            nt = len(self.terms)
            rules = tuple((i, self._redo(self.whens[i], changed)) for i in range(len(self.rules))
                          if 2 + nt + i in parts)
            hit = (0 in parts, 1 in parts, tuple(i for i in range(nt) if 2 + i in parts), rules)
            if len(self._schedules) >= 64:
                self._schedules.clear()
            self._schedules[key] = hit
        return hit

    def _compile(self) -> None:
        """The compiled checks of the terms and rules (the plain ones where they do not compile)."""
        scene = self.scene
        self._quick_terms = [_term_function(t) or _term_never for t in scene.terms]
        self._quick_rules = [_rule_function(r) or _rule_never for r in scene.rules]

    def __call__(self, values: dict[str, Any]) -> None:
        """Raise as scene.check_admissible(values) would (SceneError, ExpressionError, Inadmissible)."""
        self.checked(values, self._changed(values))

    def checked(self, values: dict[str, Any], changed: set[str] | None) -> None:
        """__call__ with the names changed since the last passing check known (what _changed(values) returns: the
        caller's promise)."""
        self._calls += 1
        if self._calls == QUICK_AFTER and self._fast:
            self._compile()
        scene = self.scene
        if changed is not None and not changed:
            self.changed = changed
            return  # the values of the last passing check: every part passes again
        rod, phases, terms, rules = self._schedule(changed)
        if rod:
            env, ell, ei_min = _rod_part(scene, values)
        else:
            (ell, ei_min), env = self._rod, dict(values)
            env.setdefault("length", ell)
        if phases:
            _check_phases(scene, values, env, ell)
        scales = None
        if terms:  # (the same ℓ and least EI as at the last check: the same scales, read only)
            kept = self._scales
            scales = kept[2] if kept is not None and kept[0] == ell and kept[1] == ei_min else None
            if scales is None:
                scales = _scales(ell, ei_min)
                self._scales = (ell, ei_min, scales)
        for i in terms:
            if not self._quick_terms[i](values, env, scales):
                _check_term_values(scene, i, values, env, scales)
        off = list(self._off)
        for i, when in rules:  # a rule's `when` keeps its value while the names it reads hold
            known = None if when else not off[i]
            if known is not False:
                passed = self._quick_rules[i](values, known)
                off[i] = not (check_rule(scene, i, values, known) if passed is None else passed)
        self._last, self._rod, self._off, self.changed = dict(values), (ell, ei_min), off, changed
