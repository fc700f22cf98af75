"""``tractor-sil validate`` from end to end: bag -> windows -> the simulator on each -> scores,
with validation.json and validate.png written."""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any, Protocol

from tractor_common.errors import BagError, ConfigError
from tractor_sil.analyse.validate.log import ValidationLog, log_from_bag
from tractor_sil.analyse.validate.result import Validation, WindowResult, compare_window, score
from tractor_sil.analyse.validate.simulate import simulate_window, simulator_config
from tractor_sil.analyse.validate.windows import MIN_WINDOW_SAMPLES, segments, windows

DEFAULT_WINDOW = 5.0  # [s]
ANGLE_MARGIN = 0.0087  # [rad] 0.5 deg: a steering angle logged this far beyond the limit is not noise


class Progress(Protocol):
    """What is told how far validate is (the CLI's progress bar)."""

    def start(self, total_s: float) -> None: ...

    def __call__(self, fraction: float) -> None: ...


def validate_bag(bag: Path, realism: str, window_s: float = DEFAULT_WINDOW, out_dir: Path | None = None,
                 plots: bool = True, progress: Progress | None = None) -> Validation:
    """Play ``bag``'s commands through the simulated tractor of profile ``realism`` in windows of
    ``window_s``; with ``out_dir`` write validation.json (and validate.png) there, only once
    everything is computed."""
    started = time.perf_counter()
    profile = _profile(realism, window_s)  # a misspelt profile is said before the bag is read
    log = log_from_bag(bag)
    result = validate_log(log, realism, window_s, profile, progress)
    result.wall_time_s = time.perf_counter() - started
    if out_dir is not None:
        out_dir = Path(out_dir)
        document = json.dumps(result.as_json(), indent=2, allow_nan=False) + "\n"
        out_dir.mkdir(parents=True, exist_ok=True)
        if plots:
            from tractor_sil.analyse.validate.figure import write_figure

            write_figure(result, log, out_dir / "validate.png")
        (out_dir / "validation.json").write_text(document, encoding="utf-8")
    return result


def _profile(realism: str, window_s: float) -> tuple[Path, dict[str, dict[str, Any]]]:
    from tractor_sil.config.files import realism_path
    from tractor_sil.config.realism import load_realism

    if not window_s > 0.0:
        raise ConfigError(f"--window: expected a duration > 0 s, got {window_s!r}")
    path = realism_path(realism)
    return path, load_realism(path)


def validate_log(log: ValidationLog, realism: str, window_s: float = DEFAULT_WINDOW,
                 profile: tuple[Path, dict[str, dict[str, Any]]] | None = None,
                 progress: Progress | None = None) -> Validation:
    """:func:`validate_bag` of a log already read (``profile``: the profile's file and values,
    if already loaded; ``progress``: told the log's seconds to play, then the share played)."""
    profile_file, values = profile or _profile(realism, window_s)
    config, open_loop = simulator_config(log, values, str(profile_file))
    stretches, notes = segments(log, config.command_timeout)
    if not stretches:
        why = ("the tractor is never engaged (/tractor/engaged) where they all run" if log.engaged is not None else
               f"they never run together without a gap longer than {config.command_timeout:g} s")
        raise BagError(f"{log.bag}: nothing to validate: the odometry, the steering angle and the steering commands "
                       f"overlap nowhere: {why}")
    chosen, skipped = windows(log, stretches, window_s)
    if not chosen:
        raise BagError(f"{log.bag}: no window of {window_s:g} s holds {MIN_WINDOW_SAMPLES} odometry and joint samples "
                       "(a longer --window, or a log at a higher rate)")
    notes = log.notes + open_loop + notes + _range_notes(log, config.plant.tractor.max_steer_angle)
    total = sum(w.end_ns - w.start_ns for w in chosen)
    if progress is not None:
        progress.start(total / 1e9)
    results, done = [], 0
    for w in chosen:
        results.append(compare_window(w, simulate_window(config, log, w), log.odom.t_ns, log.odom.values,
                                      log.joints.t_ns, log.joints.values["angle"], log.origin_ns))
        done += w.end_ns - w.start_ns
        if progress is not None:
            progress(done / total)
    notes += sign_notes(results, log.unscored)
    steering = (f"{log.steering_topic} angle targets" if log.steering_kind == "angle"
                else f"{log.steering_topic} steering rates")
    name = profile_file.stem if realism == profile_file.stem else str(profile_file)
    return Validation(str(log.bag), name, window_s, steering, log.drive_source, results, score(results, log.unscored),
                      sum(r.duration_s for r in results), notes, skipped)


def _range_notes(log: ValidationLog, max_angle: float) -> list[str]:
    """What the simulated tractor cannot do that the log did: its steering beyond the limit (by
    more than a sensor's noise and resolution, :data:`ANGLE_MARGIN`)."""
    import math

    import numpy as np

    reached = float(np.max(np.abs(log.joints.values["angle"])))
    if reached > max_angle + ANGLE_MARGIN:
        return [f"the log's steering angle reaches {math.degrees(reached):.1f} deg, beyond the simulated tractor's "
                f"max_steer_angle {math.degrees(max_angle):.1f} deg: the simulator stops there"]
    return []


def sign_notes(results: list[WindowResult], unscored: frozenset[str] = frozenset()) -> list[str]:
    """The flipped-sign signature (a ``scale: -1`` missing or extra in the column map): the
    simulated signal fits the logged one with its sign flipped twice as well as without
    (RMS), where the simulation is worse than the log's mean (NRMSE over 1)."""
    import numpy as np

    notes = []
    keys = {"steering_angle": "steering_angle or steering_command",
            "yaw_rate": "yaw_rate (or on both steering_angle and steering_command)"}
    for key, mapped in keys.items():
        if key in unscored or not results:
            continue
        logged = np.concatenate([r.logged[key] for r in results])
        simulated = np.concatenate([r.simulated[key] for r in results])
        straight, flipped = (float(np.sqrt(np.mean((simulated + sign * logged) ** 2))) for sign in (-1.0, 1.0))
        spread = float(np.std(logged))
        if spread > 0.0 and straight > spread and flipped < 0.5 * straight:
            notes.append(f"the logged {key} turns against the simulated one (NRMSE {straight / spread:.2f}, "
                         f"{flipped / spread:.2f} with its sign flipped): a scale -1 missing or extra on {mapped} "
                         "in the column map? (import-log's warnings say which)")
    return notes
