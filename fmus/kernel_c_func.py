"""One kernel translated to C (the core of fmus/kernel_c.py): statements and expressions of
the Python subset that module's docstring lists, the types inferred as numba unifies them."""

from __future__ import annotations

import ast
import inspect
import math
import textwrap
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

from fmus.kernel_c_types import (
    _BINOPS,
    _CMPOPS,
    _MATH,
    _MATH_MODULES,
    F8,
    I8,
    Arr,
    TranslationError,
    Tup,
    Type,
    _base_name,
    _cid,
    _is_np,
    _join,
    _scalar_join,
    _strip,
    _tuple_get,
    _tuple_literal,
    c_float,
)

if TYPE_CHECKING:
    from fmus.kernel_c import Translator

class _Func:
    """One specialisation of a Python function for given argument types."""

    def __init__(self, tr: Translator, py: Callable, arg_types: list[Type], cname: str,
                 symbols: list[str] | None = None, public: bool = False):
        self.tr, self.py, self.cname, self.public = tr, py, cname, public
        self.glob = py.__globals__
        src = textwrap.dedent(inspect.getsource(py))
        self.file = inspect.getsourcefile(py) or "?"
        self.line0 = inspect.getsourcelines(py)[1] - 1
        tree = ast.parse(src)
        fn = tree.body[0]
        if not isinstance(fn, ast.FunctionDef):
            raise TranslationError(f"{self.file}: {py.__name__} is not a function definition")
        self.node = fn
        names = [a.arg for a in fn.args.args]
        if fn.args.vararg or fn.args.kwarg or fn.args.kwonlyargs or fn.args.defaults:
            raise self.error(fn, "only plain positional arguments are translated")
        if len(names) != len(arg_types):
            raise self.error(fn, f"{len(names)} arguments, called with {len(arg_types)}")
        self.params: list[tuple[str, Type]] = list(zip(names, arg_types))
        self.symbols = list(symbols or [])
        #: array arguments with unknown but symbolic dims get extra parameters
        self.extra: list[tuple[str, int]] = []
        for name, t in self.params:
            if isinstance(t, Arr) and not public:
                dims = list(t.dims)
                for k, d in enumerate(dims):
                    if d is not None and not d.isdigit():
                        dims[k] = f"{_cid(name)}_d{k}"
                        self.extra.append((name, k))
                self.params[[p for p, _ in self.params].index(name)] = (name, Arr(t.elem, tuple(
                    dims)))
        self.ret: Type | None = None
        self.vars: dict[str, Type] = {}
        self.tmp = 0

    def where(self, node: ast.AST) -> str:
        return f"{self.file}:{self.line0 + getattr(node, 'lineno', 1)}: in kernel " \
               f"{self.py.__name__}"

    def error(self, node: ast.AST, what: str) -> TranslationError:
        return TranslationError(f"{self.where(node)}: {what}")

    # -- the signature -------------------------------------------------------------------
    def signature(self) -> str:
        parts = [f"int64_t {s}" for s in self.symbols]
        for name, t in self.params:
            if isinstance(t, Arr):
                parts.append(f"{t.elem} *{_cid(name)}")
            elif isinstance(t, Tup):
                parts.append(f"{t.cname()} {_cid(name)}")
            else:
                parts.append(f"{t} {_cid(name)}")
        parts += [f"int64_t {_cid(n)}_d{k}" for n, k in self.extra]
        ret = "void" if self.ret is None else (self.ret.cname() if isinstance(self.ret, Tup)
                                               else self.ret)
        static = "" if self.public else "static "
        return f"{static}{ret} {self.cname}({', '.join(parts) or 'void'})"

    # -- translation: a few passes until the variable types are stable ---------------------
    def translate(self) -> list[str]:
        for _ in range(4):
            before = dict(self.vars), self.ret
            self.tmp = 0
            self.decl_tmps: list[str] = []
            body = self.block(self.node.body, 1)
            if (dict(self.vars), self.ret) == before:
                break
        params = {n for n, _ in self.params}
        decls = []
        for name, t in self.vars.items():
            if name in params:
                continue
            if isinstance(t, Arr):
                if t.storage:
                    size = " * ".join(t.dims)
                    decls.append(f"    {t.elem} {_cid(name)}[{size}];")
                else:
                    decls.append(f"    {t.elem} *{_cid(name)} = NULL;")
            elif isinstance(t, Tup):
                decls.append(f"    {t.cname()} {_cid(name)};")
            else:
                decls.append(f"    {t} {_cid(name)} = 0;")
        lines = [self.signature() + " {", *decls, *self.decl_tmps, *body]
        if self.ret is None and any(isinstance(n, ast.Return) and n.value is not None
                                    for n in ast.walk(self.node)):
            raise self.error(self.node, "returns a value on some paths only")
        lines.append("}")
        return lines

    def set_var(self, name: str, t: Type, node: ast.AST) -> None:
        if any(name == p for p, _ in self.params):
            pt = dict(self.params)[name]
            if pt != t and not (isinstance(pt, str) and isinstance(t, str)):
                raise self.error(node, f"argument '{name}' is reassigned with another type")
            return
        old = self.vars.get(name)
        if isinstance(t, Arr) and isinstance(old, Arr) and old != t:
            raise self.error(node, f"array '{name}' is bound twice with different shapes")
        self.vars[name] = t if old is None else _join(old, t, self.where(node))

    def new_tmp(self, t: Type) -> str:
        self.tmp += 1
        name = f"kc_t{self.tmp}"
        c = t.cname() if isinstance(t, Tup) else t
        self.decl_tmps.append(f"    {c} {name};")
        return name

    # -- statements ----------------------------------------------------------------------
    def block(self, stmts: Sequence[ast.stmt], depth: int) -> list[str]:
        out: list[str] = []
        for s in stmts:
            out += self.stmt(s, depth)
        return out

    def stmt(self, s: ast.stmt, depth: int) -> list[str]:
        pad = "    " * depth
        if isinstance(s, ast.Expr):
            if isinstance(s.value, ast.Constant) and isinstance(s.value.value, str):
                return []                                    # a docstring
            if isinstance(s.value, ast.Call):
                return [pad + self.expr(s.value)[0] + ";"]
            raise self.error(s, "an expression statement that is not a call")
        if isinstance(s, ast.Pass):
            return []
        if isinstance(s, ast.Assign):
            return self.assign(s.targets, s.value, s, pad)
        if isinstance(s, ast.AugAssign):
            op = _BINOPS.get(type(s.op))
            if op is None or op == "%":
                raise self.error(s, f"augmented assignment {type(s.op).__name__}")
            target, tt = self.lvalue(s.target)
            value, vt = self.expr(s.value)
            if op == "/" and tt == I8:
                raise self.error(s, "'/=' on an integer")
            if isinstance(s.target, ast.Name):
                self.set_var(s.target.id, _scalar_join(tt, vt), s)
            return [f"{pad}{target} {op}= {value};"]
        if isinstance(s, ast.If):
            cond = self.expr(s.test)[0]
            lines = [f"{pad}if ({_strip(cond)}) {{", *self.block(s.body, depth + 1)]
            if s.orelse:
                lines += [f"{pad}}} else {{", *self.block(s.orelse, depth + 1)]
            return lines + [pad + "}"]
        if isinstance(s, ast.For):
            return self.for_(s, depth)
        if isinstance(s, ast.While):
            if s.orelse:
                raise self.error(s, "while ... else")
            return [f"{pad}while ({_strip(self.expr(s.test)[0])}) {{",
                    *self.block(s.body, depth + 1), pad + "}"]
        if isinstance(s, ast.Break):
            return [pad + "break;"]
        if isinstance(s, ast.Continue):
            return [pad + "continue;"]
        if isinstance(s, ast.Return):
            return self.return_(s, pad)
        raise self.error(s, f"statement {type(s).__name__} is not translated")

    def for_(self, s: ast.For, depth: int) -> list[str]:
        pad = "    " * depth
        it = s.iter
        if not (isinstance(s.target, ast.Name) and isinstance(it, ast.Call)
                and isinstance(it.func, ast.Name) and it.func.id == "range" and not s.orelse):
            raise self.error(s, "only 'for name in range(...)' loops are translated")
        args = [self.expr(a) for a in it.args]
        if any(t != I8 for _, t in args) or not 1 <= len(args) <= 3:
            raise self.error(s, "range() needs 1 to 3 integer arguments")
        start, stop, step = ("0", args[0][0], "1") if len(args) == 1 else (
            args[0][0], args[1][0], args[2][0] if len(args) == 3 else "1")
        if len(args) == 3 and not (isinstance(it.args[2], ast.Constant)
                                   and isinstance(it.args[2].value, int) and it.args[2].value > 0):
            raise self.error(s, "range() steps must be positive integer constants")
        var = s.target.id
        self.set_var(var, I8, s)
        stop_tmp = self.new_tmp(I8)
        v = _cid(var)
        return [f"{pad}for ({v} = {start}, {stop_tmp} = {stop}; {v} < {stop_tmp}; {v} += "
                f"{step}) {{", *self.block(s.body, depth + 1), pad + "}"]

    def return_(self, s: ast.Return, pad: str) -> list[str]:
        if s.value is None:
            if self.ret is not None:
                raise self.error(s, "a bare return in a kernel that returns values")
            return [pad + "return;"]
        if isinstance(s.value, ast.Tuple):
            vals = [self.expr(e) for e in s.value.elts]
            if any(not isinstance(t, str) for _, t in vals):
                raise self.error(s, "tuples of scalars only")
            t = Tup(tuple(t for _, t in vals))
            self.ret = t if self.ret is None else _join(self.ret, t, self.where(s))
            if not isinstance(self.ret, Tup):
                raise self.error(s, "returns a tuple and a scalar")
            return [f"{pad}return {_tuple_literal(self.ret, [v for v, _ in vals])};"]
        v, t = self.expr(s.value)
        if isinstance(t, Arr):
            raise self.error(s, "returning an array")
        self.ret = t if self.ret is None else _join(self.ret, t, self.where(s))
        if isinstance(self.ret, Tup) and not isinstance(t, Tup):
            raise self.error(s, "returns a tuple and a scalar")
        return [f"{pad}return {_strip(v)};"]

    def assign(self, targets: list[ast.expr], value: ast.expr, s: ast.stmt,
               pad: str) -> list[str]:
        if len(targets) > 1:                         # a = b = 0.0
            if not isinstance(value, ast.Constant | ast.Name):
                raise self.error(s, "chained assignment of a non-constant")
            out: list[str] = []
            for t in targets:
                out += self.assign([t], value, s, pad)
            return out
        target = targets[0]
        view = self.view(value)
        if view is not None:
            if not isinstance(target, ast.Name):
                raise self.error(s, "a view or a local array must be bound to a name")
            expr, arr = view
            self.set_var(target.id, arr, s)
            return [] if arr.storage else [f"{pad}{_cid(target.id)} = {expr};"]
        if isinstance(target, ast.Tuple):
            return self.unpack(target, value, s, pad)
        if isinstance(target, ast.Subscript) and self.whole_slice(target):
            arr_expr, arr = self.expr(target.value)
            v, vt = self.expr(value)
            if not isinstance(arr, Arr) or None in arr.dims or not isinstance(vt, str):
                raise self.error(s, "whole-array assignment needs an array of known shape "
                                    "and a scalar")
            i = self.new_tmp(I8)
            size = " * ".join(f"({d})" for d in arr.dims)
            return [f"{pad}for ({i} = 0; {i} < {size}; {i}++) {arr_expr}[{i}] = {v};"]
        v, vt = self.expr(value)
        if isinstance(target, ast.Name):
            if isinstance(vt, Arr):
                raise self.error(s, "binding an array to a second name")
            self.set_var(target.id, vt, s)
            return [f"{pad}{_cid(target.id)} = {_strip(v)};"]
        lv, lt = self.lvalue(target)
        if not isinstance(vt, str):
            raise self.error(s, "assigning a tuple to an array element")
        return [f"{pad}{lv} = {_strip(v)};"]

    def unpack(self, target: ast.Tuple, value: ast.expr, s: ast.stmt, pad: str) -> list[str]:
        n = len(target.elts)
        if isinstance(value, ast.Tuple):
            if len(value.elts) != n:
                raise self.error(s, f"unpacking {len(value.elts)} values into {n}")
            vals = [self.expr(e) for e in value.elts]
            # stores may go straight in when no value reads what is stored (as Python would
            # see it: every value is evaluated before the first store)
            stored = {_base_name(el) for el in target.elts}
            read = {n.id for v in value.elts for n in ast.walk(v) if isinstance(n, ast.Name)}
            if not stored & read:
                return self._store(target, vals, s, pad, direct=True)
        else:
            v, t = self.expr(value)
            if not isinstance(t, Tup) or len(t.elems) != n:
                raise self.error(s, f"unpacking {t} into {n} names")
            tmp = self.new_tmp(t)
            lines = [f"{pad}{tmp} = {_strip(v)};"]
            vals = [(_tuple_get(tmp, t, k), e) for k, e in enumerate(t.elems)]
            return lines + self._store(target, vals, s, pad, direct=True)
        return self._store(target, vals, s, pad, direct=False)

    def _store(self, target: ast.Tuple, vals: list[tuple[str, Type]], s: ast.stmt, pad: str,
               direct: bool) -> list[str]:
        lines = []
        if not direct:          # evaluate every value before any store, as Python does
            temps = []
            for v, t in vals:
                if not isinstance(t, str):
                    raise self.error(s, "tuple elements must be scalars")
                tmp = self.new_tmp(t)
                lines.append(f"{pad}{tmp} = {_strip(v)};")
                temps.append((tmp, t))
            vals = temps
        for el, (v, t) in zip(target.elts, vals):
            if isinstance(el, ast.Name):
                self.set_var(el.id, t, s)
                lines.append(f"{pad}{_cid(el.id)} = {v};")
            else:
                lines.append(f"{pad}{self.lvalue(el)[0]} = {v};")
        return lines

    def whole_slice(self, node: ast.Subscript) -> bool:
        sl = node.slice
        parts = sl.elts if isinstance(sl, ast.Tuple) else [sl]
        return all(isinstance(p, ast.Slice) and p.lower is p.upper is p.step is None
                   for p in parts)

    def view(self, value: ast.expr) -> tuple[str, Arr] | None:
        """``np.empty(...)``, ``x[a:]`` or ``x[a:b].reshape(...)``, else None."""
        if isinstance(value, ast.Call) and _is_np(value.func, ("empty", "zeros")):
            if len(value.args) != 1 or value.keywords:
                raise self.error(value, "np.empty/np.zeros take one shape argument here")
            shape = value.args[0]
            dims = shape.elts if isinstance(shape, ast.Tuple) else [shape]
            sizes = []
            for d in dims:
                c = self.const(d)
                if not isinstance(c, int):
                    raise self.error(value, "local arrays need a constant size")
                sizes.append(str(c))
            return "", Arr(F8, tuple(sizes), storage=True)
        reshape = None
        if (isinstance(value, ast.Call) and isinstance(value.func, ast.Attribute)
                and value.func.attr == "reshape"):
            shape = value.args[0] if len(value.args) == 1 else ast.Tuple(elts=value.args)
            reshape = shape.elts if isinstance(shape, ast.Tuple) else [shape]
            value = value.func.value
        if not (isinstance(value, ast.Subscript) and isinstance(value.slice, ast.Slice)):
            if reshape is not None:
                raise self.error(value, "reshape of something that is not a slice")
            return None
        base, bt = self.expr(value.value)
        sl = value.slice
        if not isinstance(bt, Arr) or len(bt.dims) != 1 or sl.step is not None:
            raise self.error(value, "slices of one-dimensional arrays without a step only")
        lower = "0" if sl.lower is None else self.int_expr(sl.lower)
        length = (None if sl.upper is None else
                  f"({self.int_expr(sl.upper)}) - ({lower})" if lower != "0" else
                  self.int_expr(sl.upper))
        dims = (length,) if reshape is None else tuple(
            str(c) if isinstance(c := self.const(d), int) else self.int_expr(d) for d in reshape)
        return f"{base} + ({lower})", Arr(bt.elem, dims)

    def int_expr(self, node: ast.expr) -> str:
        v, t = self.expr(node)
        if t != I8:
            raise self.error(node, "an integer is needed here")
        return v

    def lvalue(self, node: ast.expr) -> tuple[str, str]:
        if isinstance(node, ast.Name):
            t = self.vars.get(node.id) or dict(self.params).get(node.id)
            if t is None:
                raise self.error(node, f"'{node.id}' is updated before it is assigned")
            return _cid(node.id), t
        if isinstance(node, ast.Subscript):
            v, t = self.subscript(node)
            return v, t
        raise self.error(node, f"cannot assign to {type(node).__name__}")

    # -- expressions ---------------------------------------------------------------------
    def const(self, node: ast.expr) -> Any:
        if isinstance(node, ast.Constant) and isinstance(node.value, int | float):
            return node.value
        if isinstance(node, ast.Name) and node.id in self.glob and not self.is_local(node.id):
            v = self.glob[node.id]
            if isinstance(v, int | float) and not isinstance(v, bool):
                return v
        if isinstance(node, ast.BinOp) and type(node.op) in (ast.Add, ast.Sub, ast.Mult):
            a, b = self.const(node.left), self.const(node.right)
            if isinstance(a, int) and isinstance(b, int):
                return {ast.Add: a + b, ast.Sub: a - b, ast.Mult: a * b}[type(node.op)]
        return None

    def is_local(self, name: str) -> bool:
        return name in self.vars or any(name == p for p, _ in self.params)

    def expr(self, node: ast.expr) -> tuple[str, Type]:
        if isinstance(node, ast.Constant):
            v = node.value
            if isinstance(v, bool):
                return ("1" if v else "0"), I8
            if isinstance(v, int):
                return (str(v) if abs(v) < 2**31 else f"INT64_C({v})"), I8
            if isinstance(v, float):
                return c_float(v), F8
            raise self.error(node, f"constant {v!r}")
        if isinstance(node, ast.Name):
            if self.is_local(node.id):
                t = self.vars.get(node.id) or dict(self.params)[node.id]
                return _cid(node.id), t
            c = self.const(node)
            if c is not None:
                return self.expr(ast.Constant(c))
            raise self.error(node, f"name '{node.id}' is neither a local, an argument nor a "
                                   "module-level int or float constant (or it is used before "
                                   "it is assigned)")
        if isinstance(node, ast.Attribute):
            if isinstance(node.value, ast.Name) and node.value.id in _MATH_MODULES:
                if node.attr in ("pi", "e", "inf"):
                    return c_float(getattr(math, node.attr)), F8
            if node.attr == "size":
                arr = self.expr(node.value)[1]
                if isinstance(arr, Arr) and None not in arr.dims:
                    return "(" + " * ".join(f"({d})" for d in arr.dims) + ")", I8
            raise self.error(node, f"attribute .{node.attr}")
        if isinstance(node, ast.BinOp):
            return self.binop(node)
        if isinstance(node, ast.UnaryOp):
            v, t = self.expr(node.operand)
            if isinstance(node.op, ast.USub):
                return f"(-{v})", t
            if isinstance(node.op, ast.UAdd):
                return v, t
            if isinstance(node.op, ast.Not):
                return f"(!{v})", I8
            raise self.error(node, f"unary {type(node.op).__name__}")
        if isinstance(node, ast.BoolOp):
            op = " && " if isinstance(node.op, ast.And) else " || "
            return "(" + op.join(self.expr(v)[0] for v in node.values) + ")", I8
        if isinstance(node, ast.Compare):
            parts, left = [], self.expr(node.left)[0]
            for op, right in zip(node.ops, node.comparators):
                c = _CMPOPS.get(type(op))
                if c is None:
                    raise self.error(node, f"comparison {type(op).__name__}")
                r = self.expr(right)[0]
                parts.append(f"({left} {c} {r})")
                left = r
            return ("(" + " && ".join(parts) + ")" if len(parts) > 1 else parts[0]), I8
        if isinstance(node, ast.IfExp):
            c = self.expr(node.test)[0]
            a, ta = self.expr(node.body)
            b, tb = self.expr(node.orelse)
            if not (isinstance(ta, str) and isinstance(tb, str)):
                raise self.error(node, "conditional expressions of scalars only")
            return f"({c} ? {a} : {b})", _scalar_join(ta, tb)
        if isinstance(node, ast.Subscript | ast.Call):
            view = self.view(node) if not (isinstance(node, ast.Call) and _is_np(
                node.func, ("empty", "zeros"))) else None
            if view is not None:
                return view
            return self.subscript(node) if isinstance(node, ast.Subscript) else self.call(node)
        if isinstance(node, ast.Tuple):
            vals = [self.expr(e) for e in node.elts]
            if any(not isinstance(t, str) for _, t in vals):
                raise self.error(node, "tuples of scalars only")
            t = Tup(tuple(t for _, t in vals))
            return _tuple_literal(t, [v for v, _ in vals]), t
        raise self.error(node, f"expression {type(node).__name__} is not translated")

    def binop(self, node: ast.BinOp) -> tuple[str, Type]:
        op = _BINOPS.get(type(node.op))
        if op is None:
            raise self.error(node, f"operator {type(node.op).__name__} (use * for powers)")
        a, ta = self.expr(node.left)
        b, tb = self.expr(node.right)
        if not (isinstance(ta, str) and isinstance(tb, str)):
            raise self.error(node, "arithmetic on arrays or tuples")
        if op == "/":
            if ta == I8:
                a = f"(double){a}"
            if tb == I8:
                b = f"(double){b}"
            return f"({a} / {b})", F8
        t = _scalar_join(ta, tb)
        if op == "%":
            return (f"kc_mod_i64({a}, {b})" if t == I8 else f"kc_mod_f64({a}, {b})"), t
        return f"({a} {op} {b})", t

    def subscript(self, node: ast.Subscript) -> tuple[str, Type]:
        base = node.value
        if isinstance(base, ast.Attribute) and base.attr == "shape":
            arr = self.expr(base.value)[1]
            k = self.const(node.slice)
            if not isinstance(arr, Arr) or not isinstance(k, int) or arr.dims[k] is None:
                raise self.error(node, "x.shape[k] needs an array of known shape and a "
                                       "constant k")
            return f"({arr.dims[k]})", I8
        b, bt = self.expr(base)
        idx = node.slice.elts if isinstance(node.slice, ast.Tuple) else [node.slice]
        if isinstance(bt, Tup):
            if len(idx) != 1:
                raise self.error(node, "tuples have one index")
            k = self.const(idx[0])
            if isinstance(k, int):
                return _tuple_get(b, bt, k), bt.elems[k]
            if not bt.homogeneous:
                raise self.error(node, "a tuple of mixed types indexed by a variable")
            return f"{b}.v[{self.int_expr(idx[0])}]", bt.elems[0]
        if not isinstance(bt, Arr):
            raise self.error(node, "indexing a scalar")
        if len(idx) != len(bt.dims):
            raise self.error(node, f"{len(idx)} indices into a {len(bt.dims)}-dimensional "
                                   "array (slices are translated only as views)")
        if any(isinstance(i, ast.Slice) for i in idx):
            raise self.error(node, "a slice inside an expression")
        flat = self.int_expr(idx[0])
        for k in range(1, len(idx)):
            d = bt.dims[k]
            if d is None:
                raise self.error(node, "an array dimension of unknown size")
            flat = f"({flat}) * ({d}) + {self.int_expr(idx[k])}"
        return f"{b}[{_strip(flat)}]", bt.elem

    def call(self, node: ast.Call) -> tuple[str, Type]:
        if node.keywords:
            raise self.error(node, "keyword arguments")
        f = node.func
        args = [self.expr(a) for a in node.args]
        if isinstance(f, ast.Attribute) and isinstance(f.value, ast.Name) and \
                f.value.id in _MATH_MODULES and f.attr in _MATH:
            vals = [v if t == F8 else f"(double){v}" for v, t in args]
            return f"{_MATH[f.attr]}({', '.join(_strip(v) for v in vals)})", F8
        if isinstance(f, ast.Name) and not self.is_local(f.id):
            name = f.id
            if name == "abs" and len(args) == 1:
                v, t = args[0]
                return (f"fabs({_strip(v)})" if t == F8 else f"kc_abs_i64({_strip(v)})"), t
            if name in ("min", "max") and len(args) == 2:
                (a, ta), (b, tb) = args
                t = _scalar_join(ta, tb)
                return f"kc_{name}_{'f64' if t == F8 else 'i64'}({a}, {b})", t
            if name == "float" and len(args) == 1:
                return f"((double){args[0][0]})", F8
            if name == "int" and len(args) == 1:
                return f"((int64_t){args[0][0]})", I8
            target = self.glob.get(name)
            py = getattr(target, "py_func", target)
            if callable(py) and inspect.isfunction(py):
                return self.tr.call(self, node, py, args)
        raise self.error(node, f"call of {ast.unparse(f)} is not translated")
