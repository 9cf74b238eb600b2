"""Blocks used by the master's tests (referenced as 'blocks_for_tests.py:Name')."""

from __future__ import annotations

import numpy as np
from pydantic import ValidationInfo, field_validator

from cosim.block import Block, BlockParams, Input, Output, file_path, tunable


class DegGain(Block):
    """y = k * u with u and y declared in degrees (``unit``)."""

    class Params(BlockParams):
        k: float = tunable(1.0)

    period_s = 0.001
    unit = "deg"

    @classmethod
    def ports(cls, p):
        return [Input("u", 2, cls.unit), Output("y", 2, cls.unit)]

    def setup(self) -> None:
        self.u = self.inputs["u"]
        self.y = self.outputs["y"]

    def step(self, t: float) -> None:
        self.y.v[:] = self.p.k * self.u.v


class Counter(Block):
    """Counts its own steps; outputs the count and the time it was stepped at."""

    class Params(BlockParams):
        enabled: bool = tunable(True)

    @classmethod
    def ports(cls, p):
        return [Output("n", 1, "1"), Output("t", 1, "s"), Input("u", 1, None, start=7.0),
                Output("seen", 1, None)]

    def setup(self) -> None:
        self.n = self.outputs["n"]
        self.t = self.outputs["t"]
        self.u = self.inputs["u"]
        self.seen = self.outputs["seen"]

    def reset(self) -> None:
        super().reset()
        self.count = 0

    def step(self, t: float) -> None:
        if self.p.enabled:
            self.count += 1
        self.n.v[0] = self.count
        self.t.v[0] = t
        self.seen.v[0] = self.u.v[0]


class Noise(Block):
    """Seeded white noise, to check seeding."""

    period_s = 0.001

    @classmethod
    def ports(cls, p):
        return [Output("y", 1, None)]

    def setup(self) -> None:
        self.y = self.outputs["y"]

    def step(self, t: float) -> None:
        self.y.v[0] = self.rng.standard_normal()


class Boom(Block):
    """Raises at t >= 0.05 s."""

    period_s = 0.001

    @classmethod
    def ports(cls, p):
        return [Output("y", 1, None)]

    def setup(self) -> None:
        self.y = self.outputs["y"]

    def step(self, t: float) -> None:
        if t >= 0.05:
            raise np.linalg.LinAlgError("singular on purpose")
        self.y.v[0] = t


class RadSource(Block):
    """y = [t, 2 t] in rad."""

    period_s = 0.001

    @classmethod
    def ports(cls, p):
        return [Output("y", 2, "rad")]

    def setup(self) -> None:
        self.y = self.outputs["y"]

    def step(self, t: float) -> None:
        self.y.v[0] = t
        self.y.v[1] = 2 * t


class Interrupter(Block):
    """Raises KeyboardInterrupt at t >= 0.02 s, as Ctrl-C would."""

    period_s = 0.001

    @classmethod
    def ports(cls, p):
        return [Output("y", 1, None)]

    def setup(self) -> None:
        self.y = self.outputs["y"]

    def step(self, t: float) -> None:
        if t >= 0.02:
            raise KeyboardInterrupt
        self.y.v[0] = t


class Echo(Block):
    """y = u (direct feedthrough), to build algebraic loops."""

    period_s = 0.001

    @classmethod
    def ports(cls, p):
        return [Input("u", 1, None), Output("y", 1, None)]

    def setup(self) -> None:
        self.u = self.inputs["u"]
        self.y = self.outputs["y"]

    def step(self, t: float) -> None:
        self.y.v[0] = self.u.v[0] + 1.0


class DegSine(Block):
    """y = 10 sin(2 pi 1.5 t) in degrees."""

    period_s = 0.001

    @classmethod
    def ports(cls, p):
        return [Output("y", 2, "deg")]

    def setup(self) -> None:
        self.y = self.outputs["y"]

    def step(self, t: float) -> None:
        self.y.v[0] = 10.0 * np.sin(2 * np.pi * 1.5 * t)
        self.y.v[1] = -self.y.v[0]


class OldStyle(Block):
    """A block in the interface before ports(): ports declared in setup()."""

    period_s = 0.001

    def setup(self) -> None:
        self.y = self.declare_output("y", 1, None)

    def step(self, t: float) -> None:
        self.y.v[0] = t


class SetupCounter(Block):
    """Counts how often its setup ran (class-wide), to show what validate runs."""

    setups = 0
    period_s = 0.001

    class Params(BlockParams):
        n: int = 2
        gain: float = tunable(1.0)

    @classmethod
    def ports(cls, p):
        return [Input("u", p.n, "rad"), Output("y", p.n, "rad")]

    def setup(self) -> None:
        type(self).setups += 1
        self.u, self.y = self.inputs["u"], self.outputs["y"]

    def step(self, t: float) -> None:
        self.y.v[:] = self.p.gain * self.u.v


class Step2(Block):
    """Two signals for the state-space FMU: y = [sin(5 t), 1 for t >= 0.05 s else 0]."""

    class Params(BlockParams):
        pass

    period_s = 0.001

    @classmethod
    def ports(cls, p):
        return [Output("y", 2, None)]

    def setup(self) -> None:
        self.y = self.outputs["y"]

    def step(self, t: float) -> None:
        self.y.v[0] = np.sin(5.0 * t)
        self.y.v[1] = 1.0 if t >= 0.05 else 0.0


class RadGain(DegGain):
    """y = k * u with u and y in rad (a DegGain output connected to it converts deg -> rad)."""

    unit = "rad"


class FileReader(Block):
    """Outputs the number written in a text file named by a parameter (file_path)."""

    class Params(BlockParams):
        source: str

        @field_validator("source")
        @classmethod
        def _file(cls, v: str, info: ValidationInfo) -> str:
            return file_path(v, info, "number")

    @classmethod
    def ports(cls, p):
        return [Output("x", 1, None)]

    def setup(self) -> None:
        self.x = self.outputs["x"]
        self.value = float(open(self.p.source).read())

    def step(self, t: float) -> None:
        self.x.v[0] = self.value


class SlowStart(Block):
    """y = t; the first step sleeps 0.1 s (a one-off cost, like a compile)."""

    period_s = 0.001

    @classmethod
    def ports(cls, p):
        return [Output("y", 1, None)]

    def setup(self) -> None:
        self.y = self.outputs["y"]
        self.started = False

    def step(self, t: float) -> None:
        if not self.started:
            import time

            time.sleep(0.1)
            self.started = True
        self.y.v[0] = t
