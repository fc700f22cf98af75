"""Where the simulator is restarted: the log's engaged, gap-free stretches cut into windows."""

from __future__ import annotations

import numpy as np

from tractor_sil.analyse.validate.log import ValidationLog
from tractor_sil.analyse.validate.simulate import WARM_UP, Window

MIN_WINDOW_SAMPLES = 5  # a window needs this many odometry and joint samples to be scored


def covered(t_ns: np.ndarray, gap_ns: int) -> list[tuple[int, int]]:
    """The stretches [first, last] [ns] of a series with no gap longer than ``gap_ns``."""
    if t_ns.size == 0:
        return []
    breaks = np.flatnonzero(np.diff(t_ns) > gap_ns)
    starts = np.concatenate([[0], breaks + 1])
    ends = np.concatenate([breaks, [t_ns.size - 1]])
    return [(int(t_ns[a]), int(t_ns[b])) for a, b in zip(starts, ends)]


def intersect(a: list[tuple[int, int]], b: list[tuple[int, int]]) -> list[tuple[int, int]]:
    """The intersection of two sorted lists of disjoint intervals."""
    out, i, j = [], 0, 0
    while i < len(a) and j < len(b):
        start, end = max(a[i][0], b[j][0]), min(a[i][1], b[j][1])
        if start < end:
            out.append((start, end))
        if a[i][1] < b[j][1]:
            i += 1
        else:
            j += 1
    return out


def segments(log: ValidationLog, gap_s: float) -> tuple[list[tuple[int, int]], list[str]]:
    """The stretches validate plays: where the odometry, the joints and the commands all run
    without a gap longer than ``gap_s`` (the simulated tractor's command timeout: a longer one
    would stop it), and the tractor is engaged; and what was left out, in words."""
    gap = round(gap_s * 1e9)
    series = [("odometry", log.odom.t_ns), ("steering angle", log.joints.t_ns), ("steering commands", log.steering.t_ns)]
    if log.drive is not None and log.drive.t_ns is not log.steering.t_ns:
        series.append(("drive commands", log.drive.t_ns))
    stretches: list[tuple[int, int]] = [(-(2**62), 2**62)]
    notes, gapped = [], []
    for name, t in series:
        runs = covered(t, gap)
        if len(runs) > 1:
            gapped.append(name)
        stretches = intersect(stretches, runs)
    if gapped:
        notes.append(f"the log pauses longer than {gap_s:g} s (in the {', the '.join(gapped)}): played in the "
                     f"{len(stretches)} stretches between them, the windows starting afresh after each")
    if log.engaged is not None:
        engaged = intersect(stretches, log.engaged)
        left = sum(e - s for s, e in stretches) - sum(e - s for s, e in engaged)
        if left > 0:
            notes.append(f"{left / 1e9:.1f} s not engaged left out (/tractor/engaged)")
        stretches = engaged
    return stretches, notes


def windows(log: ValidationLog, stretches: list[tuple[int, int]], length_s: float) -> tuple[list[Window], list[str]]:
    """Consecutive windows of ``length_s`` from each stretch's start (the last one shorter), and
    those skipped for having fewer than :data:`MIN_WINDOW_SAMPLES` odometry or joint samples."""
    length, warm = round(length_s * 1e9), round(WARM_UP * 1e9)
    out: list[Window] = []
    skipped: list[str] = []
    for first, last in stretches:
        start = first
        while start < last:
            end = min(start + length, last)
            counts = [int(np.count_nonzero((t >= start) & (t <= end))) for t in (log.odom.t_ns, log.joints.t_ns)]
            if min(counts) >= MIN_WINDOW_SAMPLES:
                out.append(Window(start, end, max(first, start - warm)))
            else:
                skipped.append(f"the window at {(start - log.origin_ns) / 1e9:.1f} s ({(end - start) / 1e9:.2f} s, "
                               f"{counts[0]} odometry and {counts[1]} joint samples) is too short to score "
                               f"(fewer than {MIN_WINDOW_SAMPLES}): skipped")
            start = end
    return out, skipped
