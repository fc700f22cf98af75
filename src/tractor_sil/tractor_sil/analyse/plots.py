"""The figures of a run: the paths (the paper's Figs. 10/12/14), the errors (Figs. 11/13/15,
plus the signed cross-track error on a scale that reads millimetres and metres), and the
self-tuned gains of both fuzzy PID loops with the steering, the speed and the heading error.

Every series is decimated to what a figure can show (``MAX_POINTS``), so drawing costs the
same for a 10 s run and a 1000 s one.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tractor_sil.analyse.metrics import SKIP_SECONDS, Trace, error_series, signed_cross_track

MAX_POINTS = 2000  # per series: ~3 points per pixel column of an 8-inch figure at 110 dpi
DPI = 110
# The loops whose gains the status reports, by controller: (status key prefix, label).
GAIN_LOOPS = (("distance", "distance loop (eq. 22 -> v1)"), ("heading", "heading loop (eq. 23 -> v2)"),
              ("along", "along-track loop (-> v1)"), ("lateral", "lateral loop (-> curvature)"))


def _pyplot():  # matplotlib without a screen, imported only when a plot is drawn
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def decimate(*series: np.ndarray, limit: int = MAX_POINTS) -> tuple[np.ndarray, ...]:
    """Every k-th sample of aligned series, k chosen so that at most ``limit`` remain."""
    n = len(series[0]) if series else 0
    step = max(1, -(-n // limit))
    return tuple(np.asarray(s)[::step] for s in series)


def _mark_first_seconds(ax, t0: float) -> None:
    ax.axvspan(t0, t0 + SKIP_SECONDS, color="0.9", zorder=0, label=f"first {SKIP_SECONDS:g} s (left out of *_after_10s)")


def _legend(ax, **options) -> None:
    """The axes' legend, when something on them is labelled (an empty legend is a warning)."""
    if ax.get_legend_handles_labels()[0]:
        ax.legend(**options)


def plot_paths(trace: Trace, path: Path, title: str) -> None:
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 6))
    ax.plot(*decimate(trace.path[:, 0], trace.path[:, 1], limit=4 * MAX_POINTS), "-", color="0.2", lw=1.5, label="reference path")
    ax.plot(*decimate(trace.x, trace.y), "--", color="tab:red", lw=1.2, label="tractor path")
    ax.plot(trace.x[:1], trace.y[:1], "o", color="tab:green", label="start")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best")
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)


def _metre_ticks(ax, largest: float) -> None:
    """Symlog ticks at 1 mm, 1 cm, 10 cm, 1 m ... labelled in the unit that reads."""
    ticks = [v for v in (0.001, 0.01, 0.1, 1.0, 10.0, 100.0) if v <= max(largest, 0.001) * 1.5]
    labels = {0.001: "1 mm", 0.01: "1 cm", 0.1: "10 cm", 1.0: "1 m", 10.0: "10 m", 100.0: "100 m"}
    ax.set_yticks([-v for v in reversed(ticks)] + [0.0] + ticks)
    ax.set_yticklabels([f"-{labels[v]}" for v in reversed(ticks)] + ["0"] + [labels[v] for v in ticks])


def plot_errors(trace: Trace, path: Path, title: str) -> None:
    plt = _pyplot()
    errors = error_series(trace)
    t, x_error, y_error, time_error, x, y = decimate(errors.t, errors.x_error, errors.y_error, errors.time_error, trace.x, trace.y)
    cross = signed_cross_track(np.column_stack([x, y]), trace.path)
    t0 = float(errors.t[0])
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8, 7), sharex=True)
    _mark_first_seconds(ax1, t0)
    ax1.plot(t, x_error, color="tab:blue", label="x error (reference - tractor)")
    ax1.plot(t, y_error, color="tab:orange", label="y error (reference - tractor)")
    ax1.set_ylabel("time error components [m]")
    ax1.grid(True, alpha=0.3)
    ax1.legend(loc="best", fontsize="small")
    ax1.set_title(title)
    _mark_first_seconds(ax2, t0)
    ax2.plot(t, cross, color="tab:red", lw=1.0, label="cross-track error (+ left of the path)")
    ax2.plot(t, time_error, color="tab:purple", lw=0.8, alpha=0.7, label="time error (distance to the timed reference)")
    ax2.set_yscale("symlog", linthresh=1e-3, linscale=0.5)  # linear within +-1 mm, logarithmic beyond
    largest = float(np.nanmax(np.abs(np.concatenate([cross, time_error])))) if t.size else 1.0
    _metre_ticks(ax2, largest)
    ax2.set_xlabel("time [s]")
    ax2.set_ylabel("error (symlog)")
    ax2.grid(True, alpha=0.3, which="both")
    ax2.legend(loc="best", fontsize="small")
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)


def plot_gains(trace: Trace, path: Path, title: str) -> bool:
    """The self-tuned Kp, Ki, Kd of each loop the status reports, the steering angle and rate,
    the speed and the heading error; False (nothing drawn) if the bag has no status."""
    loops = [(key, label) for key, label in GAIN_LOOPS if f"{key}_kp" in trace.status]
    if trace.status_t.size == 0:
        return False
    plt = _pyplot()
    rows = len(loops) + 2
    fig, axes = plt.subplots(rows, 1, figsize=(8, 2.1 * rows), sharex=True)
    status_t = trace.status_t
    for ax, (key, label) in zip(axes, loops):
        for gain, color in (("kp", "tab:blue"), ("ki", "tab:green"), ("kd", "tab:red")):
            ax.plot(*decimate(status_t, trace.status[f"{key}_{gain}"]), color=color, label=gain.capitalize())
        ax.set_ylabel("gain")
        ax.set_title(f"{label}: self-tuned gains (Table 1)", fontsize="medium")
        ax.legend(loc="upper right", fontsize="small", ncol=3)
        ax.grid(True, alpha=0.3)
    steer_ax = axes[len(loops)]
    if trace.steer_angle_t.size:
        t, angle, rate = decimate(trace.steer_angle_t, trace.steer_angle, trace.steer_rate)
        steer_ax.plot(t, np.degrees(angle), color="tab:blue", label="steering angle [deg]")
        steer_ax.plot(t, np.degrees(rate), color="tab:orange", lw=0.8, label="steering rate [deg/s]")
    else:
        steer_ax.text(0.5, 0.5, "no /tractor/joint_states", transform=steer_ax.transAxes, ha="center", va="center")
    steer_ax.set_ylabel("deg, deg/s")
    _legend(steer_ax, loc="upper right", fontsize="small", ncol=2)
    steer_ax.grid(True, alpha=0.3)
    speed_ax = axes[len(loops) + 1]
    speed_ax.plot(*decimate(trace.t, trace.speed), color="tab:green", label="speed v1")
    speed_ax.set_ylabel("speed v1 [m/s]", color="tab:green")
    speed_ax.set_xlabel("time [s]")
    handles, labels = speed_ax.get_legend_handles_labels()
    if "heading_error" in trace.status:  # each controller's own (the status says which it uses)
        heading_ax = speed_ax.twinx()
        heading_ax.plot(*decimate(status_t, np.degrees(trace.status["heading_error"])), color="tab:purple",
                        lw=0.8, label="heading error the controller uses")
        heading_ax.set_ylabel("heading error [deg]", color="tab:purple")
        more_handles, more_labels = heading_ax.get_legend_handles_labels()
        handles, labels = handles + more_handles, labels + more_labels
    speed_ax.legend(handles, labels, loc="upper right", fontsize="small", ncol=2)
    speed_ax.grid(True, alpha=0.3)
    axes[0].figure.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return True


def write_plots(trace: Trace, out_dir: Path, title: str) -> list[Path]:
    """``path.png``, ``errors.png`` and (when the bag has the status) ``gains.png``."""
    out_dir = Path(out_dir)
    written: list[Path] = []
    if np.asarray(trace.t).size:
        plot_paths(trace, out_dir / "path.png", title)
        plot_errors(trace, out_dir / "errors.png", title)
        written = [out_dir / "path.png", out_dir / "errors.png"]
        if plot_gains(trace, out_dir / "gains.png", title):
            written.append(out_dir / "gains.png")
    return written
