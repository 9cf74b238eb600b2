"""exocosim's co-simulation master: scenarios, FMU adapter, block interface, scheduler,
recorder, events, CLI and reports.

The names below are imported on first use (``cosim.Block``), so that ``import cosim`` (and
``exocosim --help``) imports neither numpy nor pydantic.
"""

from __future__ import annotations

from typing import Any

_LAZY = {
    "Block": "block", "BlockParams": "block", "Port": "block", "Input": "block",
    "Output": "block", "tunable": "block",
    "ExocosimError": "errors", "ScenarioError": "errors", "UnitError": "errors",
    "BlockError": "errors", "FMUError": "errors", "FMUFileError": "errors",
    "BuildError": "errors",
}

__all__ = sorted(_LAZY)


def __getattr__(name: str) -> Any:
    if name not in _LAZY:
        raise AttributeError(f"module 'cosim' has no attribute '{name}'")
    import importlib

    return getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
