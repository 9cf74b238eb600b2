"""A study used by tests/cosim/test_study.py: runs its episode once per gain and keeps the
last value of the counter's input, scaled (referenced as 'study_for_tests.py:Gains')."""

from __future__ import annotations

from pathlib import Path

from cosim.study import Study, StudyParams, StudyResult


class Gains(Study):
    class Params(StudyParams):
        gains: list[float] = [1.0, 2.0]

    def run(self, out: Path, progress: bool | None = None) -> StudyResult:
        folder = self.folder(out)
        finals = []
        for i, k in enumerate(self.p.gains):
            r = self.episode([f"name=episode_{i}", f"g.k={k}"], folder)
            finals.append(float(r.result.signals["g.y[1]"].iloc[-1]))
        (folder / "finals.txt").write_text(" ".join(map(str, finals)))
        return StudyResult(folder, True, [f"finals: {finals}"])
