"""Paper B, Step 1: healthy subjects' demonstrations recorded from co-simulation, and the ProMP
learned from them (Fig. 8).

A demonstration is one repetition of the task by a simulated healthy subject: the human FMU
follows a seeded intention (:func:`planners.demos.healthy_demonstrations`: a minimum-jerk
reach to the mouth and back with subject bias and repetition noise, PAPER_B.md Sec. 4.2)
given to it as a CSV table, the robot is transparent (scenarios/paper_b/demo_transparent.yaml),
and the recorded q, qd and tau_o of the plant over the repetition are the demonstration. The
intention is what the subject wants; the demonstration is what the arm did.

The files a lab would bring instead (planners/demos.py documents the layout) are what
:func:`record_healthy` writes: ``demonstrations.parquet`` in the study folder.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from cosim.study import Study, StudyParams, StudyResult
from experiments import figures
from planners.demos import (
    Demonstration,
    ReachTask,
    from_signals,
    healthy_demonstrations,
    resample,
    stack_phase,
    write_demonstrations,
)
from planners.promp import ProMP

log = logging.getLogger(__name__)

#: rest before and after the repetition in each recording episode, s
LEAD_IN_S = 1.0
TAIL_S = 1.0


def write_intention(demo: Demonstration, path: Path, lead_in_s: float = LEAD_IN_S,
                    tail_s: float = TAIL_S) -> float:
    """The intention ``demo.q`` as the human FMU's CSV table (time, one column per channel):
    at rest for ``lead_in_s``, the repetition, then rest again. Returns the table's end."""
    t = np.concatenate([[0.0], demo.t - demo.t[0] + lead_in_s,
                        [demo.duration_s + lead_in_s + tail_s]])
    q = np.vstack([demo.q[:1], demo.q, demo.q[-1:]])
    rows = np.column_stack([t, q])
    path.parent.mkdir(parents=True, exist_ok=True)
    header = "# exocosim: a healthy subject's intention (rad), from planners.demos\n"
    path.write_text(header + "\n".join(",".join(f"{x:.12g}" for x in r) for r in rows) + "\n")
    return float(t[-1])


def record_healthy(study: Study, intentions: list[Demonstration], folder: Path,
                   scenario: str | Path | None = None) -> list[Demonstration]:
    """Run ``scenario`` (a transparent-mode episode, relative to the study's file; None: the
    study's own scenario) once per intention and return what the arm did during each
    repetition as a :class:`Demonstration` (q, qd, tau_o at 1 kHz)."""
    demos = []
    for i, intent in enumerate(intentions):
        table = folder / "intentions" / f"{intent.name}.csv"
        end = write_intention(intent, table)
        run = study.episode([f"name=demo_{intent.name}", "human.intention=1",
                             f"human.table_file={table.resolve()}", f"duration={end:.6f} s"],
                            folder / "episodes", source=scenario)
        if not run.result.complete:
            raise RuntimeError(f"demonstration {intent.name}: the episode stopped at "
                               f"t = {run.result.stopped_at:g} s: {run.result.error}")
        demos.append(from_signals(run.result.signals, n=intent.n, start_s=LEAD_IN_S,
                                  stop_s=LEAD_IN_S + intent.duration_s, name=intent.name))
        log.info("demonstration %d/%d (%s) recorded", i + 1, len(intentions), intent.name)
    return demos


def fit_promp(demos: list[Demonstration], n_basis: int = 15) -> ProMP:
    """The ProMP of Eq. (3)-(7) learned by EM from ``demos`` (resampled to 200 phase points)."""
    q, dq = stack_phase([resample(d) for d in demos])
    return ProMP(demos[0].n, n_basis).fit(q, dq)


class HealthyDemonstrations(Study):
    """Fig. 8: record healthy demonstrations in transparent mode, learn the ProMP from the
    first ``n_train`` and measure how the held-out ones fit its mean +- std (F7)."""

    class Params(StudyParams):
        subjects: int = 3
        repetitions: int = 10
        seed: int = 0
        n_train: int = 7
        task: ReachTask = ReachTask()

    def run(self, out: Path, progress: bool | None = None) -> StudyResult:
        p = self.p
        folder = self.folder(out)
        intentions = healthy_demonstrations(p.subjects, p.repetitions, p.seed, p.task)
        demos = record_healthy(self, intentions, folder)
        write_demonstrations(demos, folder / "demonstrations.parquet")
        order = interleave(demos, p.subjects)
        train, held = order[: p.n_train], order[p.n_train:]
        promp = fit_promp(train)
        promp.save(folder / "promp_healthy.npz")
        q_held = np.stack([resample(d).q for d in held]) if held else None
        figures.promp_band(folder / "fig8_promp.png", {"healthy ProMP": promp},
                           list(q_held) if q_held is not None else [],
                           demo_label="held-out demonstrations",
                           title=f"Paper B, Fig. 8: ProMP of {len(train)} healthy demonstrations")
        lines = [f"{len(demos)} demonstrations in {folder / 'demonstrations.parquet'}",
                 f"ProMP from {len(train)} (EM: {promp.iterations} iterations)"]
        if q_held is not None:
            w1, w2 = promp.fraction_within(q_held, 1.0), promp.fraction_within(q_held, 2.0)
            lines.append(f"held-out ({len(held)}): {100 * w1:.1f} % within 1 sigma, "
                         f"{100 * w2:.1f} % within 2 sigma (F7: 68 +- 10, 95 +- 4)")
            (folder / "fig8_fit.csv").write_text(
                f"within_1_sigma,within_2_sigma,n_train,n_held\n{w1},{w2},{len(train)},"
                f"{len(held)}\n")
        return StudyResult(folder, True, lines)


def interleave(demos: list[Demonstration], subjects: int) -> list[Demonstration]:
    """Subject by subject order -> round robin (s1 r1, s2 r1, s3 r1, s1 r2, ...), so that the
    first k demonstrations cover every subject."""
    per = len(demos) // subjects
    return [demos[s * per + r] for r in range(per) for s in range(subjects)]
