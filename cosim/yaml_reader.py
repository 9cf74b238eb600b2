"""YAML into plain data with the file and line of every key, within limits.

A scenario is plain data: mappings, lists and scalars. :func:`read_file` reads one file (and
:func:`read_text` a ``--set`` value) into such data and records, for every key path, where it
came from. What YAML allows beyond plain data is either supported on purpose or refused with a
located message, never a traceback:

* **merge keys** (``<<: *base`` or ``<<: [*a, *b]``) merge the named mappings into this one;
  keys written here win, and among several merged mappings the earlier wins (YAML 1.1 merge
  type). Merged keys keep the line of their anchor.
* **aliases** (``*name``) are expanded, but only up to :data:`MAX_VALUES` values in all (an
  "alias bomb" of a few lines expands to billions), and nesting deeper than :data:`MAX_DEPTH`
  is refused;
* **files** larger than :data:`MAX_FILE_BYTES` are refused before parsing (a scenario is a few
  kilobytes; large tables belong in a CSV file that a component reads). The environment
  variable ``EXOCOSIM_MAX_SCENARIO_MB`` raises the limit;
* **custom tags** (``!foo``, ``!!python/object``) and **complex keys** (``? [a, b]``) are
  refused: a scenario names nothing to construct, and keys are names or numbers.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import yaml

from .errors import BuildParameterError, Problem, ScenarioError
from .units import format_bytes

#: refuse files larger than this (bytes), unless EXOCOSIM_MAX_SCENARIO_MB says otherwise
MAX_FILE_BYTES = 4 * 1024 * 1024
#: values (mappings, lists, scalars) a document may expand to, aliases counted each time
MAX_VALUES = 1_000_000
#: nesting depth of mappings and lists
MAX_DEPTH = 64

_STD = "tag:yaml.org,2002:"
_PLAIN_TAGS = {_STD + t for t in ("str", "int", "float", "bool", "null", "map", "seq",
                                  "timestamp", "binary")}
_MERGE = _STD + "merge"
_Loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)

Where = dict[tuple, tuple[str, int | None]]


def max_file_bytes() -> int:
    env = os.environ.get("EXOCOSIM_MAX_SCENARIO_MB")
    try:
        return int(float(env) * 1024 * 1024) if env else MAX_FILE_BYTES
    except ValueError:
        return MAX_FILE_BYTES


def read_file(path: Path) -> tuple[Any, Where]:
    """The data of one YAML file and the (file, line) of every key path; raises
    :class:`ScenarioError` with every problem found."""
    name = str(path)
    try:
        size = path.stat().st_size
    except FileNotFoundError:
        raise ScenarioError(Problem(name, None, "", "scenario file not found")) from None
    except OSError as exc:
        raise ScenarioError(Problem(name, None, "", f"cannot read: {exc}")) from None
    if path.is_dir():
        raise ScenarioError(Problem(name, None, "", "is a folder; give a scenario .yaml file"))
    limit = max_file_bytes()
    if size > limit:
        raise ScenarioError(Problem(name, None, "", (
            f"the file is {format_bytes(size)}; scenario files are limited to "
            f"{format_bytes(limit)} (set EXOCOSIM_MAX_SCENARIO_MB to raise the limit); put "
            "large tables in a CSV file that a component reads")))
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(Problem(name, None, "", f"cannot read: {exc}")) from None
    return read_text(text, name)


def read_text(text: str, name: str, root: tuple = ()) -> tuple[Any, Where]:
    """Like :func:`read_file` for a string; key paths start at ``root``."""
    try:
        node = yaml.compose(text, Loader=_Loader)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        line = mark.line + 1 if mark is not None else None
        msg = getattr(exc, "problem", None) or str(exc)
        raise ScenarioError(Problem(name, line, "", f"YAML syntax error: {msg}")) from None
    except RecursionError:
        raise ScenarioError(Problem(name, None, "", "YAML nested too deeply")) from None
    where: Where = {root: (name, 1)}
    if node is None:
        return None, where
    builder = _Builder(name, where)
    data = builder.build(node, root, 0)
    if builder.problems:
        raise ScenarioError(builder.problems)
    return data, where


class _TooBig(Exception):
    """Raised inside the builder to stop at the first limit reached."""


class _Builder:
    def __init__(self, file: str, where: Where):
        self.file = file
        self.where = where
        self.problems: list[Problem] = []
        self.count = 0
        self.constructor = yaml.constructor.SafeConstructor()

    def problem(self, node: yaml.Node, path: tuple, message: str) -> None:
        self.problems.append(Problem(self.file, node.start_mark.line + 1,
                                     ".".join(map(str, path)), message))

    def build(self, node: yaml.Node, path: tuple, depth: int) -> Any:
        try:
            return self._build(node, path, depth)
        except _TooBig:
            return None

    def _build(self, node: yaml.Node, path: tuple, depth: int) -> Any:
        self.count += 1
        if self.count > MAX_VALUES:
            self.problem(node, path, f"the YAML expands to more than {MAX_VALUES:,} values "
                         "(aliases are expanded each time they are used: an 'alias bomb'?); "
                         "write the data out or use fewer aliases")
            raise _TooBig
        if depth > MAX_DEPTH:
            self.problem(node, path, f"nested deeper than {MAX_DEPTH} levels (an alias used "
                         "inside itself?)")
            raise _TooBig
        self.where.setdefault(path, (self.file, node.start_mark.line + 1))
        if node.tag not in _PLAIN_TAGS:
            self.problem(node, path, f"YAML tag '{node.tag}' is not allowed: a scenario is "
                         "plain data (mappings, lists, numbers, strings, true/false)")
            return None
        if isinstance(node, yaml.MappingNode):
            return self._mapping(node, path, depth)
        if isinstance(node, yaml.SequenceNode):
            return [self._build(n, path + (i,), depth + 1) for i, n in enumerate(node.value)]
        try:
            return self.constructor.construct_object(node)
        except (yaml.YAMLError, ValueError, TypeError, OverflowError) as exc:
            msg = getattr(exc, "problem", None) or str(exc)
            self.problem(node, path, f"cannot read value {node.value!r} as {node.tag}: {msg}")
            return None

    def _key(self, knode: yaml.Node, path: tuple) -> Any:
        if not isinstance(knode, yaml.ScalarNode):
            kind = "a mapping" if isinstance(knode, yaml.MappingNode) else "a list"
            self.problem(knode, path, f"a key must be a name or a number, found {kind} "
                         "(complex keys '? ...' are not allowed)")
            return _BAD
        key = self._build(knode, path, 0)
        try:
            hash(key)
        except TypeError:
            self.problem(knode, path, f"key {key!r} cannot be used as a name")
            return _BAD
        return key

    def _mapping(self, node: yaml.MappingNode, path: tuple, depth: int) -> dict:
        """Merged mappings first (the earlier wins), then the keys written here on top."""
        out: dict[Any, Any] = {}
        merges = [v for k, v in node.value if k.tag == _MERGE]
        sources = [s for v in merges
                   for s in (v.value if isinstance(v, yaml.SequenceNode) else [v])]
        for src in reversed(sources):
            if not isinstance(src, yaml.MappingNode):
                self.problem(src, path, "a merge key '<<' takes a mapping or a list of "
                             "mappings (usually an alias such as *base)")
                continue
            out.update(self._mapping(src, path, depth))
        written: set = set()
        for knode, vnode in node.value:
            if knode.tag == _MERGE:
                continue
            key = self._key(knode, path)
            if key is _BAD:
                continue
            if key in written:
                self.problem(knode, path + (key,), f"duplicate key '{key}'")
            written.add(key)
            out[key] = self._build(vnode, path + (key,), depth + 1)
            self.where[path + (key,)] = (self.file, knode.start_mark.line + 1)
        return out


_BAD = object()


def read_parameter_file(path: Path | str) -> dict[str, Any]:
    """A build-parameter file (YAML or JSON, `exocosim build-fmus --params`): a mapping of a
    native plant's PARAMS field names to values.
    Numbers YAML 1.1 reads as text (``1e-3``) are read as numbers."""
    try:
        data, _ = read_file(Path(path))
    except ScenarioError as exc:
        text = str(exc).replace("in scenario", "in the build-parameter file")
        raise BuildParameterError(text.replace("scenario file", "file")) from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise BuildParameterError(f"{path}: expected a mapping of parameter names to values, "
                                  f"found {type(data).__name__}")

    def number(v: Any) -> Any:
        if isinstance(v, list):
            return [number(x) for x in v]
        try:
            return float(v) if isinstance(v, str) else v
        except ValueError:
            return v

    return {k: number(v) for k, v in data.items()}
