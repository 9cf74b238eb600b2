"""Dependency direction (STYLE.md, rule 1).

* controllers/, planners/ and plant/ know the block interface, the errors, the class-path
  resolver and the compiled-backend helpers of cosim/, nothing of the master itself;
* fmus/ knows only cosim's errors and plant/ (the plants it packs), never controllers/ or
  planners/; plant/ does not know fmus/ (the direction is fmus/ -> plant/);
* cosim/ imports no domain package (controllers, planners, plant): the master reaches them
  only through the class names a scenario gives, at build time.

(``from cosim import kernels`` names the package; the module it takes is checked by name.)
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SHARED = {"cosim", "cosim.block", "cosim.errors", "cosim.kernels", "cosim.kernels_numba",
          "cosim.classpath"}
ALLOWED_COSIM = {"controllers": SHARED, "planners": SHARED, "plant": SHARED,
                 "fmus": {"cosim.errors"}}
#: domain packages each package must not import at all
FORBIDDEN = {"fmus": {"controllers", "planners"},
             "plant": {"controllers", "planners", "fmus"},
             "cosim": {"controllers", "planners", "plant", "experiments"}}


def imports(path: Path) -> set[str]:
    """Absolute module names imported anywhere in ``path`` (also inside functions)."""
    tree = ast.parse(path.read_text())
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.add(node.module)
    return out


def sources(package: str) -> list[Path]:
    return sorted(p for p in (ROOT / package).rglob("*.py") if "build" not in p.parts)


@pytest.mark.parametrize("package", sorted(ALLOWED_COSIM))
def test_packages_import_only_the_block_interface_of_the_master(package):
    bad = []
    for path in sources(package):
        for mod in imports(path) - {"cosim"}:
            if mod.startswith("cosim.") and mod not in ALLOWED_COSIM[package]:
                bad.append(f"{path.relative_to(ROOT)} imports {mod}")
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize("package", sorted(FORBIDDEN))
def test_no_import_against_the_direction(package):
    bad = [f"{path.relative_to(ROOT)} imports {mod}" for path in sources(package)
           for mod in sorted(imports(path))
           if mod.split(".")[0] in FORBIDDEN[package]]
    assert not bad, "\n".join(bad)


def test_the_scan_sees_imports_inside_functions(tmp_path):
    # the oracle of the tests above: a lazy import in a function body is an import too
    f = tmp_path / "m.py"
    f.write_text("def f():\n    from plant.wrist import WristParams\n    import controllers.ekf\n")
    assert imports(f) == {"plant.wrist", "controllers.ekf"}
