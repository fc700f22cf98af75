"""validate.png: the simulated tractor against the log, window by window (steering angle, yaw
rate, heading against time; the paths)."""

from __future__ import annotations

from pathlib import Path

from tractor_sil.analyse.plots import DPI, decimate
from tractor_sil.analyse.validate.log import ValidationLog
from tractor_sil.analyse.validate.result import SIGNALS, Validation


def write_figure(result: Validation, log: ValidationLog, path: Path) -> None:
    """Logged signals in grey, each window's simulation in colour from the log's state at its
    start (a dot), the windows' NRMSE in the titles."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(14, 9))
    grid = fig.add_gridspec(3, 2, width_ratios=(2.2, 1.0))
    axes = [fig.add_subplot(grid[i, 0]) for i in range(3)]
    path_ax = fig.add_subplot(grid[:, 1])
    origin = log.origin_ns
    odom_t = (log.odom.t_ns - origin) / 1e9
    logged = {"steering_angle": ((log.joints.t_ns - origin) / 1e9, log.joints.values["angle"]),
              "yaw_rate": (odom_t, log.odom.values["yaw_rate"]), "heading": (odom_t, log.odom.values["yaw"])}
    for ax, (key, words, unit, factor) in zip(axes, SIGNALS):
        t, v = logged[key]
        ax.plot(*decimate(t, v * factor), color="0.6", lw=2.0, label="log")
        for i, r in enumerate(result.windows):
            times = r.joint_t if key == "steering_angle" else r.odom_t
            simulated = r.simulated[key]
            if key == "heading":  # on the log's unwrapped heading, the error wrapped
                simulated = r.logged[key] + r.error(key)
            ax.plot(*decimate(times, simulated * factor, limit=400), color="tab:red", lw=0.9,
                    label="simulated from the log's state" if i == 0 else None)
            ax.plot(times[:1], simulated[:1] * factor, ".", color="tab:red", ms=4)
        for r in result.windows:
            ax.axvline(r.start_s, color="0.85", lw=0.6, zorder=0)
        o = result.overall[key]
        quality = (f"NRMSE {o['nrmse']:.3f}, worst window {o['worst_window_nrmse']:.3f}" if o["nrmse"] is not None
                   else "not in the log, not scored" if o.get("not_in_log") else "NRMSE n/a")
        ax.set(ylabel=f"{words} [{unit}]", title=f"{words}: {quality}")
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("time [s from the log's start]")
    path_ax.plot(*decimate(log.odom.values["x"], log.odom.values["y"]), color="0.6", lw=2.0, label="log")
    for i, r in enumerate(result.windows):
        path_ax.plot(r.simulated["x"], r.simulated["y"], color="tab:red", lw=0.9,
                     label="simulated windows" if i == 0 else None)
        path_ax.plot(r.logged["x"][:1], r.logged["y"][:1], ".", color="tab:red", ms=4)
    d = result.overall["position_drift"]
    drift = ("not in the log" if d.get("not_in_log") else
             f"drift at a window's end\nmean {d['mean_m']:.3f} m, worst {d['max_m']:.3f} m")
    path_ax.set(xlabel="x [m]", ylabel="y [m]", title=f"path: {drift}")
    path_ax.set_aspect("equal", adjustable="datalim")
    path_ax.grid(True, alpha=0.3)
    path_ax.legend(loc="best", fontsize=8)
    fig.suptitle(f"{Path(result.bag).name} against {result.profile}: {len(result.windows)} windows of "
                 f"{result.window_s:g} s, open loop from the log's state ({result.played_s:.0f} s)")
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
