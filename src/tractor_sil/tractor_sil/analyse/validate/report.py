"""What ``tractor-sil validate`` prints: the windows' table and the plain summary a user reads
before trusting a simulated result for the tractor of the log."""

from __future__ import annotations

from tractor_sil.analyse.validate.result import SIGNALS, Validation

TABLE_ROWS = 40  # more windows than this: the worst ones only (all of them in validation.json)


def _number(value: float | None) -> str:
    return "n/a" if value is None else f"{value:.3f}"


def _drift(value: float | None, width: int) -> str:
    return f"{'n/a':>{width}}" if value is None else f"{value:{width}.3f}"


def summary_lines(result: Validation) -> list[str]:
    """The header, the windows' table and one line per signal and for the drift."""
    lines = [f"validate {result.bag} against the simulator of {result.profile}: {len(result.windows)} windows of "
             f"{result.window_s:g} s ({result.played_s:.1f} s of log), each from the log's state",
             f"steering: {result.steering}; drive: {result.drive}"]
    rows = result.windows
    if len(rows) > TABLE_ROWS:
        rows = sorted(sorted(rows, key=lambda r: -(r.nrmse["steering_angle"] or 0.0))[:10], key=lambda r: r.start_s)
        lines.append(f"the 10 windows of the largest steering-angle NRMSE (all {len(result.windows)} in validation.json):")
    lines.append(f"{'start [s]':>10} {'length [s]':>10} {'NRMSE: steering':>16} {'yaw rate':>9} {'heading':>8} "
                 f"{'drift [m]':>10} {'across [m]':>11}")
    for r in rows:
        lines.append(f"{r.start_s:10.1f} {r.duration_s:10.1f} {_number(r.nrmse['steering_angle']):>16} "
                     f"{_number(r.nrmse['yaw_rate']):>9} {_number(r.nrmse['heading']):>8} {_drift(r.drift_m, 10)} "
                     f"{_drift(r.cross_drift_m, 11)}")
    for key, words, unit, factor in SIGNALS:
        o = result.overall[key]
        if o.get("not_in_log"):
            lines.append(f"{words}: not in the log, not scored")
            continue
        if o["nrmse"] is None:
            lines.append(f"{words} NRMSE n/a (the logged {words} does not vary), RMS {o['rms'] * factor:.3g} {unit}")
            continue
        lines.append(f"{words} NRMSE {o['nrmse']:.3f} (worst window {o['worst_window_nrmse']:.3f} at "
                     f"{o['worst_window_start_s']:.0f} s), RMS {o['rms'] * factor:.3g} {unit}")
    d = result.overall["position_drift"]
    if d.get("not_in_log"):
        lines.append("position drift: the log has no position, not scored")
    else:
        lines.append(f"position drift at a window's end: mean {d['mean_m']:.3f} m, worst {d['max_m']:.3f} m at "
                     f"{d['worst_window_start_s']:.0f} s (across the heading: worst {d['max_across_m']:.3f} m)")
    lines.append("NRMSE: RMS of simulated minus logged over the logged signal's standard deviation on all windows "
                 "(identify's); 0: the simulator reproduces the log, 1: no better than the log's mean")
    return lines
