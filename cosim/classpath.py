"""A class named by a string: the one syntax of scenario ``block:`` entries and of class
parameters such as the adaptive controller's ``model``.

Two spellings, both here and nowhere else:

* ``package.module.Class`` — a dotted path into this project's packages
  (:data:`PROJECT_PACKAGES`), e.g. ``controllers.adaptive.AdaptiveController``,
  ``plant.wrist.reduced.WristModel``;
* ``module:Class`` or ``path/to/file.py:Class`` — any module or file the scenario names
  explicitly (a lab's own code), e.g. ``mylab.blocks:Gain``. A relative file path is taken
  from ``base_dir`` (the scenario file's folder for ``block:``; the current folder
  otherwise).

Nothing is evaluated: the module is imported with :func:`importlib.import_module` (or loaded
from the file), the class looked up with :func:`getattr`. Errors are
:class:`ClassPathError` (a ``ValueError``, so pydantic validators may raise it) and name what
is wrong: the spelling, the module that does not import, or the closest classes there.
"""

from __future__ import annotations

import difflib
import importlib
import importlib.util
import re
import sys
from pathlib import Path

from .errors import ExocosimError

#: packages whose classes may be named with a plain dotted path
PROJECT_PACKAGES = ("controllers", "planners", "plant", "cosim", "fmus", "experiments")

_DOTTED = re.compile(r"^[A-Za-z_]\w*(\.[A-Za-z_]\w*)+$")
_COLON = re.compile(r"^(?P<module>[^:]+):(?P<cls>[A-Za-z_]\w*)$")
_MODULE = re.compile(r"^[A-Za-z_]\w*(\.[A-Za-z_]\w*)*$")


class ClassPathError(ExocosimError, ValueError):
    """A class path is misspelt, its module does not import, or the class is not there."""


def split(spec: str) -> tuple[str, str]:
    """``(module or file, class name)`` of ``spec``; checks the spelling only (no import)."""
    if not isinstance(spec, str):
        raise ClassPathError(f"expected a class path such as 'controllers.ekf.EKFKinematics' "
                             f"or 'module:Class', found {spec!r}")
    m = _COLON.match(spec)
    if m is not None:
        module = m.group("module")
        if module.endswith(".py") or _MODULE.match(module):
            return module, m.group("cls")
    elif _DOTTED.match(spec):
        module, _, cls = spec.rpartition(".")
        if module.split(".")[0] in PROJECT_PACKAGES:
            return module, cls
        raise ClassPathError(
            f"'{spec}': a dotted path must point into this project's packages "
            f"({', '.join(PROJECT_PACKAGES)}); for your own module write '{module}:{cls}' "
            "(module:Class) or 'file.py:Class'")
    raise ClassPathError(f"'{spec}' is not a class path; write 'package.module.Class' (this "
                         "project), 'module:Class' or 'path/to/file.py:Class'")


def resolve_class(spec: str, *, base: type | None = None, base_dir: Path | None = None
                  ) -> type:
    """The class ``spec`` names (see the module docstring); with ``base``, it must be a
    subclass of ``base``."""
    module_name, cls_name = split(spec)
    module = (_load_file(module_name, base_dir) if module_name.endswith(".py")
              else _import(module_name, spec))
    cls = getattr(module, cls_name, None)
    if cls is None:
        names = [n for n, v in vars(module).items() if isinstance(v, type)
                 and not n.startswith("_") and (base is None or issubclass(v, base))
                 and v is not base]
        close = difflib.get_close_matches(cls_name, names, n=3)
        hint = (f"; did you mean {', '.join(close)}?" if close
                else f"; classes there: {', '.join(sorted(names)) or 'none'}")
        raise ClassPathError(f"'{spec}': module '{module_name}' has no class "
                             f"'{cls_name}'{hint}")
    if base is not None and not (isinstance(cls, type) and issubclass(cls, base)):
        what = "" if isinstance(cls, type) else f" (it is a {type(cls).__name__})"
        raise ClassPathError(f"'{spec}' is not a subclass of "
                             f"{base.__module__}.{base.__qualname__}{what}")
    if not isinstance(cls, type):
        raise ClassPathError(f"'{spec}' is a {type(cls).__name__}, not a class")
    return cls


def _import(module_name: str, spec: str):  # noqa: ANN202 - returns a module
    try:
        return importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        raise ClassPathError(f"'{spec}': cannot import module '{module_name}' ({exc})"
                             ) from None
    except SyntaxError as exc:
        raise ClassPathError(f"'{spec}': module '{module_name}' has a syntax error: "
                             f"{exc.filename}:{exc.lineno}: {exc.msg}") from None
    except Exception as exc:  # noqa: BLE001 - module-level code of a named module failed
        raise ClassPathError(f"'{spec}': importing module '{module_name}' raised "
                             f"{type(exc).__name__}: {exc}") from exc


def _load_file(name: str, base_dir: Path | None):  # noqa: ANN202 - returns a module
    path = Path(name)
    if not path.is_absolute():
        path = (base_dir or Path.cwd()) / path
    if not path.is_file():
        raise ClassPathError(f"module file '{path}' not found")
    key = f"exocosim_user_{abs(hash(str(path.resolve())))}"
    if key in sys.modules:  # one module object per file and process
        return sys.modules[key]
    spec = importlib.util.spec_from_file_location(key, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[key] = module
    try:
        spec.loader.exec_module(module)
    except SyntaxError as exc:
        del sys.modules[key]
        raise ClassPathError(f"{exc.filename}:{exc.lineno}: syntax error in block file: "
                             f"{exc.msg}") from None
    except Exception as exc:  # noqa: BLE001 - module-level code of the named file failed
        del sys.modules[key]
        raise ClassPathError(f"'{path}': running the block file raised "
                             f"{type(exc).__name__}: {exc}") from exc
    return module
