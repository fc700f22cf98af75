"""The paper's two figures for a run: the paths (Figs. 10/12/14) and the x/y errors (11/13/15)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tractor_sil.metrics import Trace, error_series


def _pyplot():  # matplotlib without a screen, imported only when a plot is drawn
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_paths(trace: Trace, path: Path, title: str) -> None:
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 6))
    ax.plot(trace.path[:, 0], trace.path[:, 1], "-", color="0.2", lw=1.5, label="reference path")
    ax.plot(trace.x, trace.y, "--", color="tab:red", lw=1.2, label="tractor path")
    ax.plot(trace.x[:1], trace.y[:1], "o", color="tab:green", label="start")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best")
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_errors(trace: Trace, path: Path, title: str) -> None:
    plt = _pyplot()
    errors = error_series(trace)
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    ax1.plot(errors.t, errors.x_error, color="tab:blue", label="x error (reference - tractor)")
    ax1.plot(errors.t, errors.y_error, color="tab:orange", label="y error (reference - tractor)")
    ax1.set_ylabel("error [m]")
    ax1.grid(True, alpha=0.3)
    ax1.legend(loc="best")
    ax1.set_title(title)
    ax2.plot(errors.t, errors.time_error, color="tab:purple", label="time error")
    ax2.plot(errors.t, errors.path_error, color="tab:red", label="path error")
    ax2.set_xlabel("time [s]")
    ax2.set_ylabel("distance [m]")
    ax2.set_yscale("symlog", linthresh=0.01)
    ax2.grid(True, alpha=0.3)
    ax2.legend(loc="best")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_plots(trace: Trace, out_dir: Path, title: str) -> tuple[Path, Path]:
    out_dir = Path(out_dir)
    paths = out_dir / "path.png", out_dir / "errors.png"
    if np.asarray(trace.t).size:
        plot_paths(trace, paths[0], title)
        plot_errors(trace, paths[1], title)
    return paths
