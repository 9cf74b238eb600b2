"""Scenario YAML: loading with line numbers, includes and overrides, into a typed schema.

A scenario file is read into plain data while remembering the file and line of every key
(:class:`Located`), merged over the files it ``include``s, patched by ``--set`` overrides, and
validated by pydantic models with ``extra="forbid"``. Every problem found is reported at once,
each with file, line and field, before anything runs (:class:`~cosim.errors.ScenarioError`).

Include and override rules (documented for users in the README):

* ``include: base.yaml`` (or a list) loads those files first, relative to the including file;
  the including file's keys are merged on top. An included (or run) ``.ssp`` archive is read
  as scenario data by cosim/ssp_import.py. Mappings merge key by key, recursively; lists
  and scalars replace, ``null`` deletes a key (JSON merge patch, RFC 7386). So a figure
  variant states only what differs, usually a few parameters. ``remove_connections`` and
  ``add_connections`` in an including file edit the included connection list instead of
  replacing it (a removed one must exist).
* ``--set comp.param=value`` sets ``components.comp.parameters.param``;
  ``--set comp.period=4ms`` / ``comp.seed=3`` set those component fields; a name without a
  dot (``--set duration=10s``) sets a top-level field. Values are read as YAML scalars.
"""

from __future__ import annotations

import copy
import re
from pathlib import Path
from typing import Annotated, Any, Literal

import yaml
from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    ValidationError,
    field_validator,
    model_validator,
)

from .errors import Problem, ScenarioError
from .units import seconds

_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_CONNECTION = re.compile(r"^\s*(\S+)\s*->\s*(\S+)\s*$")


def _duration(v: Any) -> float:
    return seconds(v)


Duration = Annotated[float, BeforeValidator(_duration)]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", populate_by_name=True)


class MapElement(_Strict):
    """One entry of a component's ``map:`` in mapping form: the FMU's variable(s) and a gain
    (``{name: extension_deg, gain: -1}``); a name alone may be written ``-extension_deg``."""

    name: str | list[str] = Field(description="the FMU's variable, a vector's base name, or "
                                  "a list of scalars")
    gain: float = Field(1.0, description="multiplies the value as it passes (after the unit "
                        "conversion); -1 flips a sign")


#: what a contract port maps to: a name (``-name`` flips the sign), a list of names or
#: mapping-form elements (a vector port onto scalars, element-wise), or one mapping-form entry
MapEntry = str | MapElement | list[str | MapElement]


class ComponentSpec(_Strict):
    """One component: exactly one of ``fmu`` (built-in name or path) and ``block``."""

    fmu: str | None = Field(None, description="built-in FMU name or path to a .fmu file")
    block: str | None = Field(None, description="dotted class path in this project "
                              "(controllers.adaptive.AdaptiveController) or module:Class")
    fmi_version: Literal["2.0", "3.0"] = Field("2.0", description="for built-in FMUs")
    period: Duration | None = Field(None, description="step period; default: FMUs one base "
                                    "step, blocks their class period")
    parameters: dict[str, Any] = Field(default_factory=dict)
    seed: int | None = Field(None, description="overrides the seed derived from the scenario")
    logging: bool = Field(False, description="switch on the FMU's debug logging")
    contract: str | None = Field(None, description="the plant contract (plant/contracts/) "
                                 "whose ports the component shows; default: the one its "
                                 "built-in FMU follows")
    map: dict[str, MapEntry] | None = Field(None, description="contract port -> the FMU's "
                                            "variables (cosim/mapping.py)")
    interface: Literal["auto", "co-simulation", "model-exchange"] = Field(
        "auto", description="which interface of the FMU runs; auto: co-simulation if the FMU "
        "has it, else model exchange")
    tolerance: float | None = Field(None, gt=0, lt=1, description="model exchange: relative "
                                    "tolerance of the integrator (default: the FMU's default "
                                    "experiment, else 1e-6)")

    @model_validator(mode="after")
    def _one_kind(self) -> ComponentSpec:
        if (self.fmu is None) == (self.block is None):
            raise ValueError("give exactly one of 'fmu' (a built-in name or a .fmu path) "
                             "and 'block' (a Python class)")
        return self


class ConnectionSpec(_Strict):
    """``a.x -> b.u``; or the mapping form with ``from``, ``to``, ``gain``, ``offset``."""

    src: str = Field(alias="from")
    dst: str = Field(alias="to")
    gain: float = 1.0
    offset: float = 0.0
    units: Literal["convert", "ignore"] = "convert"
    #: add this source to whatever else drives the input (instead of being its only driver)
    sum: bool = False


def _connection(v: Any) -> Any:
    if isinstance(v, str):
        m = _CONNECTION.match(v)
        if m is None:
            raise ValueError(f"a connection is written 'a.x -> b.u', found {v!r}")
        return {"from": m.group(1), "to": m.group(2)}
    return v


class EventSpec(_Strict):
    """At time ``at``, set parameters or inputs: ``set: {planner.update: false}``."""

    at: Duration
    set: dict[str, Any]


class MasterSpec(_Strict):
    algorithm: Literal["gauss-seidel", "jacobi"] = "gauss-seidel"
    order: list[str] | None = Field(None, description="explicit execution order of all "
                                    "components; default: along the data flow")


class MetricSpec(_Strict):
    """A number computed from the recorded signals after the run (see cosim.metrics)."""

    name: str | None = None
    kind: Literal["rmse", "rms", "lag", "band_power_db", "mean", "max_abs", "clip_fraction"]
    a: str = Field(description="signal, e.g. planner.r[1]")
    b: str | None = Field(None, description="reference signal for rmse and lag")
    start: Duration | None = None
    stop: Duration | None = None
    band: tuple[float, float] | None = Field(None, description="Hz, for band_power_db")
    limit: float | None = Field(None, gt=0, description="for clip_fraction: the bound on |a| "
                                                        "(in a's unit, e.g. a torque limit)")

    @model_validator(mode="after")
    def _limit_for_clip(self) -> MetricSpec:
        if (self.kind == "clip_fraction") != (self.limit is not None):
            raise ValueError("'limit' is needed by kind clip_fraction, and only by it "
                             f"(kind {self.kind}, limit {self.limit})")
        return self


class FigureSpec(_Strict):
    title: str
    signals: list[str]
    ylabel: str | None = None


class ReportSpec(_Strict):
    figures: list[FigureSpec] = Field(default_factory=list)
    title: str | None = None


class StudySpec(_Strict):
    """A study over this scenario (cosim/study.py): its class path and parameters."""

    kind: str = Field(description="class path of a cosim.study.Study subclass")
    parameters: dict[str, Any] = Field(default_factory=dict)


class Scenario(_Strict):
    """The typed scenario. Build it with :func:`load_scenario`; never from raw dicts."""

    name: str
    description: str = ""
    duration: Duration
    step: Duration = 0.001
    seed: int = 0
    components: dict[str, ComponentSpec]
    connections: list[Annotated[ConnectionSpec, BeforeValidator(_connection)]] = Field(
        default_factory=list)
    events: list[EventSpec] = Field(default_factory=list)
    record: list[str] = Field(default_factory=list)
    master: MasterSpec = Field(default_factory=MasterSpec)
    metrics: list[MetricSpec] = Field(default_factory=list)
    report: ReportSpec = Field(default_factory=ReportSpec)
    #: a study that runs this scenario as its episode (``exocosim run`` runs the study)
    study: StudySpec | None = None

    @field_validator("components")
    @classmethod
    def _names(cls, v: dict[str, ComponentSpec]) -> dict[str, ComponentSpec]:
        for name in v:
            if not _NAME.match(name):
                raise ValueError(f"component name {name!r} must be an identifier "
                                 "(letters, digits, underscore)")
        if not v:
            raise ValueError("a scenario needs at least one component")
        return v

    @field_validator("duration", "step")
    @classmethod
    def _positive(cls, v: float) -> float:
        if v <= 0:
            raise ValueError(f"must be positive, found {v}")
        return v


class Located:
    """Plain scenario data plus, for each key path, the file and line it came from."""

    def __init__(self, data: dict[str, Any], where: dict[tuple, tuple[str, int | None]],
                 source: Path | None):
        self.data = data
        self.where_map = where
        self.source = source

    def where(self, path: tuple) -> tuple[str, int | None]:
        """File and line of ``path``, or of its longest existing prefix."""
        path = tuple(path)
        while path:
            if path in self.where_map:
                return self.where_map[path]
            path = path[:-1]
        return self.where_map.get((), (str(self.source or "<scenario>"), None))

    def problem(self, path: tuple, message: str) -> Problem:
        file, line = self.where(path)
        return Problem(file, line, ".".join(str(p) for p in path), message)


# -- reading YAML with lines -----------------------------------------------------------------
def _read_yaml(path: Path) -> tuple[Any, dict[tuple, tuple[str, int | None]]]:
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise ScenarioError(Problem(str(path), None, "", "scenario file not found")) from None
    except IsADirectoryError:
        raise ScenarioError(Problem(str(path), None, "", "is a folder; give a scenario .yaml "
                                    "file")) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(Problem(str(path), None, "", f"cannot read: {exc}")) from None
    try:
        node = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        line = mark.line + 1 if mark is not None else None
        msg = getattr(exc, "problem", None) or str(exc)
        raise ScenarioError(Problem(str(path), line, "", f"YAML syntax error: {msg}")) from None
    where: dict[tuple, tuple[str, int | None]] = {(): (str(path), 1)}
    if node is None:
        return {}, where
    problems: list[Problem] = []
    data = _build(node, (), str(path), where, problems)
    if problems:
        raise ScenarioError(problems)
    return data, where


def _build(node: yaml.Node, path: tuple, file: str, where: dict, problems: list) -> Any:
    where[path] = (file, node.start_mark.line + 1)
    if isinstance(node, yaml.MappingNode):
        out: dict[Any, Any] = {}
        for knode, vnode in node.value:
            key = yaml.SafeLoader("").construct_object(knode)
            if key in out:
                problems.append(Problem(file, knode.start_mark.line + 1,
                                        ".".join(map(str, path + (key,))),
                                        f"duplicate key '{key}'"))
            out[key] = _build(vnode, path + (key,), file, where, problems)
            where[path + (key,)] = (file, knode.start_mark.line + 1)
        return out
    if isinstance(node, yaml.SequenceNode):
        return [_build(n, path + (i,), file, where, problems) for i, n in enumerate(node.value)]
    return yaml.SafeLoader("").construct_object(node)


def _merge(base: Any, over: Any) -> Any:
    """JSON merge patch (RFC 7386): mappings merge recursively, ``null`` deletes a key,
    anything else replaces."""
    if isinstance(base, dict) and isinstance(over, dict):
        out = dict(base)
        for k, v in over.items():
            if v is None:
                out.pop(k, None)
            else:
                out[k] = _merge(base[k], v) if k in base else copy.deepcopy(v)
        return out
    return copy.deepcopy(over)


def _read_with_includes(path: Path, stack: tuple[Path, ...] = ()) -> tuple[dict, dict]:
    path = path.resolve()
    if path in stack:
        chain = " -> ".join(str(p) for p in stack + (path,))
        raise ScenarioError(Problem(str(path), None, "include", f"include cycle: {chain}"))
    if path.suffix.lower() in (".ssp", ".ssd"):   # an SSP system as scenario data
        from .ssp_import import read_ssp

        return read_ssp(path)
    data, where = _read_yaml(path)
    if not isinstance(data, dict):
        raise ScenarioError(Problem(str(path), 1, "", "a scenario must be a mapping of fields"))
    inc = data.pop("include", None)
    if inc is None:
        return data, where
    includes = [inc] if isinstance(inc, str) else inc
    if not isinstance(includes, list) or not all(isinstance(i, str) for i in includes):
        raise ScenarioError(Problem(str(path), where.get(("include",), (None, None))[1],
                                    "include", "include takes a file name or a list of them"))
    merged: dict = {}
    merged_where: dict = {}
    for i, name in enumerate(includes):
        target = (path.parent / name)
        if not target.exists():
            line = where.get(("include", i), where.get(("include",)))[1]
            raise ScenarioError(Problem(str(path), line, "include",
                                        f"included file '{name}' not found (looked in "
                                        f"{path.parent})"))
        d, w = _read_with_includes(target, stack + (path,))
        merged = _merge(merged, d)
        merged_where.update(w)
    edits = {k: data.pop(k) for k in ("add_connections", "remove_connections") if k in data}
    merged = _merge(merged, data)
    merged_where.update(where)
    _edit_connections(merged, edits, path, where)
    return merged, merged_where


def _connection_key(entry: Any) -> str:
    if isinstance(entry, dict):
        return f"{entry.get('from')} -> {entry.get('to')}"
    m = _CONNECTION.match(str(entry))
    return f"{m.group(1)} -> {m.group(2)}" if m else str(entry)


def _edit_connections(merged: dict, edits: dict, path: Path, where: dict) -> None:
    """``remove_connections`` / ``add_connections`` of an including file edit the included
    list instead of replacing it."""
    cons = list(merged.get("connections") or [])
    for i, entry in enumerate(edits.get("remove_connections") or []):
        key = _connection_key(entry)
        keys = [_connection_key(c) for c in cons]
        if key not in keys:
            line = where.get(("remove_connections", i), (None, None))[1]
            raise ScenarioError(Problem(str(path), line, f"remove_connections.{i}",
                                        f"no connection '{key}' to remove; the included "
                                        f"ones are: {', '.join(keys) or 'none'}"))
        cons.pop(keys.index(key))
    cons.extend(edits.get("add_connections") or [])
    if edits:
        merged["connections"] = cons


def apply_overrides(data: dict, where: dict, overrides: list[str]) -> None:
    """Apply ``--set`` strings in place (see the module docstring for the forms)."""
    fields = set(ComponentSpec.model_fields) - {"parameters"}
    for item in overrides:
        if "=" not in item:
            raise ScenarioError(Problem("--set", None, item,
                                        "expected NAME=VALUE, e.g. planner.m=50"))
        key, _, raw = item.partition("=")
        key = key.strip()
        try:
            value = yaml.safe_load(raw)
        except yaml.YAMLError as exc:
            raise ScenarioError(Problem("--set", None, key, f"cannot read value: {exc}")) from None
        parts = key.split(".")
        if len(parts) == 1 or (parts[0] in Scenario.model_fields and parts[0] != "components"):
            target = data
            for p in parts[:-1]:
                target = target.setdefault(p, {})
                if not isinstance(target, dict):
                    raise ScenarioError(Problem("--set", None, key, f"'{p}' is not a mapping"))
            target[parts[-1]] = value
            _relocate(where, tuple(parts))
            continue
        comp, rest = parts[0], ".".join(parts[1:])
        comps = data.get("components") or {}
        if comp not in comps:
            import difflib

            close = difflib.get_close_matches(comp, list(comps), n=3)
            hint = f"; did you mean {', '.join(close)}?" if close else \
                f"; components are: {', '.join(comps) or 'none'}"
            raise ScenarioError(Problem("--set", None, key, f"no component '{comp}'{hint}"))
        if rest in fields:
            comps[comp][rest] = value
            _relocate(where, ("components", comp, rest))
        else:
            comps[comp].setdefault("parameters", {})[rest] = value
            _relocate(where, ("components", comp, "parameters", rest))


def _relocate(where: dict, path: tuple) -> None:
    """A value replaced by ``--set``: it and everything inside it now come from ``--set``."""
    for key in [k for k in where if k[:len(path)] == path]:
        del where[key]
    where[path] = ("--set", None)


def load_located(source: str | Path | dict, overrides: list[str] | None = None) -> Located:
    """Read a scenario file (or a dict, for programmatic use) with includes and overrides."""
    if isinstance(source, dict):
        data = copy.deepcopy(source)
        where = {(): ("<dict>", None)}
        src_path = None
    else:
        src_path = Path(source)
        data, where = _read_with_includes(src_path)
    if overrides:
        apply_overrides(data, where, overrides)
    return Located(data, where, src_path)


def validate(loc: Located) -> Scenario:
    """Validate located data into a :class:`Scenario`; every schema problem reported at once."""
    try:
        return Scenario.model_validate(loc.data)
    except ValidationError as exc:
        problems = []
        for path, err in pydantic_errors(exc):
            msg = err["msg"]
            if err["type"] == "extra_forbidden":
                msg = f"unknown field '{path[-1]}'" + _field_hint(path)
            elif err["type"] == "missing":
                msg = f"missing required field '{path[-1]}'"
            problems.append(loc.problem(path, msg))
        raise ScenarioError(problems) from None


_TYPE_TAGS = {"float", "int", "str", "bool", "none", "dict", "list", "tuple"}


def _is_model_tag(p: object) -> bool:
    return isinstance(p, str) and p[:1].isupper() and p.endswith("Spec")


def _is_union_member(p: object) -> bool:
    # 'float', 'list[float]', "literal['a','b']" (validators are 'function-after[...]')
    return isinstance(p, str) and not p.startswith("function-") and not _is_model_tag(p) and (
        p in _TYPE_TAGS or not p.isidentifier())


def pydantic_errors(exc: ValidationError) -> list[tuple[tuple, dict]]:
    """(field path, error) pairs with pydantic's union and validator tags removed, one per
    field: a value that fits no member of a union gives one problem, not one per member."""
    seen: dict[tuple, dict] = {}
    for err in exc.errors():
        path: list = []
        for p in err["loc"]:
            if _is_union_member(p):
                break  # what follows lies inside one alternative of the union
            if not (_is_model_tag(p) or str(p).startswith("function-")):
                path.append(p)
        key = tuple(path)
        if key not in seen:
            err = dict(err)
            if err["type"] not in ("missing", "extra_forbidden"):
                err["msg"] = f"{err['msg']} (found {err.get('input')!r})"
            seen[key] = err
    return list(seen.items())


_NESTED: dict[str, type[BaseModel]] = {
    "components": ComponentSpec, "connections": ConnectionSpec, "events": EventSpec,
    "master": MasterSpec, "metrics": MetricSpec, "report": ReportSpec, "figures": FigureSpec,
}


def _field_hint(path: tuple) -> str:
    import difflib

    model: type[BaseModel] = Scenario
    for p in path[:-1]:
        if isinstance(p, str) and p in _NESTED:
            model = _NESTED[p]
    names = [f.alias or n for n, f in model.model_fields.items()]
    close = difflib.get_close_matches(str(path[-1]), names, n=3)
    if close:
        return f"; did you mean {', '.join(close)}?"
    return f"; allowed: {', '.join(names)}"


def load_scenario(source: str | Path | dict, overrides: list[str] | None = None
                  ) -> tuple[Scenario, Located]:
    """Load, merge, override and validate. Returns the typed scenario and its locations."""
    loc = load_located(source, overrides)
    return validate(loc), loc


def resolved_yaml(scn: Scenario) -> str:
    """The scenario as it ran (after includes and overrides), as YAML."""
    data = scn.model_dump(mode="json", by_alias=True, exclude_defaults=False)
    return yaml.safe_dump(data, sort_keys=False)
