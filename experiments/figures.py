"""Figures of paper B's studies (matplotlib, written as PNG next to the study's tables)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from planners.promp import ProMP

JOINTS = ("J1 abduction", "J2 flexion", "J4 elbow")


def _plt():  # noqa: ANN202 - the pyplot module, headless
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def promp_band(path: Path, promps: dict[str, ProMP], demos: Sequence[np.ndarray] = (),
               demo_label: str = "demonstrations", title: str = "") -> Path:
    """Per joint: each ProMP's mean +- 2 std over the phase, and demonstrations (N_z, n) on
    z = linspace(0, 1, N_z) as thin lines (Fig. 8 and Fig. 10 of paper B)."""
    plt = _plt()
    first = next(iter(promps.values()))
    n = first.n
    z = np.linspace(0.0, 1.0, 200)
    fig, axes = plt.subplots(1, n, figsize=(4.2 * n, 3.4), squeeze=False)
    for j, ax in enumerate(axes[0]):
        for d in demos:
            zd = np.linspace(0.0, 1.0, d.shape[0])
            ax.plot(zd, np.rad2deg(d[:, j]), color="0.6", lw=0.6)
        if demos:
            ax.plot([], [], color="0.6", lw=0.6, label=demo_label)
        for (label, pm), color in zip(promps.items(), ("C0", "C3", "C2", "C1")):
            tr = pm.trajectory(z, 1.0)
            mean, std = np.rad2deg(tr["q"][:, j]), np.rad2deg(tr["q_std"][:, j])
            ax.fill_between(z, mean - 2 * std, mean + 2 * std, color=color, alpha=0.2)
            ax.plot(z, mean, color=color, label=f"{label} mean +- 2 std")
        ax.set_title(JOINTS[j] if n == len(JOINTS) else f"joint {j + 1}")
        ax.set_xlabel("phase z")
        ax.set_ylabel("deg")
    axes[0][0].legend(fontsize=7)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def rmse_per_repetition(path: Path, rmse_deg: np.ndarray, stop_deg: float) -> Path:
    """RMSE of every joint per repetition (rows), with the stop threshold (Fig. 10 text)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 3.4))
    k = np.arange(1, rmse_deg.shape[0] + 1)
    for j in range(rmse_deg.shape[1]):
        ax.plot(k, rmse_deg[:, j], marker=".", label=JOINTS[j] if rmse_deg.shape[1] == 3
                else f"joint {j + 1}")
    ax.axhline(stop_deg, color="k", ls="--", lw=0.8, label=f"stop: {stop_deg:g} deg")
    ax.set_xlabel("repetition")
    ax.set_ylabel("RMSE(actual - plan) [deg]")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def bars(path: Path, values: dict[str, dict[str, float]], title: str = "") -> Path:
    """Grouped bars: one group per measure, one bar per variant (Fig. 11)."""
    plt = _plt()
    measures = list(next(iter(values.values())))
    fig, axes = plt.subplots(1, len(measures), figsize=(3.2 * len(measures), 3.2),
                             squeeze=False)
    for ax, m in zip(axes[0], measures):
        names = list(values)
        ax.bar(names, [values[v][m] for v in names], color=["C0", "C3", "C2"][:len(names)])
        ax.set_title(m, fontsize=9)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
