"""Types and small helpers of the kernel translator (fmus/kernel_c.py): the C spelling of
scalars, arrays and tuples, the declared arguments of entry kernels, and the table of the
Python functions and operators that have a C counterpart."""

from __future__ import annotations

import ast
import math
from dataclasses import dataclass

from cosim.errors import BuildError

F8, I8 = "double", "int64_t"
_C_KEYWORDS = {"auto", "break", "case", "char", "const", "continue", "default", "do", "double",
               "else", "enum", "extern", "float", "for", "goto", "if", "inline", "int", "long",
               "register", "restrict", "return", "short", "signed", "sizeof", "static",
               "struct", "switch", "typedef", "union", "unsigned", "void", "volatile", "while",
               "main", "exp", "log", "sin", "cos", "tan", "sqrt", "fabs", "pow"}
#: Python function -> C function (one argument unless noted by the arity)
_MATH = {"sin": "sin", "cos": "cos", "tan": "tan", "asin": "asin", "acos": "acos",
         "atan": "atan", "atan2": "atan2", "sinh": "sinh", "cosh": "cosh", "tanh": "tanh",
         "exp": "exp", "log": "log", "log1p": "log1p", "expm1": "expm1", "sqrt": "sqrt",
         "hypot": "hypot", "floor": "floor", "ceil": "ceil", "fabs": "fabs",
         "copysign": "copysign", "arcsin": "asin", "arccos": "acos", "arctan": "atan",
         "arctan2": "atan2"}
_MATH_MODULES = {"math", "np", "numpy"}
_BINOPS = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/", ast.Mod: "%"}
_CMPOPS = {ast.Lt: "<", ast.LtE: "<=", ast.Gt: ">", ast.GtE: ">=", ast.Eq: "==",
           ast.NotEq: "!="}


class TranslationError(BuildError):
    """A kernel uses a construct outside the translated subset (the message names where)."""


@dataclass(frozen=True)
class Arr:
    """An array value: element type, dims as C expressions (None: unknown) and, for local
    arrays, whether it is storage (declared ``double x[size]``) rather than a pointer."""

    elem: str
    dims: tuple[str | None, ...]
    storage: bool = False

    def key(self) -> tuple:
        return ("arr", self.elem, len(self.dims), tuple(d if d is not None and d.isdigit()
                                                          else None for d in self.dims))


@dataclass(frozen=True)
class Tup:
    """A tuple value: the element types (scalars)."""

    elems: tuple[str, ...]

    @property
    def homogeneous(self) -> bool:
        return len(set(self.elems)) == 1

    def cname(self) -> str:
        return "kc_tup_" + "".join("d" if e == F8 else "l" for e in self.elems)


Type = str | Arr | Tup


@dataclass(frozen=True)
class Arg:
    """A declared argument of an entry kernel: ``Arg("f8")``, ``Arg("i8")``, ``Arg("bool")``,
    ``Arg("f8", ("n", 3, 3))`` (an array; ``None`` for an unknown length)."""

    kind: str
    shape: tuple[int | str | None, ...] | None = None

    def type(self, arg_name: str) -> tuple[Type, list[str]]:
        """The translator's type and the names of the shape symbols it introduces."""
        elem = {"f8": F8, "i8": I8, "bool": I8}[self.kind]
        if self.shape is None:
            return elem, []
        dims, symbols = [], []
        for d in self.shape:
            if d is None:
                dims.append(None)
            elif isinstance(d, int):
                dims.append(str(d))
            else:
                dims.append(f"shape_{d}")
                symbols.append(f"shape_{d}")
        return Arr(elem, tuple(dims)), symbols


def _scalar_join(a: str, b: str) -> str:
    return F8 if F8 in (a, b) else I8


def _join(a: Type, b: Type, where: str) -> Type:
    if isinstance(a, str) and isinstance(b, str):
        return _scalar_join(a, b)
    if isinstance(a, Tup) and isinstance(b, Tup) and len(a.elems) == len(b.elems):
        return Tup(tuple(_scalar_join(x, y) for x, y in zip(a.elems, b.elems)))
    if a == b:
        return a
    raise TranslationError(f"{where}: a variable takes two incompatible types ({a} and {b})")


def _cid(name: str) -> str:
    return name + "_" if name in _C_KEYWORDS else name


def c_float(v: float) -> str:
    if math.isinf(v):
        return "INFINITY" if v > 0 else "(-INFINITY)"
    text = repr(float(v))
    return text if any(c in text for c in ".e") else text + ".0"


def _strip(v: str) -> str:
    """One pair of outer parentheses fewer, where that is safe (readability only)."""
    if v.startswith("(") and v.endswith(")"):
        depth = 0
        for i, ch in enumerate(v):
            depth += ch == "("
            depth -= ch == ")"
            if depth == 0 and i < len(v) - 1:
                return v
        return v[1:-1]
    return v


def _tuple_literal(t: Tup, vals: list[str]) -> str:
    inner = ", ".join(_strip(v) for v in vals)
    return f"(({t.cname()}){{{{{inner}}}}})" if t.homogeneous else f"(({t.cname()}){{{inner}}})"


def _tuple_get(v: str, t: Tup, k: int) -> str:
    return f"{v}.v[{k}]" if t.homogeneous else f"{v}.v{k}"


def _base_name(node: ast.expr) -> str | None:
    while isinstance(node, ast.Subscript):
        node = node.value
    return node.id if isinstance(node, ast.Name) else None


def _is_np(node: ast.expr, names: tuple[str, ...]) -> bool:
    return (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name)
            and node.value.id in ("np", "numpy") and node.attr in names)
