"""The trained files paper B's single-run scenarios start from (scenarios/paper_b/data/):
``promp_healthy.npz``, the ProMP of 7 healthy demonstrations, and ``vae_healthy.npz``, the VAE
grader trained on all of them. The studies (fig8_promp.yaml, fig10_individualize.yaml) learn
their own from fresh recordings; these are what ``exocosim run scenarios/paper_b/episode.yaml``
and the evaluation tests use, regenerated only on purpose:

    python -m experiments.paper_b_data [DEMONSTRATIONS]   # a recorded set, or records one

DEMONSTRATIONS is a ``demonstrations.parquet`` written by fig8_promp.yaml's study; without it
the healthy demonstrations are recorded first (3 subjects x 10 repetitions, about 4 minutes).
"""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

import numpy as np

from experiments.demonstrations import fit_promp, interleave
from planners.demos import read_demonstrations
from planners.vae import VAEGrader

DATA = Path(__file__).resolve().parents[1] / "scenarios" / "paper_b" / "data"
SUBJECTS, N_INITIAL, SEED, VAE_STEPS = 3, 7, 0, 4000


def make(demos: list, out: Path = DATA) -> tuple[Path, Path]:
    out.mkdir(parents=True, exist_ok=True)
    promp = fit_promp(interleave(demos, SUBJECTS)[:N_INITIAL]).save(out / "promp_healthy.npz")
    q = np.concatenate([d.q for d in demos])
    tau = np.concatenate([d.tau_o for d in demos])
    vae = VAEGrader(q.shape[1], seed=SEED).fit(q, tau, steps=VAE_STEPS)
    return promp, vae.save(out / "vae_healthy.npz")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("demonstrations", nargs="?", type=Path, default=None)
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    if args.demonstrations is None:
        from cosim.api import run_study

        res = run_study(DATA.parent / "fig8_promp.yaml", out=Path("results"))
        args.demonstrations = res.folder / "demonstrations.parquet"
    for path in make(read_demonstrations(args.demonstrations)):
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
