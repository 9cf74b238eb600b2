"""Paper B, Step 4 (Fig. 10, 11): iterative individualization of the ProMP from the patient.

One command runs the loop (``exocosim run scenarios/paper_b/fig10_individualize.yaml``):

1. Healthy demonstrations: recorded in transparent mode (experiments/demonstrations.py), or
   read from a file a lab brings (``demonstrations``).
2. The initial ProMP: EM on ``n_initial`` of them (round robin over the subjects); the VAE
   grader: trained on all of them (x = [q; tau_o]) and calibrated (healthy 99th percentile 2.5).
3. Each repetition is one run of the episode (this scenario): the impaired wearer, the MPC
   planner on the current ProMP, the variable-impedance controller. Its recorded motion over
   the task is a new demonstration; RMSE_j = RMS(q_j,actual - q_j,plan) on the phase grid, the
   plan being the ProMP mean used for that repetition (PAPER_B.md Sec. 4.8).
4. Stop when every joint's RMSE < ``stop_rmse_deg`` (2 deg), or after ``max_repetitions``;
   otherwise EM with all demonstrations, equally weighted (warm start), and repeat.
5. Fig. 11: the original and the individualized plan on the same wearer, side by side:
   RMSE(q - q_d), mean |tau_e|, mean w.

The study folder holds every episode's run folder, ``repetitions.csv`` (RMSE per repetition
per joint), the ProMP of every repetition (``promp_<k>.npz``), the VAE (``vae.npz``), the
figures and ``fig11.csv``. The paper counts 43 demonstrations; it is ambiguous whether the
initial 7 are included, so both counts are reported.
"""

from __future__ import annotations

import logging
import math
from pathlib import Path

import numpy as np
import pandas as pd

from cosim.study import Study, StudyParams, StudyResult
from experiments import figures
from experiments.demonstrations import fit_promp, interleave, record_healthy
from planners.demos import (
    ReachTask,
    from_signals,
    healthy_demonstrations,
    read_demonstrations,
    resample,
    write_demonstrations,
)
from planners.promp import ProMP
from planners.vae import VAEGrader

log = logging.getLogger(__name__)
_DEG = math.pi / 180.0


class Individualization(Study):
    """The loop of Step 4 (see the module docstring). Component names in the episode: the
    plant ``plant`` (q, tau_o recorded), the planner ``planner`` (promp_file, start_s,
    duration_s; q_d recorded), the grader ``grader`` (weights_file), the wearer ``human``
    (tau recorded) and the controller ``controller`` (w recorded)."""

    class Params(StudyParams):
        #: the transparent-mode scenario that records healthy demonstrations (relative to
        #: this scenario), used when ``demonstrations`` is not given
        healthy_scenario: str = "demo_transparent.yaml"
        demonstrations: str | None = None
        subjects: int = 3
        repetitions: int = 10
        seed: int = 0
        task: ReachTask = ReachTask()
        n_initial: int = 7
        n_basis: int = 15
        vae_steps: int = 4000
        max_repetitions: int = 80
        stop_rmse_deg: float = 2.0
        #: the task's start and playback duration in the episode (the planner's start_s and
        #: duration_s); the episode runs start + duration + tail
        start_s: float = 1.0
        duration_s: float = 6.0
        tail_s: float = 1.0
        compare: bool = True

    def run(self, out: Path, progress: bool | None = None) -> StudyResult:
        p = self.p
        folder = self.folder(out)
        healthy = self._healthy(folder)
        order = interleave(healthy, p.subjects) if p.demonstrations is None else healthy
        promp = fit_promp(order[: p.n_initial], p.n_basis)
        first = promp.save(folder / "promp_00.npz")
        vae = self._grader(healthy, folder)
        rows, rmse_table = [], []
        plan_file = first
        stopped = False
        for k in range(1, p.max_repetitions + 1):
            used = ProMP.load(plan_file)
            run = self._episode(f"rep_{k:02d}", plan_file, vae, folder / "episodes")
            demo = from_signals(run.result.signals, n=used.n, start_s=p.start_s,
                                stop_s=p.start_s + p.duration_s, name=f"patient_{k:02d}")
            phase = resample(demo)
            rmse = used.rmse(phase.q) / _DEG
            rmse_table.append(rmse)
            rows.append({"repetition": k, "demonstrations_in_plan": used.k,
                         **{f"rmse_deg[{j + 1}]": r for j, r in enumerate(rmse)},
                         **episode_measures(run.result.signals, used.n, p.start_s,
                                            p.start_s + p.duration_s)})
            log.info("repetition %d: RMSE %s deg", k, np.round(rmse, 2))
            if rmse.max() < p.stop_rmse_deg:
                stopped = True
                break
            promp.append(phase.q, phase.dq_dz)                # EM, warm start
            plan_file = promp.save(folder / f"promp_{k:02d}.npz")
        table = pd.DataFrame(rows)
        table.to_csv(folder / "repetitions.csv", index=False)
        rmse_deg = np.array(rmse_table)
        figures.rmse_per_repetition(folder / "fig10_rmse.png", rmse_deg, p.stop_rmse_deg)
        final = ProMP.load(plan_file)
        figures.promp_band(folder / "fig10_promp.png",
                           {"original": ProMP.load(first), "individualized": final},
                           title="Paper B, Fig. 10: the ProMP before and after")
        n_patient = len(rows) - (1 if stopped else 0)
        lines = [f"{len(rows)} repetitions; stopped: {stopped} (RMSE of every joint < "
                 f"{p.stop_rmse_deg:g} deg)",
                 f"final RMSE per joint: {np.round(rmse_deg[-1], 2).tolist()} deg",
                 f"demonstrations in the final plan: {final.k} including the initial "
                 f"{p.n_initial}, {final.k - p.n_initial} from the patient (paper: 43); "
                 f"patient repetitions learned from: {n_patient}"]
        if p.compare:
            lines += self._compare(first, plan_file, vae, folder)
        return StudyResult(folder, stopped, lines)

    # -- the parts ---------------------------------------------------------------------------
    def _healthy(self, folder: Path) -> list:
        p = self.p
        if p.demonstrations is not None:
            return read_demonstrations(self.resolve(p.demonstrations))
        intentions = healthy_demonstrations(p.subjects, p.repetitions, p.seed, p.task)
        demos = record_healthy(self, intentions, folder / "healthy", p.healthy_scenario)
        write_demonstrations(demos, folder / "demonstrations.parquet")
        return demos

    def _grader(self, demos: list, folder: Path) -> Path:
        q = np.concatenate([d.q for d in demos])
        tau = np.concatenate([d.tau_o for d in demos])
        grader = VAEGrader(q.shape[1], seed=self.p.seed).fit(q, tau, steps=self.p.vae_steps)
        return grader.save(folder / "vae.npz")

    def _episode(self, name: str, promp_file: Path, vae: Path, out: Path):  # noqa: ANN202
        p = self.p
        run = self.episode([f"name={name}", f"planner.promp_file={promp_file.resolve()}",
                            f"grader.weights_file={vae.resolve()}",
                            f"planner.start_s={p.start_s}", f"planner.duration_s={p.duration_s}",
                            f"duration={p.start_s + p.duration_s + p.tail_s} s"], out)
        if not run.result.complete:
            raise RuntimeError(f"episode {name} stopped at t = {run.result.stopped_at:g} s: "
                               f"{run.result.error}")
        return run

    def _compare(self, original: Path, individual: Path, vae: Path, folder: Path) -> list[str]:
        """Fig. 11: both plans on the same wearer."""
        values = {}
        for label, plan in (("original", original), ("individualized", individual)):
            run = self._episode(f"fig11_{label}", plan, vae, folder / "fig11")
            values[label] = episode_measures(run.result.signals, ProMP.load(plan).n,
                                             self.p.start_s, self.p.start_s + self.p.duration_s)
        pd.DataFrame(values).T.to_csv(folder / "fig11.csv")
        figures.bars(folder / "fig11.png", values, "Paper B, Fig. 11: original vs "
                     "individualized plan, same wearer")
        return [f"Fig. 11 {m}: original {values['original'][m]:.4g}, individualized "
                f"{values['individualized'][m]:.4g}" for m in values["original"]]


def episode_measures(signals: pd.DataFrame, n: int, start_s: float | None = None,
                     stop_s: float | None = None) -> dict[str, float]:
    """Fig. 11's measures of one episode over [start_s, stop_s]: RMSE(q - q_d) in rad (all
    joints), mean |tau_e| in N.m, mean w."""
    df = signals
    if start_s is not None:
        t = df.index.to_numpy()
        df = df[(t >= start_s - 1e-12) & (t <= (stop_s if stop_s is not None else t[-1]) + 1e-12)]
    q = df[[f"plant.q[{i}]" for i in range(1, n + 1)]].to_numpy()
    q_d = df[[f"planner.q_d[{i}]" for i in range(1, n + 1)]].to_numpy()
    tau_e = df[[f"human.tau[{i}]" for i in range(1, n + 1)]].to_numpy()
    return {"rmse_rad": float(np.sqrt(np.mean((q - q_d) ** 2))),
            "mean_abs_tau_e_nm": float(np.mean(np.abs(tau_e))),
            "mean_w": float(df["controller.w"].mean())}
