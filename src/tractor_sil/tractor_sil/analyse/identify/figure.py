"""The figure of an identification (identify.png): each fit's response beside the measured one."""

from __future__ import annotations

import math
from pathlib import Path

from tractor_sil.analyse.identify.result import Identification


def write_figure(result: Identification, path: Path) -> None:
    """identify.png: each model's measured and modelled response, and the residuals."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fits = [fit for fit in result.fits if fit.t is not None]
    labels = {"steering": ("steering angle [deg]", math.degrees(1.0)), "drive": ("wheel speed [m/s]", 1.0),
              "yaw": ("yaw rate [deg/s]", math.degrees(1.0))}
    fig, axes = plt.subplots(max(1, len(fits)), 2, figsize=(13, 3.2 * max(1, len(fits))), squeeze=False,
                             gridspec_kw={"width_ratios": [3, 1.4]})
    for row, fit in zip(axes, fits):
        assert fit.t is not None and fit.measured is not None and fit.modelled is not None
        label, scale = labels[fit.name]
        row[0].plot(fit.t, fit.measured * scale, lw=0.8, label="measured")
        row[0].plot(fit.t, fit.modelled * scale, lw=0.8, label="model")
        if fit.held_out is not None and fit.held_out.any():
            row[0].fill_between(fit.t, 0, 1, where=fit.held_out, color="0.9", transform=row[0].get_xaxis_transform(),
                                label="held out")
        quality = f"NRMSE held out {fit.nrmse_held_out:.3f}" if fit.nrmse_held_out is not None else ""
        row[0].set(ylabel=label, title=f"{fit.name}: {quality}")
        row[0].legend(loc="upper right", fontsize=7)
        row[1].plot(fit.t, (fit.measured - fit.modelled) * scale, lw=0.5, color="C3")
        row[1].set(title="residual", ylabel=label)
    axes[-1][0].set_xlabel("time [s]")
    axes[-1][1].set_xlabel("time [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
