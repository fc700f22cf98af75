"""Where the runner's time goes, for the bench's speed section: cProfile's own time of a run per
component of the system, recorded and unrecorded, and its table on the page."""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

# Where the runner's time goes: cProfile's own time per function, summed by the part of the
# system the function belongs to (profiling slows everything about 2x, evenly enough for shares).
COMPONENTS = (
    ("tractor_dynamics/model.py", "plant model (RK4, eqs. 3, 11-14, servo)"),
    ("tractor_fuzzy_pid/fuzzy.py", "fuzzy inference (Table 1)"),
    ("tractor_fuzzy_pid/", "controller (PID, tracking, logic)"),
    ("tractor_path_planner/", "planner (eqs. 15-21)"),
    ("tractor_dynamics/", "dynamics node logic"),
    ("tractor_common/wire.py", "sample wire (values as received)"),
    ("tractor_common/", "message conversion"),
    ("tractor_sil/record/cdr.py", "CDR serialisation"),
    ("rosbags/", "bag writing (rosbags)"),
    ("tractor_sil/analyse/metrics.py", "metrics trace"),
    ("tractor_sil/run/runner.py", "runner loop and bus"),
)


def profile_breakdown(scenario: str, record: bool = True) -> dict[str, float]:
    """Share of the runner's time [0-1] per component, for a recorded (or unrecorded: the
    sample wire) run of ``scenario``."""
    import cProfile
    import pstats

    from tractor_sil.run.session import run_scenario

    profiler = cProfile.Profile()
    with tempfile.TemporaryDirectory() as folder:
        profiler.enable()
        run_scenario(scenario, out_dir=Path(folder) / "run" if record else None, record=record, plots=False)
        profiler.disable()
    stats = pstats.Stats(profiler).stats  # type: ignore[attr-defined]

    def label_of(function: tuple[str, int, str]) -> str | None:
        name = function[0].replace("\\", "/")
        return next((label for key, label in COMPONENTS if key in name), None)

    shares: dict[str, float] = {}
    total = 0.0
    for function, (_, _, own, _, callers) in stats.items():
        total += own
        label = label_of(function)
        if label is not None:
            shares[label] = shares.get(label, 0.0) + own
            continue
        # Builtins, numpy and generated dataclass code: charge their time to whoever called them.
        charged = 0.0
        for caller, (_, _, time_in_call, _) in callers.items():
            caller_label = label_of(caller) or "other (interpreter, numpy, I/O)"
            shares[caller_label] = shares.get(caller_label, 0.0) + time_in_call
            charged += time_in_call
        if own > charged:
            shares["other (interpreter, numpy, I/O)"] = shares.get("other (interpreter, numpy, I/O)", 0.0) + own - charged
    return dict(sorted(((k, v / total) for k, v in shares.items()), key=lambda kv: -kv[1]))


def time_shares_markdown(speed: dict[str, Any]) -> list[str]:
    return [
        "",
        "## Where the runner's time goes",
        "",
        f"cProfile of a {speed['scenario']} run, own time summed by component, recorded (every topic "
        "built as a message, serialised and written) and unrecorded (a sweep's run: the sample wire):",
        "",
        "| component | recorded | unrecorded |",
        "|---|---|---|",
        *[f"| {name} | {share:.0%} | {speed['time_shares_unrecorded'].get(name, 0.0):.0%} |"
          for name, share in speed["time_shares"].items()],
    ]
