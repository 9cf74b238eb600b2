"""``exocosim`` command line: run, validate, inspect, check-plant, export-ssp, build-fmus.
Thin: handlers call library functions and turn exceptions into messages and exit codes. A
scenario argument may be a YAML file or an SSP archive (``.ssp``).

Exit codes: 0 success (also when an FMU asked to stop: the run is complete up to there); 1 the
run stopped early or a component failed while starting (FMU or block error, NaN, timeout, a
component that hung, a write error; results kept); 2 bad input (scenario, FMU file, arguments,
output folder); 130 interrupted by Ctrl-C, 143 by SIGTERM (results kept).
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

from .errors import ExocosimError


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="exocosim", description="Co-simulate exoskeletons and "
                                "their wearers through FMUs.")
    p.add_argument("-v", "--verbose", action="count", default=0, help="more log output")
    sub = p.add_subparsers(dest="command", required=True)

    r = sub.add_parser("run", help="run a scenario and write its results folder")
    r.add_argument("scenario", type=Path)
    r.add_argument("--set", dest="overrides", action="append", default=[],
                   metavar="COMP.PARAM=VALUE", help="override a parameter (repeatable)")
    r.add_argument("--out", type=Path, default=Path("results"),
                   help="folder under which the run folder is created (default: results)")
    r.add_argument("--csv", action="store_true", help="also write signals.csv")
    r.add_argument("--no-progress", action="store_true", help="no progress bar")
    r.add_argument("--jacobi", action="store_true", help="Jacobi instead of Gauss-Seidel")
    r.add_argument("--folder", type=Path, default=None,
                   help="write exactly this run folder (new) instead of one under --out")
    _limits(r)

    v = sub.add_parser("validate", help="check a scenario without running it")
    v.add_argument("scenario", type=Path)
    v.add_argument("--set", dest="overrides", action="append", default=[],
                   metavar="COMP.PARAM=VALUE")
    v.add_argument("--plan", action="store_true",
                   help="print the execution order and the delay of every connection")

    i = sub.add_parser("inspect", help="list an FMU's variables, causality and units")
    i.add_argument("fmu", help="path to a .fmu or a built-in FMU name")

    w = sub.add_parser("sweep", help="run variants of a scenario in parallel through Dask")
    w.add_argument("scenario", type=Path)
    w.add_argument("--grid", action="append", default=[], metavar="COMP.PARAM=V1,V2",
                   help="an axis of the full-factorial grid (repeatable)")
    w.add_argument("--seeds", type=int, default=None, help="Monte-Carlo: seeds per point")
    w.add_argument("--scheduler", default=None, help="Dask scheduler address (default: a "
                   "local cluster of worker processes)")
    w.add_argument("--workers", type=int, default=None, help="local workers (default: cores)")
    w.add_argument("--out", type=Path, default=Path("results"))
    _limits(w)

    c = sub.add_parser("check-plant", help="check a plant FMU against a plant contract")
    c.add_argument("fmu", help="path to a .fmu or a built-in FMU name")
    c.add_argument("--contract", default="wrist",
                   help="contract name, a file in plant/contracts/ (default: wrist; also arm)")
    c.add_argument("--map", action="append", default=[], metavar="PORT=NAME[,NAME...]",
                   help="the FMU's name for a contract port, or its scalars for a vector "
                   "port (q=-ulnar_deg,flexion_deg; a leading - flips the sign); repeatable")
    c.add_argument("--size", action="append", default=[], metavar="NAME=N",
                   help="a named size of the contract, e.g. n=5 active joints (repeatable)")

    e = sub.add_parser("export-ssp", help="write a scenario's FMU system as an SSP archive")
    e.add_argument("scenario", type=Path)
    e.add_argument("out", type=Path, help="the .ssp file to write")
    e.add_argument("--set", dest="overrides", action="append", default=[],
                   metavar="COMP.PARAM=VALUE")

    k = sub.add_parser("compare", help="several run folders side by side (a sweep folder "
                       "stands for its variants): the parameters that differ, then the metrics")
    k.add_argument("runs", nargs="+", type=Path)
    k.add_argument("--csv", type=Path, default=None, help="also write the table as CSV")

    b = sub.add_parser("build-fmus", help="build the built-in FMUs (normally automatic)")
    b.add_argument("--rebuild", action="store_true", help="rebuild even if up to date")
    b.add_argument("--clean", action="store_true",
                   help="also remove builds of sources that have changed since")
    b.add_argument("names", nargs="*", help="only these FMUs (default: all)")
    b.add_argument("--params", type=Path, default=None, metavar="FILE",
                   help="build parameters of one native plant FMU (YAML or JSON mapping of "
                   "its WristParams / SeaArmParams field names to values): your own geometry "
                   "and inertia baked into the build")
    b.add_argument("--out", type=Path, default=None, metavar="FILE",
                   help="also write the one FMU built to FILE")
    b.add_argument("--fmi-version", choices=("2.0", "3.0"), default=None,
                   help="only this FMI version (with --out: default 2.0)")
    return p


def _duration(text: str) -> float:
    from .units import UnitError, seconds

    try:
        value = seconds(text)
    except UnitError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be positive, found {text!r}")
    return value


def _limits(p: argparse.ArgumentParser) -> None:
    p.add_argument("--timeout", type=_duration, default=None, metavar="DURATION",
                   help="stop a run after this wall time (e.g. 10min); results kept, exit 1")
    p.add_argument("--step-timeout", type=_duration, default=None, metavar="DURATION",
                   help="end a run whose component does not return from one call within "
                   "this time (a hung FMU), naming it; results kept, exit 1")
    p.add_argument("--grace", type=_duration, default=5.0, metavar="DURATION",
                   help="after Ctrl-C, SIGTERM or --timeout, how long a component call may "
                   "take to return before the run is ended without it (default 5 s)")


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    level = logging.WARNING - 10 * min(args.verbose, 2)
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")
    from .errors import BlockError, ComponentError, FMUError

    try:
        return _COMMANDS[args.command](args)
    except (FMUError, BlockError, ComponentError) as exc:  # the scenario was fine; a
        # component failed
        print(f"error: {exc}", file=sys.stderr)
        return 1
    except ExocosimError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except FileNotFoundError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        return 130


def _run(args: argparse.Namespace) -> int:
    from .api import run, run_study
    from .scenario import load_scenario

    overrides = list(args.overrides)
    if args.jacobi:
        overrides.append("master.algorithm=jacobi")
    if load_scenario(args.scenario, overrides)[0].study is not None:
        res = run_study(args.scenario, overrides, out=args.out,
                        progress=not args.no_progress and None)
        print(f"results: {res.folder}")
        for line in res.summary:
            print(line)
        return 0 if res.complete else 1
    from .interrupts import EXIT_CODES

    out = run(args.scenario, overrides, out=args.out, progress=not args.no_progress and None,
              csv=args.csv, folder=args.folder, timeout_s=args.timeout,
              step_timeout_s=args.step_timeout, grace_s=args.grace, exit_on_hang=True,
              crash_log=True)
    res = out.result
    print(f"results: {out.folder}")
    print(f"simulated {res.simulated_s:g} s in {res.wall_time_s:.2f} s "
          f"({res.real_time_factor:.1f}x real time)")
    report = out.folder / "report.md"
    if report.exists():
        print(f"report:  {report}")
    if res.reason:
        print(f"stopped early: {res.reason} (the run is complete up to there)")
    if res.complete:
        return 0
    print(f"error: run incomplete, stopped at t = {res.stopped_at:g} s: {res.error}",
          file=sys.stderr)
    print("results up to the last complete tick are kept in the folder above", file=sys.stderr)
    return EXIT_CODES.get(res.error_kind, 1)


def _validate(args: argparse.Namespace) -> int:
    from .api import plan_scenario
    from .results import describe_size

    plan = plan_scenario(args.scenario, list(args.overrides))
    print(f"{args.scenario}: ok ({len(plan.components)} components, "
          f"{len(plan.connections)} connections, {plan.n_ticks} ticks)")
    print(f"a run {describe_size(plan)}")
    if args.plan:
        print(plan.describe())
    elif plan.unconnected:
        print("unconnected inputs (hold their start values): " + ", ".join(plan.unconnected))
    return 0


def _fmu_arg(text: str) -> Path:
    path = Path(text)
    if not path.exists() and not text.endswith(".fmu"):
        from fmus import registry

        if text in registry.names():
            return registry.builtin_path(text)
    if not path.exists():
        raise FileNotFoundError(f"no FMU at {path}")
    return path


def _inspect(args: argparse.Namespace) -> int:
    from .errors import FMUFileError
    from .fmu import FMUInfo

    info = FMUInfo.read(_fmu_arg(args.fmu))
    print(f"{info.model_name}  FMI {info.fmi_version}  ({info.generation_tool})")
    if info.description:
        print(info.description)
    names = {"cs": "co-simulation", "me": "model exchange"}
    print(f"interfaces: {', '.join(names[k] for k in info.identifiers)}; binaries: "
          f"{', '.join(info.platforms) or 'none'}{'; C sources' if info.has_sources else ''}")
    for kind in info.identifiers:
        try:
            info.check_runnable(kind)
        except FMUFileError as exc:
            print(f"cannot run here: {exc}")
            break
    print(f"{'name':<28} {'causality':<12} {'variability':<12} {'type':<11} {'unit':<10} start")
    order = {"input": 0, "output": 1, "structuralParameter": 2, "parameter": 3}
    for v in sorted(info.variables.values(), key=lambda v: (order.get(v.causality, 4), v.vr,
                                                            v.index)):
        print(f"{v.name:<28} {v.causality:<12} {v.variability:<12} {v.type:<11} "
              f"{v.unit or '':<10} {'' if v.start is None else v.start}")
    for name, (shape, dims) in info.array_shapes.items():
        print(f"array {name}[{','.join(dims)}] = {'x'.join(map(str, shape))} elements "
              f"{name}[{','.join('1' for _ in shape)}]..{name}[{','.join(map(str, shape))}]")
    return 0


def _sweep(args: argparse.Namespace) -> int:
    from .sweep import grid, parse_grid, sweep

    try:
        axes = parse_grid(args.grid)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    table = sweep(args.scenario, grid(axes, args.seeds), out=args.out,
                  scheduler=args.scheduler, workers=args.workers, timeout_s=args.timeout,
                  step_timeout_s=args.step_timeout, grace_s=args.grace)
    shown = ["variant", "status", "exit_code", "folder", "real_time_factor", "error"]
    print(table[shown].to_string(index=False))
    print(f"summary: {table.attrs['folder']}/sweep.csv (and sweep.parquet)")
    return 0 if table["complete"].all() else 1


def _check_plant(args: argparse.Namespace) -> int:
    from .contract import check_plant, contracts

    if args.contract not in contracts():
        print(f"error: no contract '{args.contract}'; contracts: {', '.join(contracts())}",
              file=sys.stderr)
        return 2
    mapping, sizes = {}, {}
    for item in args.map:
        key, sep, val = item.partition("=")
        names = [v.strip() for v in val.split(",")]
        if not sep or not key.strip() or not all(names):
            print(f"error: --map expects PORT=NAME or PORT=NAME,NAME,..., found {item!r}",
                  file=sys.stderr)
            return 2
        mapping[key.strip()] = names if len(names) > 1 else names[0]
    for item in args.size:
        key, sep, val = item.partition("=")
        if not sep or not val.isdigit():
            print(f"error: --size expects NAME=N with an integer N, found {item!r}",
                  file=sys.stderr)
            return 2
        sizes[key] = int(val)
    report = check_plant(_fmu_arg(args.fmu), args.contract, mapping, sizes=sizes)
    print(report.render())
    return 0 if report.passed else 1


def _export_ssp(args: argparse.Namespace) -> int:
    from .api import plan_scenario
    from .ssp_export import export_ssp

    rep = export_ssp(plan_scenario(args.scenario, list(args.overrides)), args.out)
    print(f"{rep.path}: {len(rep.components)} FMU components ({', '.join(rep.components)}), "
          f"{rep.connections} connections, files: {', '.join(rep.fmus)}")
    for note in rep.notes:
        print(f"note: {note}")
    return 0


def _compare(args: argparse.Namespace) -> int:
    from .compare import compare

    table = compare(args.runs)
    shown = table.map(lambda v: f"{v:.4g}" if isinstance(v, float) else v)
    print(shown.to_markdown() if _has_tabulate() else shown.to_string())
    if args.csv:
        table.to_csv(args.csv)
    return 0


def _has_tabulate() -> bool:
    try:
        import tabulate  # noqa: F401
    except ImportError:
        return False
    return True


def _build_fmus(args: argparse.Namespace) -> int:
    import shutil

    from fmus import registry

    unknown = [n for n in args.names if n not in registry.names()]
    if unknown:
        raise ExocosimError(f"no built-in FMU '{unknown[0]}'; built-ins: "
                            f"{', '.join(registry.names())}")
    if (args.params or args.out) and len(args.names) != 1:
        raise ExocosimError("--params and --out build one FMU: name exactly one, e.g. "
                            "exocosim build-fmus sea_arm_plant_native --params my_arm.yaml")
    params = None
    if args.params:
        from .yaml_reader import read_parameter_file

        params = read_parameter_file(args.params)
    version = args.fmi_version or ("2.0" if args.out else None)
    names = args.names or registry.names()
    paths = [registry.builtin_path(n, v, rebuild=args.rebuild, params=params,
                                   where=str(args.params) if args.params else None)
             for n in names for v in registry.get(n).fmi_versions if version in (None, v)]
    for path in paths:
        print(path)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(paths[0], args.out)
        print(f"wrote {args.out}")
    if args.clean:
        for path in registry.clean_stale():
            print(f"removed stale {path}")
    return 0


_COMMANDS = {"run": _run, "validate": _validate, "inspect": _inspect, "sweep": _sweep,
             "check-plant": _check_plant, "export-ssp": _export_ssp, "compare": _compare,
             "build-fmus": _build_fmus}

if __name__ == "__main__":
    sys.exit(main())
