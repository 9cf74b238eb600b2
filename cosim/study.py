"""Studies: workflows of several runs that one scenario cannot express (paper B's iterative
individualization: run an episode, learn from it, run the next).

A scenario names its study the way it names a block, by class path, with parameters:

.. code-block:: yaml

    study:
      kind: experiments.individualize.Individualization
      parameters: {max_repetitions: 80}

The file is also the *episode*: an ordinary scenario the study runs, each time with parameter
overrides of its own (``planner.promp_file=...``); a single run (:func:`cosim.api.run`,
:func:`cosim.api.simulate`) ignores the ``study`` key. ``exocosim validate`` checks the episode
as any scenario and the study's ``Params``; ``exocosim run`` runs the study, which writes one
folder holding every episode's run folder and its own summary.

A study subclasses :class:`Study`: ``Params`` (pydantic, ``extra="forbid"``) and
:meth:`Study.run`. It runs episodes with :meth:`Study.episode`, which goes through
:func:`cosim.api.run`, so every episode is checked, recorded and reported like any run.
Studies live outside cosim/ (the master knows them only by the class path a scenario gives).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict

from .errors import ScenarioError


class StudyParams(BaseModel):
    """Base of a study's parameters: unknown names are errors."""

    model_config = ConfigDict(extra="forbid", arbitrary_types_allowed=True)


@dataclass
class StudyResult:
    folder: Path
    complete: bool
    #: lines for the terminal (the study's own summary)
    summary: list[str] = field(default_factory=list)


class Study:
    """Base class of studies (see the module docstring)."""

    Params: type[StudyParams] = StudyParams

    def __init__(self, params: StudyParams | dict[str, Any] | None,
                 source: str | Path | dict[str, Any], overrides: list[str], name: str):
        self.p = params if isinstance(params, self.Params) else self.Params(**(params or {}))
        #: the scenario file (or data) of the episode, the command line's overrides, its name
        self.source = source
        self.overrides = list(overrides)
        self.name = name
        self._seen: set = set()

    def run(self, out: Path, progress: bool | None = None) -> StudyResult:
        raise NotImplementedError(f"{type(self).__name__}.run is not implemented")

    def folder(self, out: Path) -> Path:
        """A new folder for this study under ``out``: <name>-<stamp>, unique."""
        import time

        name = re.sub(r"[^A-Za-z0-9_.-]", "_", self.name)
        stamp = time.strftime("%Y%m%d-%H%M%S")
        folder = Path(out) / f"{name}-{stamp}"
        k = 1
        while folder.exists():
            k += 1
            folder = Path(out) / f"{name}-{stamp}-{k}"
        folder.mkdir(parents=True)
        return folder

    def episode(self, overrides: list[str], out: Path, progress: bool | None = False,
                source: str | Path | None = None) -> Any:
        """Run the episode scenario (or another scenario file, ``source``, relative to the
        study's file) once with the command line's overrides, then ``overrides``
        (``name=...``, ``duration=...`` and parameters alike), written as a run folder under
        ``out``. Returns the :class:`cosim.api.Run`."""
        import logging

        from .api import run

        src = self.resolve(source) if source is not None else self.source
        api_log = logging.getLogger("cosim.api")
        key = repr(src)
        quiet = key in self._seen         # the plan's warnings were shown for the first run
        self._seen.add(key)
        level = api_log.level
        if quiet:
            api_log.setLevel(logging.ERROR)
        try:
            return run(src, [*self.overrides, *overrides], out=out, progress=progress)
        finally:
            api_log.setLevel(level)

    def resolve(self, path: str | Path) -> Path:
        """A path named in the study's parameters, relative to the study's scenario file."""
        path = Path(path)
        if path.is_absolute() or isinstance(self.source, dict):
            return path
        return Path(self.source).parent / path


def resolve_study(spec: dict[str, Any]) -> type[Study]:
    """The Study class a scenario's ``study.kind`` names (a ScenarioError saying why not; the
    caller locates it)."""
    from .classpath import ClassPathError, resolve_class

    kind = spec.get("kind")
    if not isinstance(kind, str):
        raise ScenarioError(f"expected a class path such as "
                            f"'experiments.individualize.Individualization', found {kind!r}")
    try:
        cls = resolve_class(kind)
    except ClassPathError as exc:
        raise ScenarioError(str(exc)) from None
    if not (isinstance(cls, type) and issubclass(cls, Study)):
        raise ScenarioError(f"'{kind}' is not a subclass of cosim.study.Study")
    return cls
