"""Quick evaluations of a scene's expressions for what every request re-checks (scene/validate.py ValuesCheck, the
structure's decisions in solvers/request.py): each expression's code compiled once (expr._compiled) and run with
no wrapper, its answer trusted only where the plain route (expr.evaluate and the checks around it) would give the
same answer without a word: a finite float, a bool, a string, None. Anywhere else (an error to raise, a value to
convert or refuse) the caller takes the plain route, which evaluates the same code on the same names: the same
value, or its error with its message.
"""

from __future__ import annotations

import ast
import copy
import math
from typing import Any

from ..errors import ExpressionError
from . import expr

SLOW = object()  # quick()'s answer where the plain route must decide
MAX_CODES = 4096  # expression texts whose code is kept (beyond: the plain route, which has its own cache)
_CODES: dict[str, Any] = {}  # expression text -> its code, or None where it does not compile


def _numeric(num, plain):
    """expr's function `plain` (numeric or symbolic by its arguments), at once for float arguments: float(num(…)),
    what `plain` computes for them."""

    def fn(*args):
        for a in args:
            if type(a) is not float:
                return plain(*args)
        return float(num(*args))

    def fn1(a, *rest):  # (one argument, the common case: no loop)
        if rest or type(a) is not float:
            return fn(a, *rest)
        return float(num(a))

    return fn1


_NAMESPACE = dict(expr._NAMESPACE)
_NAMESPACE.update({name: _numeric(num, expr._NAMESPACE[name]) for name, (num, _) in expr._FUNCS.items()})


def code(text: str) -> Any:
    """The compiled code of an expression text (expr._compiled), None where it does not compile (or beyond
    MAX_CODES texts)."""
    hit = _CODES.get(text, SLOW)
    if hit is SLOW:
        if len(_CODES) >= MAX_CODES:
            return None
        try:
            hit = expr._compiled(text)
        except ExpressionError:
            hit = None
        _CODES[text] = hit
    return hit


def run(compiled: Any, env: dict[str, Any]) -> Any:
    """The value of compiled code with the names in env where it is one expr.evaluate returns as it is (a finite
    float, a bool, a string, None), else SLOW (an error, a value evaluate converts or refuses)."""
    try:
        value = eval(compiled, _NAMESPACE, env)  # noqa: S307 - the syntax is whitelisted by expr._compiled
    except Exception:  # noqa: BLE001 - (evaluate's error, from the same evaluation)
        return SLOW
    kind = type(value)
    if (kind is float and value - value == 0.0) or kind is bool or kind is str or value is None:
        return value
    return SLOW


def quick(text: str, env: dict[str, Any]) -> Any:
    """expr.evaluate(text, env) where it returns its value as it is, else SLOW."""
    compiled = code(text)
    return SLOW if compiled is None else run(compiled, env)


def site(value: Any) -> tuple[Any, float | None] | None:
    """How a number site (an expression or a number) evaluates quickly: (code, None), (None, the number as a
    float), or None where it does not (a `{by = ...}` table, a non-finite number, a bool, text that does not
    compile)."""
    if isinstance(value, str):
        compiled = code(value)
        return None if compiled is None else (compiled, None)
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        v = float(value)
        return (None, v) if v - v == 0.0 else None
    return None


def number(where: tuple[Any, float | None], env: dict[str, Any]) -> Any:
    """A site's value (a finite float), else SLOW."""
    compiled, v = where
    if compiled is None:
        return v
    v = run(compiled, env)
    return v if type(v) is float else SLOW


def names(value: Any) -> frozenset[str] | None:
    """The names a number site reads (none for a number), None where unknown."""
    if isinstance(value, str):
        try:
            return expr.names(value)
        except (ExpressionError, SyntaxError, ValueError):
            return None
    return frozenset()


# -- checks and decisions compiled as Python functions: one call per part, its expressions inlined ---------------
RESERVED = frozenset(expr._NAMESPACE) | frozenset(expr._CONSTS) | frozenset(expr._FUNCS)


class _Reads(ast.NodeTransformer):
    """Every free name of an expression read from the dict named `store` (store['name'])."""

    def __init__(self, names: frozenset[str], store: str):
        self.names, self.store = names, store

    def visit_Name(self, node: ast.Name) -> ast.AST:
        if node.id not in self.names:
            return node
        return ast.copy_location(ast.Subscript(value=ast.Name(self.store, ast.Load()), slice=ast.Constant(node.id),
                                               ctx=ast.Load()), node)


def source(value: Any, store: str) -> str | None:
    """Python source of a number site (an expression or a number) that computes what its code (expr._compiled)
    computes — the same syntax tree, integer literals as floats — reading its names from the dict `store`; None
    where it is not quick (see `site`, or a name the namespace also defines)."""
    where = site(value)
    if where is None:
        return None
    if where[0] is None:
        return repr(where[1])
    tree = copy.deepcopy(expr.parse(value))
    used = expr.names(value)
    if used & RESERVED:
        return None
    tree = expr._Floats(value).visit(tree)
    tree = ast.fix_missing_locations(_Reads(used, store).visit(tree))
    return f"({ast.unparse(tree.body)})"


def when_source(when: Any) -> str | None:
    """Python source of a part's `when` reading the dict `v`: "" where there is none, None where it is not
    quick (a `when` that is not an expression text, or one that does not compile)."""
    if when is None:
        return ""
    return source(when, "v") if isinstance(when, str) else None


def clash(scene) -> bool:
    """True where a name of the scene's values (a parameter, `length`, a function of arc length) is also one of the
    namespace's: there an expression's code reads the value where compiled source would read the namespace."""
    own = set(scene.parameters) | {"length", "s"} | {f.name for f in scene.functions}
    return not RESERVED.isdisjoint(own)


def function(name: str, args: str, body: list[str], **constants: Any) -> Any:
    """The Python function `def name(args): body` (body: its lines), in the quick namespace with `constants`."""
    text = f"def {name}({args}):\n" + "".join(f"    {line}\n" for line in body)
    space = dict(_NAMESPACE, _SLOW=SLOW, _INF=math.inf, **constants)
    # the builtins the checks around the expressions use (an expression's own names come from its dict or the
    # namespace: its free names are read from `store`, the rest are the namespace's)
    space["__builtins__"] = {"type": type, "float": float, "bool": bool, "Exception": Exception, "_abs": abs}
    exec(compile(text, f"<quick {name}>", "exec"), space)  # noqa: S102 - text built from whitelisted syntax trees
    return space[name]
