"""C99 from the plants' scalar numba kernels: the one description behind both the Python fast
path and the native plant FMUs.

Why translate rather than write the C by hand or generate both sides with sympy: the plants'
reduced models already have a fast path written as scalar numba kernels (plant/wrist/kernels.py,
plant/sea_arm/kernels.py), each pinned to the literal reference (pure Python or numpy) to
1e-12 by its own tests. Translating exactly those functions to C makes the native FMU run the
same floating-point operations in the same order (the C is compiled without FMA contraction),
so the two cannot drift: a change to a kernel changes the C at the next build (the registry
hashes the kernel modules), and the test that pins the C to the reference runs on what the
FMU contains. sympy would have meant rewriting the closed forms (loop closure by acos and
implicit differentiation, the chain's Christoffel symbols) in a third form and moving the
Python numbers; one hand-written C kernel called from Python would have been a second copy
beside the numba one.

The translated subset is what scalar kernels use, and anything outside it is an error naming
the file, the line and the construct:

* arguments: float64/int64/bool scalars and contiguous float64/int64 arrays whose shapes are
  declared by the caller (:class:`Arg`); shapes may use symbols (``n``), which become
  ``int64_t`` parameters of the C function;
* statements: assignment (also to tuples and chained), augmented assignment, ``if``/``elif``/
  ``else``, ``for`` over ``range``, ``while``, ``break``, ``continue``, ``return`` of a value
  or a tuple, calls as statements, ``a[:] = x`` / ``a[:, :] = x`` on whole arrays;
* expressions: arithmetic (``/`` is true division, ``%`` Python's modulo), comparisons (also
  chained), ``and``/``or``/``not``, conditional expressions, ``abs``/``min``/``max``/
  ``float``/``int``, ``math.*`` and ``np.*`` elementary functions, module-level int and float
  constants, calls of other kernels (followed across modules and specialised per argument
  types), tuples (C structs), ``x.shape[k]``, ``x.size``, local arrays ``np.empty(k)`` /
  ``np.empty((a, b))`` of constant size, and views ``x[a:]`` / ``x[a:b].reshape((...))``.

Types follow numba's unification: a variable assigned both an int and a float is a double.
"""

from __future__ import annotations

import ast
import inspect
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from fmus.kernel_c_func import _Func
from fmus.kernel_c_types import I8, Arg, Arr, TranslationError, Tup, Type

__all__ = ["Arg", "CUnit", "TranslationError", "Translator", "translate"]

ROOT = Path(__file__).resolve().parents[1]


@dataclass
class CUnit:
    """The generated code: prototypes of the entries and the source of everything."""

    header: str
    source: str
    entries: dict[str, str] = field(default_factory=dict)   # Python name -> C name



class Translator:
    """Translates entry kernels and everything they call into one C unit."""

    def __init__(self, prefix: str):
        self.prefix = prefix
        self.funcs: dict[tuple, _Func] = {}
        self.order: list[_Func] = []
        self.tuples: dict[str, Tup] = {}
        self.entries: dict[str, str] = {}

    def entry(self, kernel: Callable, args: dict[str, Arg]) -> str:
        """Translate ``kernel`` (a numba dispatcher or a function) with declared arguments;
        returns its C name."""
        py = getattr(kernel, "py_func", kernel)
        names = list(inspect.signature(py).parameters)
        if list(args) != names:
            raise TranslationError(f"entry {py.__name__}: declared arguments {list(args)} do "
                                   f"not match its parameters {names}")
        types, symbols = [], []
        for name in names:
            t, s = args[name].type(name)
            types.append(t)
            symbols += [x for x in s if x not in symbols]
        cname = f"{self.prefix}_{py.__name__.lstrip('_')}"
        func = _Func(self, py, types, cname, symbols, public=True)
        self.funcs[("entry", py)] = func
        self._translate(func)
        self.entries[py.__name__] = cname
        return cname

    def call(self, caller: _Func, node: ast.Call, py: Callable,
             args: list[tuple[str, Type]]) -> tuple[str, Type]:
        types = [t for _, t in args]
        key = (py, tuple(t.key() if isinstance(t, Arr) else t for t in types))
        func = self.funcs.get(key)
        if func is None:
            n = sum(1 for k in self.funcs if k[0] is py)
            cname = f"{self.prefix}_{py.__module__.rsplit('.', 1)[-1]}_{py.__name__.lstrip('_')}"
            cname += f"_{n + 1}" if n else ""
            func = _Func(self, py, types, cname)
            self.funcs[key] = func
            self._translate(func)
        vals = [v for v, _ in args]
        extra = []
        for name, k in func.extra:
            i = [p for p, _ in func.params].index(name)
            d = types[i].dims[k] if isinstance(types[i], Arr) else None
            if d is None:
                raise caller.error(node, f"array argument '{name}' of {py.__name__} has no "
                                         f"known size in dimension {k}")
            extra.append(d)
        call = f"{func.cname}({', '.join([*func_symbols(func, caller, node), *vals, *extra])})"
        return call, (func.ret if func.ret is not None else I8)

    def _translate(self, func: _Func) -> None:
        func.lines = func.translate()
        for t in [func.ret, *func.vars.values(), *(t for _, t in func.params)]:
            if isinstance(t, Tup):
                self.tuples[t.cname()] = t
        self.order.append(func)

    def unit(self, header_name: str) -> CUnit:
        guard = header_name.upper().replace(".", "_").replace("-", "_")
        protos = [f.signature() + ";" for f in self.order if f.public]
        tuple_defs = []
        for name, t in self.tuples.items():
            body = (f"{t.elems[0]} v[{len(t.elems)}];" if t.homogeneous else
                    " ".join(f"{e} v{k};" for k, e in enumerate(t.elems)))
            tuple_defs.append(f"#ifndef KC_DEF_{name}\n#define KC_DEF_{name}\n"
                              f"typedef struct {{ {body} }} {name};\n#endif")
        header = "\n".join([
            f"/* {header_name}: generated by fmus/kernel_c.py from the plant's numba kernels; "
            "do not edit. */", f"#ifndef {guard}", f"#define {guard}", "",
            "#include <stdint.h>", "", *tuple_defs, "", *protos, "", "#endif", ""])
        statics = [f.signature() + ";" for f in self.order if not f.public]
        body = [line for f in self.order for line in [*f.lines, ""]]
        files = ", ".join(sorted({_project_path(f.file) for f in self.order}))
        source = "\n".join([
            f"/* Generated by fmus/kernel_c.py from {files} (the numba kernels that are also "
            "the Python fast path); do not edit: change the kernels and rebuild. */",
            "#include <math.h>", "#include <stddef.h>", "#include <stdint.h>", "",
            f'#include "{header_name}"', "", _PRAGMAS, _HELPERS, *statics, "", *body])
        return CUnit(header, source, dict(self.entries))


def _project_path(file: str) -> str:
    """A kernel's file relative to the project (no machine paths in the generated code)."""
    path = Path(file).resolve()
    return str(path.relative_to(ROOT)) if path.is_relative_to(ROOT) else path.name


def func_symbols(func: _Func, caller: _Func, node: ast.AST) -> list[str]:
    if func.symbols:
        raise caller.error(node, "an entry kernel with shape symbols is called from a kernel")
    return []


#: generated code keeps the kernels' unused names (a tuple element never read, a shape that a
#: callee does not need): not worth a warning
_PRAGMAS = """#if defined(__GNUC__)
#pragma GCC diagnostic ignored "-Wunused-parameter"
#pragma GCC diagnostic ignored "-Wunused-variable"
#pragma GCC diagnostic ignored "-Wunused-but-set-variable"
#endif
"""
_HELPERS = """static inline int64_t kc_mod_i64(int64_t a, int64_t b) {
    int64_t r = a % b;
    return (r != 0 && ((r < 0) != (b < 0))) ? r + b : r;
}
static inline double kc_mod_f64(double a, double b) {
    double r = fmod(a, b);
    return (r != 0.0 && ((r < 0.0) != (b < 0.0))) ? r + b : r;
}
static inline int64_t kc_abs_i64(int64_t a) { return a < 0 ? -a : a; }
static inline double kc_min_f64(double a, double b) { return b < a ? b : a; }
static inline double kc_max_f64(double a, double b) { return b > a ? b : a; }
static inline int64_t kc_min_i64(int64_t a, int64_t b) { return b < a ? b : a; }
static inline int64_t kc_max_i64(int64_t a, int64_t b) { return b > a ? b : a; }
"""


def translate(prefix: str, entries: dict[Callable, dict[str, Arg]],
              header_name: str) -> CUnit:
    """The C unit of ``entries`` (kernel -> declared arguments) and all they call."""
    tr = Translator(prefix)
    for kernel, args in entries.items():
        tr.entry(kernel, args)
    return tr.unit(header_name)
