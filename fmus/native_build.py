"""Build of the native plant FMUs ``wrist_plant_native`` and ``sea_arm_plant_native``: each
plant package's reduced model in C (FMI 2.0 and 3.0 co-simulation), loadable without Python.

Importing this module registers both with :mod:`fmus.registry`. A build

1. reads the package's native table (``plant/<name>/native.py``: FMU name, C model file,
   runtime parameters, settings, the kernels to translate and the constants to bake) and its
   fmu_table.py (ports), and makes the FMUSpec (:mod:`fmus.native_spec`);
2. translates the package's numba kernels (``plant/<name>/dynamics.py`` and what it calls) to
   ``<fmu>_kernels.c/.h`` (:mod:`fmus.kernel_c`) and writes the build's constants (geometry,
   inertia; the kernels' index names) to ``<fmu>_consts.h``;
3. builds them with the model file ``fmus/c/<model>.c`` and the shared FMI glue through the
   signal FMUs' build (:func:`fmus.signal_build.build_c_fmu`): the sources ship inside the FMU
   and compile there with the command in its sources/README.txt.

The C is compiled with ``-ffp-contract=off`` (no fused multiply-add), so it rounds as the
numba kernels do, and ``-O3``, which unrolls the small fixed-size loops of the kernels (about
2x against -O2 for the SEA arm's chain terms). The registry's staleness hash covers the plant
package's modules, so editing a kernel rebuilds the FMU.
"""

from __future__ import annotations

import dataclasses
import importlib
import logging
from collections.abc import Mapping
from pathlib import Path
from types import ModuleType
from typing import Any

from cosim.errors import BuildError, BuildParameterError
from fmus import kernel_c, native_spec, registry, signal_build
from fmus.kernel_c import Arg
from fmus.kernel_c_types import c_float
from fmus.plant_table import package_files, read_table, structural_values

log = logging.getLogger(__name__)

#: the native tables, one per plant package
TABLES = ("plant.wrist.native", "plant.sea_arm.native")
CFLAGS = ("-std=c99", "-O3", "-ffp-contract=off", "-fPIC", "-shared", "-fvisibility=hidden",
          "-Wall", "-Wextra")
HERE = Path(__file__).resolve().parent


def _table(module: str) -> ModuleType:
    return importlib.import_module(module)


def _params_class(table: ModuleType) -> type:
    pkg = importlib.import_module(table.__name__.rsplit(".", 1)[0])
    t = read_table(Path(pkg.__file__).parent)
    module, cls = t["PARAMS"].split(":")
    return getattr(importlib.import_module(f"{pkg.__name__}.{module}"), cls)


def _params(table: ModuleType, structural: dict[str, int],
            overrides: Mapping[str, Any] | None = None, where: str | None = None) -> Any:
    """The build's PARAMS instance: the package's defaults with the structural values and the
    build parameters ``overrides`` (PARAMS field names, as :func:`check_params` takes them)."""
    where = where or f"{table.FMU_NAME} build parameters"
    values = {**_check_names(table, dict(overrides or {}), structural, where), **structural}
    try:
        params = _params_class(table).from_mapping(values, where=where)
        table.constants(params)            # the table's own checks (the SEA arm: J0 locked)
    except ValueError as exc:
        if isinstance(exc, BuildParameterError):
            raise
        raise BuildParameterError(f"{where}: {exc}") from exc
    return params


def _check_names(table: ModuleType, overrides: dict[str, Any], structural: Mapping[str, int],
                 where: str) -> dict[str, Any]:
    """``overrides`` if every name is a PARAMS field (``name[j]`` for a per-joint one) that is
    not structural; else a BuildError naming the bad ones and the close names."""
    import difflib

    cls = _params_class(table)
    known = {f.name for f in dataclasses.fields(cls)} | set(cls().as_dict())
    problems = []
    for key in sorted(overrides, key=str):
        if not isinstance(key, str) or key not in known:
            close = difflib.get_close_matches(str(key), sorted(known), 3)
            hint = f" (did you mean {', '.join(close)}?)" if close else ""
            problems.append(f"unknown parameter '{key}'{hint}; the parameters are the "
                            f"{cls.__name__} fields")
        elif key in structural:
            problems.append(f"'{key}' is structural (it sizes the ports); give it as the "
                            f"structural value ({key}=... of builtin_path, or the scenario's "
                            "parameters), not as a build parameter")
    if problems:
        raise BuildParameterError(f"{where}: " + "; ".join(problems))
    return overrides


def _is_runtime(table: ModuleType, key: str) -> bool:
    return key.split("[", 1)[0] in table.RUNTIME_PARAMETERS


def check_params(module: str, overrides: Mapping[str, Any], where: str | None = None,
                 **structural: int) -> dict[str, Any]:
    """The build parameters ``overrides`` of the native table ``module``, checked (names, the
    PARAMS class's own validation, the table's) and reduced to the values that differ from
    the defaults, in :meth:`as_dict` spelling (``name[j]`` per joint) and sorted: the
    registry's cache key. A field that is also an FMU parameter of the native FMU is accepted
    as that parameter's start value (an instance can still set it)."""
    table = _table(module)
    params = _params(table, structural, overrides, where)
    default = _params(table, structural).as_dict()
    return {k: v for k, v in sorted(params.as_dict().items()) if v != default[k]}


def build_note(table: ModuleType, params: Any, structural: dict[str, int]) -> str:
    """The sentence of the modelDescription's description that says which arm the build is:
    the build constants that differ from the PARAMS defaults, and the start values taken from
    the build parameters."""
    default = _params(table, structural).as_dict()
    changed = {k: v for k, v in params.as_dict().items() if v != default[k]}
    cls = type(params).__name__

    def listing(keys: list[str]) -> str:
        return ", ".join(f"{k} = {changed[k]!r} (default {default[k]!r})" for k in keys)

    const = [k for k in changed if not _is_runtime(table, k)]
    start = [k for k in changed if _is_runtime(table, k)]
    text = (f"Build constants differing from the {cls} defaults: {listing(const)}."
            if const else f"Build constants: the {cls} defaults.")
    if start:
        text += f" FMU parameter start values from the build parameters: {listing(start)}."
    return text


def consts_header(fmu: str, constants: dict[str, Any]) -> str:
    """``<fmu>_consts.h``: the build's constant arrays and the kernels' index names."""
    guard = f"EXOCOSIM_{fmu.upper()}_CONSTS_H"
    lines = [f"/* {fmu}_consts.h: generated by fmus/native_build.py from the plant package's "
             "native.py for this build; do not edit. */", f"#ifndef {guard}", f"#define {guard}",
             "", "#include <stdint.h>", ""]
    enums = constants.get("enums", {})
    if enums:
        lines += ["enum {", *[f"    {k} = {int(v)}," for k, v in enums.items()], "};", ""]
    for name, (ctype, values) in constants["arrays"].items():
        text = ", ".join(c_float(float(x)) if ctype == "double" else str(int(x)) for x in values)
        lines += [f"#define {name}_LEN {len(values)}",
                  f"static const {ctype} {name}[{len(values)}] = {{{text}}};", ""]
    return "\n".join([*lines, "#endif", ""])


def kernels_unit(table: ModuleType, n: int) -> kernel_c.CUnit:
    """The package's kernels translated to C for n channels."""
    module = importlib.import_module(f"{table.__name__.rsplit('.', 1)[0]}.{table.KERNEL_MODULE}")
    entries = {}
    for name, args in table.kernels(n).items():
        kernel = getattr(module, name, None)
        if kernel is None:
            raise BuildError(f"{table.__name__}: kernel '{name}' is not in {module.__name__}")
        entries[kernel] = {a: Arg(kind, shape) for a, kind, shape in args}
    return kernel_c.translate(table.C_PREFIX, entries, f"{table.FMU_NAME}_kernels.h")


def c_build(module: str, params: Mapping[str, Any] | None = None, **structural: int
            ) -> signal_build.CBuild:
    """Everything the C build of the native table ``module`` needs, for these structural
    values (none for the wrist; ``active_joints`` for the SEA arm) and build parameters
    ``params`` (:func:`check_params`; None: the defaults)."""
    table = _table(module)
    p = _params(table, structural, params)
    constants = table.constants(p)
    n = int(constants["n"])
    spec = native_spec.native_spec(table, p, n, build_note(table, p, structural))
    unit = kernels_unit(table, n)
    fmu = table.FMU_NAME
    generated = {f"{fmu}_kernels.c": unit.source, f"{fmu}_kernels.h": unit.header,
                 f"{fmu}_consts.h": consts_header(fmu, constants)}
    return signal_build.CBuild(spec, n, (), generated, CFLAGS)


def compile_kernels(module: str, folder: Path | str, **structural: int) -> Path:
    """The translated kernels of ``module`` alone as a shared library in ``folder`` (entry
    points visible), for tests that call the C through ctypes; built exactly as in the FMU
    but for the visibility flag."""
    import subprocess

    b = c_build(module, **structural)
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    fmu = b.spec.name
    for name, text in b.generated.items():
        (folder / name).write_text(text)
    lib = folder / f"{fmu}_kernels.so"
    flags = [f for f in CFLAGS if f != "-fvisibility=hidden"]
    cmd = [*signal_build.find_compiler(), *flags, "-o", str(lib), f"{fmu}_kernels.c", "-lm"]
    res = subprocess.run(cmd, cwd=folder, capture_output=True, text=True)
    if res.returncode != 0:
        raise BuildError(f"compiling the kernels of {fmu} failed:\n{res.stderr.strip()}")
    return lib


def build(module: str, out_path: Path | str, fmi_version: str = "2.0",
          params: Mapping[str, Any] | None = None, **structural: int) -> None:
    """Build the native FMU of ``module`` into ``out_path`` (the registry's build callback),
    with the build parameters ``params`` (PARAMS field names; None: the defaults). Not cached:
    :func:`fmus.registry.builtin_path` (``params=...``) caches."""
    signal_build.build_c_fmu(c_build(module, params, **structural), out_path, fmi_version)


def sources(module: str) -> list[Path]:
    """The files a native build depends on: the plant package's modules, the model and glue
    sources in fmus/c, and the builders."""
    table = _table(module)
    package_dir = Path(table.__file__).parent
    probe = signal_build.CBuild(signal_build.SPECS["tremor"], 1, ())
    glue = [p for p in signal_build.c_sources(probe) if p.name != "tremor.c"]
    own = [HERE / "c" / table.C_MODEL, HERE / "kernel_c.py", Path(__file__).resolve(),
           HERE / "native_spec.py", HERE / "plant_table.py", HERE / "fmi_units.py"]
    return sorted({*package_files(package_dir), *glue, *own})


def _entry(module: str) -> registry.BuiltinFMU:
    table = _table(module)
    t = read_table(Path(table.__file__).parent)

    def build_it(out_path: Path, fmi_version: str = "2.0",
                 params: Mapping[str, Any] | None = None, **structural: int) -> None:
        build(module, out_path, fmi_version, params, **structural)

    def check(overrides: Mapping[str, Any], where: str | None = None, **structural: int
              ) -> dict[str, Any]:
        return check_params(module, overrides, where, **structural)

    return registry.BuiltinFMU(
        name=table.FMU_NAME, fmi_versions=tuple(signal_build.GLUE),
        sources=lambda: sources(module), build=build_it,
        description=table.DESCRIPTION.split(". ")[0] + " (C; no Python needed)",
        structural=structural_values(t, {}), params=check)


for _module in TABLES:
    registry.register(_entry(_module))
