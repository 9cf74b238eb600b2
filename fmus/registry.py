"""Names of the built-in FMUs and how each is built, with a source-hash cache.

A built-in FMU is registered as a :class:`BuiltinFMU`: a name usable in scenario YAML
(``fmu: sensor_filter``), the list of files its build depends on, and a function that builds
it into a folder. :func:`builtin_path` returns the path of a built FMU, building it first
when the build is missing or stale. Staleness is judged by a SHA-256 over the sources, so
editing a C file or a Python wrapper rebuilds on the next run; the hash is part of the file
name in the build folder (``fmus/build/<name>-fmi<version>-<hash12>.fmu``).

Builders register themselves in the modules listed in ``_PROVIDERS``; importing this module
does not compile anything.
"""

from __future__ import annotations

import hashlib
import importlib
import logging
import os
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from cosim.errors import BuildError, BuildParameterError

log = logging.getLogger(__name__)

#: modules that call :func:`register` on import
_PROVIDERS = ("fmus.signal_build", "fmus.python_plant", "fmus.native_build")

#: where built FMUs go (ignored by git). EXOCOSIM_FMU_BUILD overrides it.
BUILD_DIR = Path(os.environ.get("EXOCOSIM_FMU_BUILD", Path(__file__).resolve().parent / "build"))


@dataclass(frozen=True)
class BuiltinFMU:
    name: str
    #: FMI versions this FMU can be built for, e.g. ("2.0", "3.0")
    fmi_versions: tuple[str, ...]
    #: files whose content decides whether a build is stale
    sources: Callable[[], Sequence[Path]]
    #: build(out_path, fmi_version, **structural) writes the FMU file at out_path
    build: Callable[..., None]
    description: str = ""
    #: structural parameters fixed at build time, with defaults, e.g. {"n": 2} channels.
    #: A scenario sets them like other parameters; each value set gets its own build.
    structural: dict[str, int] = field(default_factory=dict)
    #: params(overrides, where, **structural) checks build parameters (fields of the plant's
    #: parameter class baked into the build) and returns those that differ from the defaults;
    #: None: the FMU takes no build parameters
    params: Callable[..., dict[str, Any]] | None = None


_REGISTRY: dict[str, BuiltinFMU] = {}
_loaded = False


def register(fmu: BuiltinFMU) -> None:
    _REGISTRY[fmu.name] = fmu


def _load_providers() -> None:
    global _loaded
    if _loaded:
        return
    for mod in _PROVIDERS:
        already = mod in sys.modules
        try:
            module = importlib.import_module(mod)
        except ModuleNotFoundError as exc:  # a provider not written yet
            if exc.name is None or not mod.startswith(exc.name):
                raise
            log.debug("built-in FMU provider %s is not available", mod)
            continue
        if already and not any(getattr(f, "__module__", None) == mod
                               for f in _registered_builds()):
            # imported before the registry was reset (tests do that): register again
            importlib.reload(module)
    _loaded = True


def _registered_builds() -> list:
    return [f.build for f in _REGISTRY.values()]


def names() -> list[str]:
    _load_providers()
    return sorted(_REGISTRY)


def get(name: str) -> BuiltinFMU:
    _load_providers()
    try:
        return _REGISTRY[name]
    except KeyError:
        raise KeyError(name) from None


def source_hash(fmu: BuiltinFMU, fmi_version: str, structural: dict[str, int],
                params: Mapping[str, Any] | None = None) -> str:
    h = hashlib.sha256(fmi_version.encode())
    h.update(repr(sorted(structural.items())).encode())
    if params:
        h.update(repr(sorted(params.items())).encode())
    for p in sorted(Path(s) for s in fmu.sources()):
        h.update(p.name.encode())
        h.update(p.read_bytes())
    return h.hexdigest()[:12]


def build_params(name: str, params: Mapping[str, Any] | None, where: str | None = None,
                 **structural: int) -> dict[str, Any]:
    """The build parameters ``params`` of the built-in FMU ``name``, checked by its builder
    and reduced to those that differ from the defaults ({} for none, or for all defaults)."""
    fmu = get(name)
    if not params:
        return {}
    if fmu.params is None:
        takers = sorted(n for n in names() if get(n).params is not None)
        raise BuildParameterError(
            f"built-in FMU '{name}' takes no build parameters (its parameters, if any, are FMU "
            f"parameters: set them in the scenario); the FMUs that do: {', '.join(takers)}")
    return fmu.params(params, where or f"{name} build parameters",
                      **{**fmu.structural, **structural})


def builtin_path(name: str, fmi_version: str = "2.0", *, rebuild: bool = False,
                 params: Mapping[str, Any] | None = None, where: str | None = None,
                 **structural: int) -> Path:
    """Path of the built FMU ``name`` for ``fmi_version``, building it if missing or stale.

    ``structural`` overrides the FMU's structural parameters (such as ``n`` channels); each
    distinct set of values is a separate file in the build folder. ``params`` are build
    parameters (a native plant's geometry and inertia, :func:`build_params`; ``where`` names
    their origin in messages); each distinct set is a separate file too, tagged ``-p<hash>``.
    """
    fmu = get(name)
    if fmi_version not in fmu.fmi_versions:
        raise BuildError(f"built-in FMU '{name}' is available for FMI {', '.join(fmu.fmi_versions)}"
                         f", not {fmi_version}")
    unknown = set(structural) - set(fmu.structural)
    if unknown:
        raise BuildError(f"built-in FMU '{name}' has no structural parameter "
                         f"{', '.join(sorted(unknown))}; it has {sorted(fmu.structural) or 'none'}")
    values = {**fmu.structural, **{k: int(v) for k, v in structural.items()}}
    overrides = build_params(name, params, where, **values)
    digest = source_hash(fmu, fmi_version, values, overrides)
    tag = fmi_version.replace(".", "")
    variant = "".join(f"-{k}{v}" for k, v in sorted(values.items()))
    if overrides:
        variant += "-p" + hashlib.sha256(repr(sorted(overrides.items())).encode()).hexdigest()[:8]
    out = BUILD_DIR / f"{name}{variant}-fmi{tag}-{digest}.fmu"
    if out.exists() and not rebuild:
        return out
    BUILD_DIR.mkdir(parents=True, exist_ok=True)
    log.info("building FMU %s%s (FMI %s) -> %s", name, variant, fmi_version, out)
    # a private temporary name, then an atomic rename: builds in parallel processes (sweeps)
    # never see a half-written file. Stale builds of other source hashes are left for
    # clean_stale(): another process may still be running one of them.
    tmp = out.with_name(f"{out.name}.{os.getpid()}.part")
    try:
        fmu.build(tmp, fmi_version, **({"params": overrides} if overrides else {}), **values)
        tmp.replace(out)
    finally:
        tmp.unlink(missing_ok=True)
    return out


def clean_stale() -> list[Path]:
    """Remove built FMUs whose source hash is no longer current; returns what was removed."""
    current = {builtin_path(n, v).name for n in names() for v in get(n).fmi_versions}
    removed = []
    for path in BUILD_DIR.glob("*.fmu"):
        stem_hash = path.stem.rsplit("-", 1)[-1]
        base = path.name[: -len(stem_hash) - 5]
        if path.name not in current and any(c.startswith(base) for c in current):
            path.unlink()
            removed.append(path)
    return removed
