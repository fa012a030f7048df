"""The ``--plot`` figure of ``ocra_drake.sim``: task errors, torque ratio, base height."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ocra_drake.sim.report import SimSeries


def plot_series(
    series: SimSeries, path: str | Path, *, title: str = "", floating_base: bool = True
) -> None:
    """Writes a PNG with the task errors, the torque ratio and (for a floating base) the
    base height over time.

    Args:
        series: The run's time series.
        path: The PNG file.
        title: The figure's title.
        floating_base: False for a robot welded to the world: no base-height panel.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = 3 if floating_base else 2
    fig, axes = plt.subplots(
        panels, 1, sharex=True, figsize=(8, 8 if floating_base else 6),
        height_ratios=[2, 1, 1][:panels],
    )  # fmt: skip
    for name, errors in series.task_errors.items():
        axes[0].semilogy(series.time, np.maximum(errors, 1e-9), label=name)
    axes[0].set_ylabel("task error (m or rad)")
    axes[0].legend(fontsize="small")
    axes[0].set_title(title)
    axes[1].plot(series.time, series.torque_ratio)
    axes[1].axhline(1.0, color="r", linewidth=0.8)
    axes[1].set_ylabel("max |τ|/limit")
    if floating_base:
        axes[2].plot(series.time, series.base_height)
        axes[2].set_ylabel("base height (m)")
    axes[-1].set_xlabel("time (s)")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=100, format="png")
    plt.close(fig)
