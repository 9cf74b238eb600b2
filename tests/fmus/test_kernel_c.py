"""fmus/kernel_c.py, the translator of scalar kernels to C: Python's semantics where C's
differ (modulo of negatives, true division of integers, simultaneous tuple assignment, min
and max on ties, chained comparisons), checked by running the same functions in Python and
in C; and constructs outside the subset refused with the file and line."""

from __future__ import annotations

import ctypes
import math
import subprocess

import numpy as np
import pytest

from fmus import native_build, signal_build
from fmus.kernel_c import Arg, TranslationError, translate

SCALE = 0.5


def _pair(a, b):
    return b - a, a * b


def semantics(i, j, x, y, out):
    """Python semantics C does not share, written once (out: 12 floats)."""
    out[0] = i % j                       # Python's modulo: sign of the divisor
    out[1] = i / j                       # true division of two ints
    a, b = x, y
    a, b = b, a                          # simultaneous assignment
    out[2], out[3] = a, b
    out[4] = min(x, y) + 10.0 * max(i, j)
    out[5] = 1.0 if -1.0 < x < 1.0 else 0.0
    out[6] = abs(i) + abs(x)
    d, p = _pair(x, y)                   # a tuple returned by a kernel
    out[7] = d * SCALE + p
    k = 0
    acc = 0.0
    while True:
        k += 1
        if k % 2 == 0:
            continue
        acc += k * x
        if k > 6:
            break
    out[8] = acc
    buf = np.empty(6)
    view = buf[0:6].reshape((2, 3))
    view[:, :] = 0.5
    view[1, 2] = x
    total = 0.0
    for r in range(2):
        for c in range(3):
            total += view[r, c] * (r + 1)
    out[9] = total
    out[10] = math.atan2(y, x) + math.hypot(x, y) + x % 0.75
    out[11] = float(int(x * 3.0)) + (y if i > j else -y)


def test_translated_code_keeps_pythons_semantics(tmp_path):
    unit = translate("t", {semantics: dict(i=Arg("i8"), j=Arg("i8"), x=Arg("f8"), y=Arg("f8"),
                                           out=Arg("f8", (12,)))}, "t.h")
    (tmp_path / "t.c").write_text(unit.source)
    (tmp_path / "t.h").write_text(unit.header)
    flags = [f for f in native_build.CFLAGS if f != "-fvisibility=hidden"]
    subprocess.run([*signal_build.find_compiler(), *flags, "-o", "t.so", "t.c", "-lm"],
                   cwd=tmp_path, check=True)
    f = ctypes.CDLL(str(tmp_path / "t.so")).t_semantics
    f.argtypes = [ctypes.c_int64, ctypes.c_int64, ctypes.c_double, ctypes.c_double,
                  np.ctypeslib.ndpointer(np.float64, flags="C")]
    f.restype = None
    rng = np.random.default_rng(0)
    cases = [(-7, 3, -0.3, 0.3), (7, -3, 0.3, 0.3), (-7, -3, 2.0, -1.5), (5, 5, -2.5, 0.1)]
    cases += [(int(rng.integers(-50, 50)), int(rng.choice([-7, -2, 3, 9])),
               *rng.uniform(-3, 3, 2)) for _ in range(200)]
    for i, j, x, y in cases:
        got, expected = np.empty(12), np.empty(12)
        f(i, j, x, y, got)
        semantics(i, j, x, y, expected)
        np.testing.assert_allclose(got, expected, rtol=1e-15, atol=1e-15,
                                   err_msg=f"i={i} j={j} x={x} y={y}")


def uses_power(x, out):
    out[0] = x ** 2


def uses_list(x, out):
    out[0] = sum([x, x])


def uses_keyword(x, out):
    out[0] = round(x, ndigits=2)


@pytest.mark.parametrize("kernel, what", [(uses_power, "Pow"), (uses_list, "expression List"),
                                          (uses_keyword, "keyword")])
def test_constructs_outside_the_subset_are_named_with_file_and_line(kernel, what):
    with pytest.raises(TranslationError) as info:
        translate("t", {kernel: dict(x=Arg("f8"), out=Arg("f8", (1,)))}, "t.h")
    text = str(info.value)
    assert what in text and f"test_kernel_c.py:{kernel.__code__.co_firstlineno + 1}" in text
    assert kernel.__name__ in text


def test_declared_arguments_must_match_the_kernel():
    with pytest.raises(TranslationError, match=r"declared arguments \['x'\] do not match"):
        translate("t", {uses_power: dict(x=Arg("f8"))}, "t.h")
