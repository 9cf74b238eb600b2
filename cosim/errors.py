"""The exception tree of exocosim.

One root, :class:`ExocosimError`; every subclass also inherits the builtin it refines, so
``except ValueError`` keeps working for callers that do not know this package (the
python-control ``ControlDimension(ValueError)`` style). Messages name the component, port or
field, what was expected and what was found, and the fix where one is known.
"""

from __future__ import annotations

from dataclasses import dataclass


class ExocosimError(Exception):
    """Root of every error raised on purpose by exocosim."""


@dataclass(frozen=True)
class Problem:
    """One located problem in a scenario: file, line, dotted field path and the message."""

    file: str
    line: int | None
    field: str
    message: str

    def render(self) -> str:
        where = self.file if self.line is None else f"{self.file}:{self.line}"
        field = f" [{self.field}]" if self.field else ""
        return f"{where}{field}: {self.message}"


class ScenarioError(ExocosimError, ValueError):
    """A scenario (YAML, schema, names, wiring, rates) is wrong. Carries every problem found."""

    def __init__(self, problems: list[Problem] | Problem | str):
        if isinstance(problems, str):
            problems = [Problem("<scenario>", None, "", problems)]
        elif isinstance(problems, Problem):
            problems = [problems]
        self.problems = list(problems)
        n = len(self.problems)
        head = "1 problem" if n == 1 else f"{n} problems"
        super().__init__(f"{head} in scenario:\n" + "\n".join(p.render() for p in self.problems))


class UnitError(ExocosimError, ValueError):
    """Two connected ports carry units with no known conversion between them, or a quantity
    has an unknown unit."""


class FMUFileError(ExocosimError, ValueError):
    """A file is not a usable FMU (not a zip, no or a bad modelDescription.xml, no CS)."""


class BlockError(ExocosimError, RuntimeError):
    """A Python block failed in its setup, reset or step; names the block and the time."""


class FMUError(ExocosimError, RuntimeError):
    """An FMI call returned Discard, Error or Fatal. Keeps the function, status and time."""

    STATUS_NAMES = {0: "OK", 1: "Warning", 2: "Discard", 3: "Error", 4: "Fatal", 5: "Pending"}

    def __init__(self, component: str, function: str, status: int, time: float | None = None,
                 detail: str = ""):
        self.component = component
        self.function = function
        self.status = status
        self.time = time
        name = self.STATUS_NAMES.get(status, str(status))
        at = "" if time is None else f" at t = {time:.6g} s"
        more = f": {detail}" if detail else ""
        super().__init__(f"component '{component}': {function} returned {name}{at}{more}")


class Terminated(ExocosimError):
    """An FMU asked to stop the simulation (FMI 2 Discard with fmi2Terminated, FMI 3
    terminateSimulation). Not a failure: the run ends complete at ``time``. ``target`` is the
    end of the step that was asked for; ``time < target`` means the step was cut short."""

    def __init__(self, component: str, time: float, target: float):
        self.component = component
        self.time = float(time)
        self.target = float(target)
        super().__init__(f"terminated by {component} at t = {self.time:.6g} s")

    @property
    def step_complete(self) -> bool:
        """The FMU reached the end of the step it was asked for (within 1e-9 relative)."""
        return self.time >= self.target - 1e-9 * max(1.0, abs(self.target))


class ComponentError(ExocosimError, RuntimeError):
    """A component could not be instantiated (an FMU's binary does not load, a child process
    of an isolated component ended)."""


class BuildError(ExocosimError, RuntimeError):
    """Building a built-in FMU failed (no compiler, compile error, packaging error)."""


class BuildParameterError(BuildError, ValueError):
    """The build parameters of a built-in FMU are wrong: an unknown or structural name, a
    value its parameter class refuses, an FMU that takes none."""
