"""Build of the C FMUs (FMI 2.0 and 3.0 CS): the signal FMUs ``sensor_filter``, ``tremor`` and
``human``, and the generic C build (:class:`CBuild`, :func:`build_c_fmu`) that the native plant
FMUs (fmus/native_build.py) share.

Importing this module registers the three FMUs with :mod:`fmus.registry`; the registry calls
:func:`build_fmu` when a build is missing or stale. A build

1. stages the C sources of the FMU (``fmus/c``: the glue of the FMI version, the shared
   helpers, the model, the FMI headers) plus a generated ``<name>_vars.h`` into ``sources/``;
2. compiles exactly those staged sources with the system C compiler (``$CC``, else ``cc``,
   ``gcc`` or ``clang``) into ``binaries/<platform>/<name>.so`` with ``-DN_CH=<n>``;
3. writes ``modelDescription.xml`` (and for FMI 3 ``sources/buildDescription.xml``),
   ``documentation/index.html`` and the FMU's resources, and zips everything.

So each FMU carries sources another lab can rebuild on its own platform
(``sources/README.txt`` gives the command line). The channel count ``n`` is structural: FMI 2
cannot change the number of variables at run time, so each ``n`` is its own build
(``fmus.registry.builtin_path("human", n=5)``); the FMU still declares ``n`` as a fixed
parameter and refuses another value at initialization.

Timing (standard co-simulation, identical in both FMI versions): ``doStep(t, h)`` uses the
inputs set before it (their values at t); afterwards the outputs are the values for t + h.

* ``sensor_filter`` filters the sample set before the step and publishes its result (with
  Gauss-Seidel ordering the sensor follows the newest plant sample without delay); h must equal
  its ``step_s``, for which the filter was designed.
* ``tremor`` outputs closed-form signals at t + h, so any h is exact.
* ``human`` outputs r1(t + h), r1d(t + h) and the torque at t + h from the state it can know:
  q(t) + h qd(t) and qd(t); the error integral of Eq. (8) is advanced over [t, t + h]
  exactly for a wrist moving at constant velocity during the step, with the intention
  integrated in closed form (sum of sinusoids) or exactly (piecewise-linear table). So the law
  is right for any h, such as the 4 ms (250 Hz) of paper A.
"""

from __future__ import annotations

import hashlib
import logging
import os
import shlex
import shutil
import subprocess
import sys
import tempfile
import uuid
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

from cosim.errors import BuildError
from fmus import registry, signal_spec, signal_xml
from fmus.signal_spec import SPECS, FMUSpec

log = logging.getLogger(__name__)

C_DIR = Path(__file__).resolve().parent / "c"
INCLUDE_DIR = C_DIR / "include"
#: C helpers every FMU needs, then the extra helpers of each model
COMMON_C = ("util", "access", "glue_core")
MODEL_DEPS = {"sensor_filter": ("butter",), "tremor": ("qp",),
              "human": ("qp", "table", "reach")}
GLUE = {"2.0": "fmi2_glue", "3.0": "fmi3_glue"}
FMI_HEADERS = {
    "2.0": ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h"),
    "3.0": ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h"),
}
CFLAGS = ("-std=c99", "-O2", "-fPIC", "-shared", "-fvisibility=hidden", "-Wall", "-Wextra")
_INSTALL_HINT = ("install one (Debian/Ubuntu: sudo apt-get install gcc; Fedora: sudo dnf "
                 "install gcc; macOS: xcode-select --install) or set CC to its path")


@dataclass(frozen=True)
class CBuild:
    """What one C FMU build needs beyond the FMI glue and the shared helpers: the spec table
    (variables, model file), the model's helper files in fmus/c, files generated for this build
    (name -> text; the .c ones are compiled too, e.g. the native plants' kernels), and the
    compiler flags."""

    spec: FMUSpec
    n: int
    deps: tuple[str, ...] = ()
    generated: dict[str, str] = field(default_factory=dict)
    cflags: tuple[str, ...] = CFLAGS

    @property
    def what(self) -> str:
        return f"FMU '{self.spec.name}' (n = {self.n})"


def _model_files(b: CBuild, fmi_version: str) -> tuple[list[str], list[str]]:
    """(C files, header files) of the FMU, as names inside fmus/c (headers flattened); the
    generated files are added by _stage."""
    stems = [GLUE[fmi_version], *COMMON_C, *b.deps]
    c_files = [f"{s}.c" for s in stems] + [b.spec.c_file]
    headers = ["model.h", *[f"{s}.h" for s in (*COMMON_C, *b.deps)],
               *FMI_HEADERS[fmi_version]]
    return c_files, headers


def c_sources(b: CBuild) -> list[Path]:
    """Every file in fmus/c and the build modules whose content the builds depend on."""
    files: set[Path] = set()
    for version in GLUE:
        c_files, headers = _model_files(b, version)
        files.update(C_DIR / f for f in c_files)
        files.update(INCLUDE_DIR / h if h.startswith("fmi") else C_DIR / h for h in headers)
    here = Path(__file__).resolve()
    files.update({here, Path(signal_spec.__file__).resolve(), Path(signal_xml.__file__).resolve()})
    return sorted(files)


def sources(name: str) -> list[Path]:
    """Every file whose content the builds of the signal FMU ``name`` depend on (for the
    registry's hash)."""
    return c_sources(CBuild(SPECS[name], 1, MODEL_DEPS[name]))


def find_compiler() -> list[str]:
    """The C compiler command: ``$CC`` (may carry options), else cc, gcc or clang on PATH."""
    env = os.environ.get("CC", "").strip()
    if env:
        parts = shlex.split(env)
        exe = shutil.which(parts[0])
        if exe is None:
            raise BuildError(f"the C compiler named by $CC={env!r} was not found: {parts[0]!r} "
                             f"is not an executable file or on PATH; {_INSTALL_HINT}, or unset "
                             "CC to use cc, gcc or clang from PATH")
        return [exe, *parts[1:]]
    for candidate in ("cc", "gcc", "clang"):
        exe = shutil.which(candidate)
        if exe is not None:
            return [exe]
    raise BuildError("no C compiler found to build the C FMUs: $CC is not set and none of "
                     f"cc, gcc, clang is on PATH ({os.environ.get('PATH', '')}); {_INSTALL_HINT}")


def _platform(fmi_version: str) -> str:
    import fmpy

    if not sys.platform.startswith("linux"):
        raise BuildError(f"building the C FMUs is implemented for Linux, not "
                         f"{sys.platform}; their sources are in {C_DIR} (see the README.txt "
                         "inside any built FMU's sources/ for the compile command)")
    return fmpy.platform if fmi_version == "2.0" else fmpy.platform_tuple


def _token(b: CBuild, fmi_version: str) -> str:
    h = hashlib.sha256(f"{b.spec.name}|{b.n}|{fmi_version}|{' '.join(b.cflags)}".encode())
    for p in c_sources(b):
        h.update(p.read_bytes())
    for name, text in sorted(b.generated.items()):
        h.update(name.encode())
        h.update(text.encode())
    return "{" + str(uuid.UUID(bytes=h.digest()[:16], version=4)) + "}"


def _command(cc: list[str], b: CBuild, c_files: list[str], out: str) -> list[str]:
    return [*cc, *b.cflags, f"-DN_CH={b.n}", "-I.", "-o", out, *c_files, "-lm"]


def _compile(cc: list[str], src: Path, b: CBuild, c_files: list[str], out: Path) -> None:
    cmd = _command(cc, b, c_files, str(out))
    what = b.what
    try:
        res = subprocess.run(cmd, cwd=src, capture_output=True, text=True, timeout=600)
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise BuildError(f"compiling {what}: could not run {cc[0]}: {exc}") from exc
    if res.returncode != 0:
        raise BuildError(f"compiling {what} failed ({cc[0]} exited with {res.returncode}):\n"
                         f"{res.stderr.strip()}\ncommand (in {src}): {shlex.join(cmd)}")
    if res.stderr.strip():
        log.warning("compiler messages for %s:\n%s", what, res.stderr.strip())


def _readme(b: CBuild, fmi_version: str, c_files: list[str]) -> str:
    name, n = b.spec.name, b.n
    cmd = " ".join(_command(["cc"], b, c_files, f"{name}.so"))
    generated = (f" {', '.join(sorted(b.generated))} were generated for this build by exocosim "
                 "(fmus/native_build.py)." if b.generated else "")
    return (f"{name}: C sources of this FMI {fmi_version} co-simulation FMU (n = {n}).\n\n"
            f"Rebuild the binary on your platform from this folder, e.g. with gcc or clang:\n\n"
            f"    {cmd}\n\n(on Windows: cl /LD /O2 /DN_CH={n} {' '.join(c_files)})\n"
            f"and put it under binaries/<platform>/ of the FMU. {name}_vars.h is generated "
            f"for this n; the project regenerates it for others.{generated}\n"
            "The FMI headers are (c) Modelica Association Project FMI, 2-Clause BSD License.\n")


def _stage(b: CBuild, fmi_version: str, token: str, src: Path) -> list[str]:
    c_files, headers = _model_files(b, fmi_version)
    src.mkdir(parents=True)
    for h in headers:
        shutil.copy2(INCLUDE_DIR / h if h.startswith("fmi") else C_DIR / h, src / h)
    for c in c_files:
        shutil.copy2(C_DIR / c, src / c)
    for name, text in b.generated.items():
        (src / name).write_text(text)
        if name.endswith(".c"):
            c_files.append(name)
    spec, n = b.spec, b.n
    (src / f"{spec.name}_vars.h").write_text(signal_xml.c_header(spec, n, token))
    (src / "README.txt").write_text(_readme(b, fmi_version, c_files))
    if fmi_version == "3.0":
        (src / "buildDescription.xml").write_text(
            signal_xml.build_description_fmi3(spec, n, c_files, " ".join(b.cflags)))
    return c_files


def build_c_fmu(b: CBuild, out_path: Path | str, fmi_version: str) -> None:
    """Build the C FMU ``b`` for ``fmi_version`` into ``out_path``: stage the sources (which
    ship inside the FMU), compile them, write the model description, zip."""
    spec = b.spec
    if fmi_version not in GLUE:
        raise BuildError(f"built-in FMU '{spec.name}': FMI version {fmi_version!r} is not "
                         f"supported; use one of {', '.join(GLUE)}")
    platform = _platform(fmi_version)
    cc = find_compiler()
    token = _token(b, fmi_version)
    with tempfile.TemporaryDirectory(prefix=f"exocosim-{spec.name}-") as tmp:
        root = Path(tmp)
        c_files = _stage(b, fmi_version, token, root / "sources")
        lib = root / "binaries" / platform / f"{spec.name}.so"
        lib.parent.mkdir(parents=True)
        _compile(cc, root / "sources", b, c_files, lib)
        if fmi_version == "2.0":  # SourceFiles lists the files to compile
            xml = signal_xml.model_description_fmi2(spec, b.n, token, c_files)
        else:
            xml = signal_xml.model_description_fmi3(spec, b.n, token)
        (root / "modelDescription.xml").write_text(xml)
        (root / "documentation").mkdir()
        (root / "documentation" / "index.html").write_text(
            signal_xml.documentation_html(spec, b.n))
        (root / "resources").mkdir()
        for fname, text in spec.resources(b.n).items():
            (root / "resources" / fname).write_text(text)
        _zip(root, Path(out_path))
    log.info("built %s (FMI %s) -> %s", b.what, fmi_version, out_path)


def build_fmu(name: str, out_path: Path | str, fmi_version: str, n: int = 2) -> None:
    """Build the signal FMU ``name`` for ``fmi_version`` with ``n`` channels into
    ``out_path``."""
    if not 1 <= int(n) <= signal_spec.MAX_CHANNELS:
        raise BuildError(f"built-in FMU '{name}': structural parameter n = {n} is out of range; "
                         f"it must be 1..{signal_spec.MAX_CHANNELS}")
    build_c_fmu(CBuild(SPECS[name], int(n), MODEL_DEPS[name]), out_path, fmi_version)


def _zip(root: Path, out: Path) -> None:
    out.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as zf:
        for p in sorted(root.rglob("*")):
            rel = p.relative_to(root).as_posix()
            if p.is_dir():
                zf.writestr(rel + "/", b"")
            else:
                zf.write(p, rel)


def _builder(name: str):
    def build(out_path: Path, fmi_version: str, **structural: int) -> None:
        build_fmu(name, out_path, fmi_version, **structural)
    return build


for _name, _spec in SPECS.items():
    registry.register(registry.BuiltinFMU(
        name=_name, fmi_versions=tuple(GLUE), sources=lambda _n=_name: sources(_n),
        build=_builder(_name), description=_spec.description, structural={"n": 2}))
