"""The tables of docs/plant-contract.md, generated from the contract files (plant/contracts/),
so that the data is the one source of truth: the doc's prose stays hand-written, each
contract's section between the markers below is rendered from its YAML.

    python -m cosim.contract_docs            # rewrite the generated sections
    python -m cosim.contract_docs --check    # exit 1 if the doc differs from the data

tests/cosim/test_contract_docs.py runs the check.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

from .contract import Contract, contracts

DOC = Path(__file__).resolve().parent.parent / "docs" / "plant-contract.md"
_BEGIN = "<!-- generated from plant/contracts/{name}.yaml by python -m cosim.contract_docs -->"
_END = "<!-- end of generated {name} -->"


def _size(c: Contract, size: int | str | None) -> str:
    if size is None:
        return "1 (scalar)"
    if isinstance(size, str):
        return f"{size} (default {c.sizes[size]})"
    return str(size)


def _vector(c: Contract, name: str, size: int | str | None) -> str:
    if size is None:
        return f"`{name}`"
    n = size if isinstance(size, str) else str(size)
    return f"`{name}[1..{n}]`"


def render(c: Contract) -> str:
    """The generated part of contract ``c``'s section (markdown, no markers)."""
    lines = [f"Contract `{c.name}`: {c.title}; followed by the built-in `{c.builtin}`. "
             f"Source: {c.source}.", "", f"    {c.equation}", "", c.equation_notes, "",
             "| coordinate | joint | meaning | positive direction | zero | range of motion "
             "(deg) | source of the range |", "| --- | --- | --- | --- | --- | --- | --- |"]
    for q in c.coordinates:
        lines.append(f"| `{q.variable}` | {q.name} | {q.meaning} | {q.positive} | {q.zero} "
                     f"| {q.rom_min_deg:g} to {q.rom_max_deg:g} | {q.rom_source} |")
    lines += ["", f"Signs: {c.sign}", "",
              "| port | causality | size | unit | meaning | required | sources |",
              "| --- | --- | --- | --- | --- | --- | --- |"]
    for p in c.ports:
        sources = "" if p.causality == "output" else "several, summed" if p.sums else "one"
        lines.append(f"| `{p.name}` | {p.causality} | {_size(c, p.size)} | {p.unit} | "
                     f"{p.meaning} | {'yes' if p.required else 'no'} | {sources} |")
    if c.state_parameters:
        state = ", ".join(f"{_vector(c, s.name, s.size)} ({s.unit}, {s.meaning})"
                          for s in c.state_parameters)
        lines += ["", f"Initial state, as parameters the plant should expose: {state}."]
    pr = c.probe
    start = (" from " + ", ".join(f"`{k}` = {v:g}" for k, v in pr.start.items())
             if pr.start else "")
    lines += ["", f"`exocosim check-plant PLANT.fmu --contract {c.name}` probes each "
              f"coordinate with +{pr.torque_nm:g} N.m on `{pr.input}` for {pr.seconds:g} s at "
              f"{pr.step_s * 1e3:g} ms steps{start}: `{pr.position}` must move positive "
              f"relative to the response with no input, and `{pr.velocity}` must match the "
              f"finite difference of `{pr.position}`."]
    return "\n".join(lines)


def update(text: str, known: dict[str, Contract] | None = None) -> str:
    """``text`` with every contract's generated section rendered anew. A contract without
    markers in the text is an error (the doc must cover every contract)."""
    for name, c in (known if known is not None else contracts()).items():
        begin, end = _BEGIN.format(name=name), _END.format(name=name)
        pattern = re.compile(re.escape(begin) + r".*?" + re.escape(end), re.S)
        if not pattern.search(text):
            raise ValueError(f"{DOC.name}: no generated section for contract '{name}' (add "
                             f"the lines {begin!r} and {end!r} where it belongs)")
        text = pattern.sub(lambda _m, c=c, b=begin, e=end: f"{b}\n{render(c)}\n{e}", text)
    return text


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m cosim.contract_docs", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--check", action="store_true", help="only check; exit 1 if stale")
    ap.add_argument("--doc", type=Path, default=DOC)
    args = ap.parse_args(argv)
    text = args.doc.read_text()
    new = update(text)
    if args.check:
        if new != text:
            print(f"{args.doc}: the generated contract sections differ from "
                  "plant/contracts/*.yaml; run python -m cosim.contract_docs", file=sys.stderr)
            return 1
        return 0
    if new != text:
        args.doc.write_text(new)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
