"""exocosim's co-simulation master: scenarios, FMU adapter, block interface, scheduler,
recorder, events, CLI and reports."""

from .block import Block, BlockParams, Port
from .errors import (
    BlockError,
    BuildError,
    ExocosimError,
    FMUError,
    FMUFileError,
    ScenarioError,
    UnitError,
)

__all__ = [
    "Block", "BlockParams", "Port", "ExocosimError", "ScenarioError",
    "UnitError", "BlockError", "FMUError", "FMUFileError", "BuildError",
]
