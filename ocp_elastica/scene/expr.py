"""A small, safe, bounded expression language for scene files.

Expressions are Python syntax restricted to numbers, strings, names, arithmetic,
comparisons, `x if c else y`, `and`/`or`/`not` and calls of the functions below.
They evaluate to floats (for admissibility rules) or to CasADi SX (inside the NLP).

Every evaluation is bounded (a scene file is something users share): the text is at most
MAX_CHARS characters, its syntax tree at most MAX_NODES nodes and MAX_DEPTH levels deep,
integer literals are read as floats (so `9**9**9` overflows at once instead of computing
a huge integer, and a string or list cannot be repeated), and arithmetic failures
(division by zero, overflow, a math domain error, a non-finite or complex result) are an
ExpressionError naming the expression.
"""

from __future__ import annotations

import ast
import math
from functools import lru_cache
from typing import Any

import casadi as ca
import numpy as np

from ..errors import ExpressionError

MAX_CHARS = 1000  # characters of one expression
MAX_NODES = 400  # nodes of its syntax tree
MAX_DEPTH = 40  # nesting depth of its syntax tree

_FUNCS = {
    "sin": (math.sin, ca.sin),
    "cos": (math.cos, ca.cos),
    "tan": (math.tan, ca.tan),
    "exp": (math.exp, ca.exp),
    "log": (math.log, ca.log),
    "sqrt": (math.sqrt, ca.sqrt),
    "abs": (abs, ca.fabs),
    "atan2": (math.atan2, ca.atan2),
    "asin": (math.asin, ca.asin),
    "acos": (math.acos, ca.acos),
    "min": (min, ca.fmin),
    "max": (max, ca.fmax),
}
_CONSTS = {"pi": math.pi, "None": None, "True": True, "False": False}


def show(text: Any, limit: int = 60) -> str:
    """`text` quoted for a one-line message: newlines escaped, cut to `limit` characters."""
    s = str(text)
    cut = s if len(s) <= limit else s[:limit] + f"… ({len(s)} characters)"
    return repr(cut)


@lru_cache(maxsize=1024)
def parse(text: str) -> ast.Expression:
    """The syntax tree of `text`, within the size and depth limits."""
    return _parsed(text)[0]


@lru_cache(maxsize=1024)
def _parsed(text: str) -> tuple[ast.Expression, frozenset[str], list | None]:
    """(parse(text), names(text), the integer literals as floats (_compiled's, None where its checks refuse a node)):
    collected by the one walk that checks the size."""
    text = str(text).strip()
    if len(text) > MAX_CHARS:
        raise ExpressionError(f"expression {show(text)} is too long: at most {MAX_CHARS} characters")
    try:
        tree = ast.parse(text, mode="eval")
    except SyntaxError as exc:
        raise ExpressionError(f"cannot parse expression {show(text)}: {exc.msg}") from None
    except (RecursionError, MemoryError, ValueError):
        raise ExpressionError(f"expression {show(text)} is nested too deeply: at most {MAX_DEPTH} levels") from None
    return (tree, *_check_size(tree, text))


def _check_size(tree: ast.AST, text: str) -> tuple[frozenset[str], list | None]:
    """(the free names of the tree, as `names`; the integer literals as floats, as `_screen`); ExpressionError beyond
    the size or depth limits."""
    count, stack, found, numbers = 0, [(tree, 0)], set(), []
    while stack:
        node, depth = stack.pop()
        count += 1
        if count > MAX_NODES:
            raise ExpressionError(f"expression {show(text)} is too large: at most {MAX_NODES} syntax nodes")
        if depth > MAX_DEPTH:
            raise ExpressionError(f"expression {show(text)} is nested too deeply: at most {MAX_DEPTH} levels")
        if isinstance(node, ast.Name):
            found.add(node.id)
        if numbers is not None:
            numbers = _screen(node, numbers)
        stack.extend((child, depth + 1) for child in ast.iter_child_nodes(node))
    return frozenset(n for n in found if n not in _FUNCS and n not in _CONSTS), numbers


def _screen(node: ast.AST, numbers: list) -> list | None:
    """`numbers` with (node, its value as a float) appended for an integer literal; None where _compiled's whitelist
    or _Floats refuses the node (then _compiled takes its checking walk, for the message)."""
    if not isinstance(node, _ALLOWED):
        return None
    if isinstance(node, ast.Call) and (not isinstance(node.func, ast.Name) or node.keywords):
        return None
    if not isinstance(node, ast.Constant):
        return numbers
    v = node.value
    if v is None or isinstance(v, (bool, str)):
        return numbers
    if isinstance(v, int):
        try:
            numbers.append((node, float(v)))
        except OverflowError:
            return None
        return numbers
    return numbers if isinstance(v, float) and math.isfinite(v) else None


@lru_cache(maxsize=4096)
def names(text: str) -> frozenset[str]:
    """The free names an expression refers to (functions and constants excluded)."""
    return _parsed(text)[1]


def _is_sym(x: Any) -> bool:
    return isinstance(x, (ca.SX, ca.MX, ca.DM))


def _dispatch(num, sym):
    def fn(*args):
        return sym(*args) if any(_is_sym(a) for a in args) else float(num(*args))

    return fn


_NAMESPACE = {name: _dispatch(num, sym) for name, (num, sym) in _FUNCS.items()}
_NAMESPACE.update({"pi": math.pi, "__builtins__": {}})
_ALLOWED = (
    ast.Expression, ast.Constant, ast.Name, ast.Load, ast.BinOp, ast.UnaryOp, ast.Call, ast.IfExp,
    ast.BoolOp, ast.Compare, ast.List, ast.Tuple, ast.Add, ast.Sub, ast.Mult, ast.Div, ast.Pow,
    ast.USub, ast.UAdd, ast.Not, ast.And, ast.Or, ast.Eq, ast.NotEq, ast.Lt, ast.LtE, ast.Gt,
    ast.GtE, ast.Is, ast.IsNot,
)


class _Floats(ast.NodeTransformer):
    """Integer literals become floats: no unbounded integer power, no repeated string or list."""

    def __init__(self, text: str):
        self.text = text

    def visit_Constant(self, node: ast.Constant) -> ast.Constant:
        v = node.value
        if isinstance(v, int) and not isinstance(v, bool):
            try:
                v = float(v)
            except OverflowError:
                raise ExpressionError(f"number too large in {show(self.text)}") from None
        if isinstance(v, float) and not math.isfinite(v):
            raise ExpressionError(f"non-finite number in {show(self.text)}")
        return ast.copy_location(ast.Constant(v), node)


@lru_cache(maxsize=4096)
def _compiled(text: str):
    tree, _, numbers = _parsed(text)
    if numbers is None:  # a node the checks refuse: their walk, for the message
        return _checked_compile(text, tree)
    for node, v in numbers:  # what _Floats does (in place: the nodes keep their locations), ~3× faster
        node.value = v
    return compile(tree, "<expression>", "eval")


def _checked_compile(text: str, tree: ast.Expression):
    """_compiled of a tree that the whitelist or _Floats refuses somewhere: ExpressionError, their message."""
    numbers: list | None = []  # (Constant node, its value as a float) of the integer literals
    for node in ast.walk(tree):
        if not isinstance(node, _ALLOWED):
            raise ExpressionError(f"unsupported syntax {type(node).__name__} in {show(text)}")
        if isinstance(node, ast.Call) and (  # other names: functions of arc length from the environment
            not isinstance(node.func, ast.Name) or node.keywords
        ):
            raise ExpressionError(f"unsupported call in {show(text)}; allowed: {', '.join(sorted(_FUNCS))}")
        if isinstance(node, ast.Constant):
            numbers = _literal(node, text, numbers)
    if numbers is None:  # a literal _Floats refuses: its message, in its order
        tree = ast.fix_missing_locations(_Floats(text).visit(tree))
    for node, v in numbers or ():  # what _Floats does (in place: the nodes keep their locations), ~3× faster
        node.value = v
    return compile(tree, "<expression>", "eval")


def _literal(node: ast.Constant, text: str, numbers: list | None) -> list | None:
    """`numbers` with the integer literal `node` as a float appended (None, once a literal is one that _Floats
    refuses); ExpressionError for an unsupported constant."""
    v = node.value
    if not (v is None or isinstance(v, (int, float, str))):
        raise ExpressionError(f"unsupported constant in {show(text)}")
    if numbers is None or isinstance(v, bool) or isinstance(v, str) or v is None:
        return numbers
    if isinstance(v, int):
        try:
            v = float(v)
        except OverflowError:
            return None
        numbers.append((node, v))
    return numbers if math.isfinite(v) else None


_FAILURES = (ArithmeticError, ValueError, TypeError, NotImplementedError, RuntimeError, RecursionError, MemoryError)


def evaluate(text: str | float | int, env: dict[str, Any]) -> Any:
    """Evaluate `text` with the names in `env`; numbers pass through unchanged (as floats).

    Raises ExpressionError, naming the expression, for an unknown name, an arithmetic
    failure, or a numeric result that is not a finite real number."""
    if isinstance(text, (int, float)) and not isinstance(text, bool):
        if not math.isfinite(text):
            raise ExpressionError(f"non-finite number {text!r}")
        return float(text)
    code = _compiled(str(text))
    try:
        value = eval(code, _NAMESPACE, env)  # noqa: S307 - the AST is whitelisted above
    except NameError as exc:
        raise ExpressionError(f"unknown name in expression {show(text)}: {exc}") from None
    except ZeroDivisionError:
        raise ExpressionError(f"cannot evaluate {show(text)}: division by zero") from None
    except OverflowError:
        raise ExpressionError(f"cannot evaluate {show(text)}: overflow (a magnitude beyond 1.8e308)") from None
    except _FAILURES as exc:
        reason = str(exc).splitlines()[0][:120] if str(exc) else type(exc).__name__
        raise ExpressionError(f"cannot evaluate {show(text)}: {reason}") from None
    return _checked(value, text)


def _checked(value: Any, text: Any) -> Any:
    if isinstance(value, bool) or value is None or isinstance(value, str) or _is_sym(value):
        return value
    if isinstance(value, (int, float, np.floating, np.integer)):
        v = float(value)
        if not math.isfinite(v):
            raise ExpressionError(f"expression {show(text)} evaluates to {v}, not a finite number")
        return v
    if isinstance(value, (list, tuple)):
        return type(value)(_checked(v, text) for v in value)
    raise ExpressionError(f"expression {show(text)} evaluates to {type(value).__name__}, not a real number")


def is_zero(value: Any) -> bool:
    """True when a numeric value (or every component) is exactly zero."""
    if isinstance(value, (list, tuple, np.ndarray)):
        return all(is_zero(v) for v in value)
    return not _is_sym(value) and float(value) == 0.0
