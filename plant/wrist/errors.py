"""The wrist plant's errors. The package also runs copied inside the ``wrist_plant`` FMU, where
exocosim may be missing: then a local root error stands in for exocosim's."""

from __future__ import annotations

try:  # inside the FMU this package runs without the exocosim package
    from cosim.errors import ExocosimError
except ImportError:  # pragma: no cover - exercised only inside the FMU
    class ExocosimError(Exception):  # type: ignore[no-redef]
        """Stand-in root error when the package runs inside the FMU without exocosim."""


class WristParameterError(ExocosimError, ValueError):
    """A wrist parameter is out of range or the linkage cannot be assembled with it."""


class WristSolverError(ExocosimError, RuntimeError):
    """The Exudyn solver failed to advance the wrist plant."""
