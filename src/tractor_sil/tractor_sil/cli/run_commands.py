"""``tractor-sil run`` and ``compare``: simulate, record, measure, and print the summary."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from tractor_common.errors import ConfigError
from tractor_sil.cli.common import (
    EXIT_CHECK_FAILED,
    EXIT_INTERRUPTED,
    EXIT_OK,
    ProgressBar,
    _new_run_dir,
    integer,
    number,
)


def cmd_run(args: argparse.Namespace) -> int:
    from tractor_sil.analyse.checks import Thresholds
    from tractor_sil.run.session import run_scenario

    faults = fault_plan(args)
    thresholds = Thresholds(number(args.max_path_error, "--max-path-error"), number(args.max_time_error, "--max-time-error"))
    duration = number(args.duration, "--duration")
    if args.scenario is None:
        args.scenario = "straight" if args.program or args.controller == "excitation" else "n_shape"
    label = run_label(args.scenario)
    out = args.out or _new_run_dir(label)
    progress = ProgressBar(label, not args.quiet)

    def announce(simulation: Any, total_s: float) -> None:
        print_profile_replacements(args.config, args.realism)
        print_planner_warnings(simulation)
        print_servo_warning(simulation)
        if simulation.planner_config.feasible_blends and not args.quiet:
            lengths = ", ".join(f"{h:.2f}" for h in simulation.planner.blend_half_lengths)
            print(f"feasible blends: half-lengths {lengths} m" if lengths else "feasible blends: no corners to blend",
                  file=sys.stderr)
        progress.start(total_s)

    if args.command_interface is None and args.realism is not None:
        from tractor_sil.config.files import realism_path
        from tractor_sil.config.realism import load_realism
        from tractor_sil.run.session import servo_selects_ackermann

        if servo_selects_ackermann(load_realism(realism_path(args.realism)), args.config):
            print(f"tractor-sil: note: command_interface ackermann: the profile {args.realism} has an angle servo "
                  "(steer_servo_time_constant > 0) and no command interface is named (--command-interface float64 "
                  "for the rate commands)", file=sys.stderr)
    try:
        outcome = run_scenario(
            args.scenario,
            config=args.config,
            out_dir=out,
            model=args.model,
            controller=args.controller,
            feasible_blends=args.feasible_blends,
            duration=duration,
            record=not args.no_bag,
            plots=not args.no_plots,
            progress=progress,
            stage=progress.stage,
            faults=faults,
            thresholds=thresholds,
            announce=announce,
            realism=args.realism,
            seed=integer(args.seed, "--seed") if args.seed is not None else None,
            actions=operator_actions(args),
            program=args.program,
            command_interface=args.command_interface,
            start=start_options(args),
        )
    finally:
        progress.close()
    interrupted = bool(outcome.metrics.get("interrupted"))
    if not args.quiet and "path_error" in outcome.metrics:
        print(summary_table(outcome.metrics))
    if not args.quiet:
        print(f"{'interrupted: ' if interrupted else ''}wrote {out}")
    for failure in outcome.failed_checks:
        print(f"tractor-sil: check failed: {failure}", file=sys.stderr)
    if interrupted:
        return EXIT_INTERRUPTED
    return EXIT_CHECK_FAILED if outcome.failed_checks else EXIT_OK


def start_options(args: argparse.Namespace) -> dict[str, float]:
    """The ``--start-*`` options given: a start off the line (run/session.py, with_start_options)."""
    given = {"offset": (args.start_offset, "--start-offset"), "heading_error": (args.start_heading_error, "--start-heading-error"),
             "speed": (args.start_speed, "--start-speed")}
    return {name: number(text, option) for name, (text, option) in given.items() if text is not None}  # type: ignore[misc]


def run_label(scenario: str) -> str:
    """A run's name for its folder and progress: the scenario's, or for a plan's scenario.yaml
    the plan's folder (every plan's scenario file has the same name)."""
    path = Path(scenario)
    return path.parent.name if path.name == "scenario.yaml" and path.parent.name else path.stem


def operator_actions(args: argparse.Namespace) -> list[Any]:
    from tractor_sil.run.actions import parse_set_param, parse_times

    return (parse_times("engage", args.engage_at, "--engage-at") + parse_times("disengage", args.disengage_at, "--disengage-at")
            + [parse_set_param(item) for item in args.set_param_at or []])


def print_profile_replacements(config: Any, realism: str | None) -> None:
    """One warning line for each --config value the realism profile replaces (session.profile_replacements)."""
    from tractor_sil.config.realism import profile_replacements

    for line in profile_replacements(config, realism):
        print(f"tractor-sil: warning: {line}", file=sys.stderr)


def print_planner_warnings(simulation: Any) -> None:
    """The planner's warnings, one line each, the scenario's path shown from here when it is below."""
    source = Path(simulation.scenario.source)
    try:
        shown = str(source.resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        shown = str(source)
    for warning in simulation.planner.warnings:
        print(f"tractor-sil: warning: {warning.replace(str(source), shown, 1)}", file=sys.stderr)


def print_servo_warning(simulation: Any) -> None:
    """One line when the world has an angle servo that this run's rate commands bypass."""
    config = simulation.dynamics_config
    if config.steering_servo.enabled and config.command_interface == "float64":
        print("tractor-sil: warning: dynamics_node.steer_servo_time_constant: the angle servo follows angle targets "
              "(command_interface ackermann, isobus or twist); float64's rate commands reach the plant without it",
              file=sys.stderr)


# The main job's comparison: the paper's controller as the paper ran it, the same with blends
# the tractor can follow, and the improved mode (README, "What you should see").
COMPARED_RUNS = (
    ("paper", "paper", False, "paper's fuzzy PID, the scenario's blends"),
    ("paper-feasible", "paper", True, "paper's fuzzy PID, feasible blends"),
    ("improved", "improved", True, "improved fuzzy PID, feasible blends"),
)


PAPER_FIGURES = "the paper reports 1.02 m path and 2.89 m time error (docs/paper_notes.md)"


def cmd_compare(args: argparse.Namespace) -> int:
    from tractor_sil.config.options import check_out_dir
    from tractor_sil.run.session import run_scenario

    out = args.out or _new_run_dir(f"compare-{Path(args.scenario).stem}")
    seed = integer(args.seed, "--seed") if args.seed is not None else None
    for folder, *_ in COMPARED_RUNS:  # every folder checked before the first run writes anything
        check_out_dir(out / folder, "run", ("bag", "metrics.json"))
    outcomes = []
    print_profile_replacements(args.config, args.realism)
    for folder, controller, feasible, label in COMPARED_RUNS:
        progress = ProgressBar(label, True)

        def announce(simulation: Any, total_s: float, progress: ProgressBar = progress) -> None:
            print_planner_warnings(simulation)
            print_servo_warning(simulation)
            progress.start(total_s)

        try:
            outcomes.append(run_scenario(args.scenario, config=args.config, out_dir=out / folder, controller=controller,
                                         feasible_blends=feasible, progress=progress, stage=progress.stage,
                                         announce=announce,
                                         realism=args.realism, seed=seed))
        finally:
            progress.close()
        if outcomes[-1].metrics.get("interrupted"):
            print(f"interrupted: wrote {out}")
            return EXIT_INTERRUPTED
    print(comparison_table([o.metrics for o in outcomes], [label for *_, label in COMPARED_RUNS]))
    print(PAPER_FIGURES)
    print(f"wrote {out}/{{{','.join(folder for folder, *_ in COMPARED_RUNS)}}} (bag/, metrics.json, plots)")
    failures = [(label, f) for (*_, label), o in zip(COMPARED_RUNS, outcomes) for f in o.failed_checks]
    for label, failure in failures:
        print(f"tractor-sil: check failed: {label}: {failure}", file=sys.stderr)
    return EXIT_CHECK_FAILED if failures else EXIT_OK


def comparison_table(runs: Sequence[dict[str, Any]], labels: Sequence[str]) -> str:
    """Runs of one scenario side by side: max / RMS path error and max time error after the
    first 10 s [m], and whether each reached its goal."""
    first = runs[0]
    width = max(map(len, labels))
    rows = [f"{first['scenario']}, {first['model']} model, {first.get('realism') or 'ideal'} world: "
            "errors after the first 10 s [m]",
            f"{'':{width}s}  {'path max':>8s}  {'path rms':>8s}  {'time max':>8s}  goal"]
    for label, metrics in zip(labels, runs):
        path, time = metrics["path_error"], metrics["time_error"]
        goal = "reached" if metrics["reached_goal"] else f"missed by {metrics['final_distance_to_goal_m']:.2f} m"
        rows.append(f"{label:{width}s}  {path['max_after_10s']:8.4f}  {path['rms_after_10s']:8.4f}  "
                    f"{time['max_after_10s']:8.4f}  {goal}")
    return "\n".join(rows)


def fault_plan(args: argparse.Namespace) -> Any:
    from tractor_sil.run.faults import FaultPlan, parse_interval, parse_topic_values

    start, duration = parse_interval(args.freeze_odom, "--freeze-odom")
    position = yaw = 0.0
    if args.odom_noise:
        first, _, second = args.odom_noise.partition(":")
        try:
            position, yaw = float(first), float(second or 0.0)
        except ValueError as exc:
            raise ConfigError(f"--odom-noise {args.odom_noise}: expected SIGMA_M[:SIGMA_RAD], e.g. 0.02:0.005") from exc
    return FaultPlan(
        drop=parse_topic_values(args.drop, "--drop"),
        delay=parse_topic_values(args.delay, "--delay"),
        freeze_start=start,
        freeze_duration=duration,
        odom_position_noise=position,
        odom_yaw_noise=yaw,
        seed=integer(args.seed or "0", "--seed"),
    )


def summary_table(metrics: dict[str, Any]) -> str:
    def f(value: Any) -> str:
        return "-" if value is None else f"{value:.3f}"

    rows = [
        f"scenario {metrics.get('scenario')}  controller {metrics.get('controller')}  model {metrics.get('model')}"
        + (f"  realism {metrics['realism']}" if metrics.get("realism") not in (None, "ideal") else ""),
    ]
    wall = f"  wall {metrics['wall_time_s']:.2f} s  RTF {metrics['realtime_factor']:.0f}x" if "wall_time_s" in metrics else ""
    if metrics.get("excitation"):  # a programme drives no path: how it ended, not path errors
        from tractor_sil.analyse.metrics import excitation_line

        return "\n".join([*rows, excitation_line(metrics["excitation"]), f"sim {metrics['sim_time_s']:.1f} s{wall}"])
    rows.append(f"{'':12s} {'max':>8s} {'rms':>8s} {'max>10s':>8s} {'rms>10s':>8s}   [m]")
    for key in ("path_error", "time_error"):
        e = metrics[key]
        rows.append(f"{key:12s} {f(e['max']):>8s} {f(e['rms']):>8s} {f(e['max_after_10s']):>8s} {f(e['rms_after_10s']):>8s}")
    sensed = metrics.get("sensed")
    if sensed:
        e = sensed["path_error"]
        rows.append(f"(measured against ground truth; {metrics.get('sensed_topic', '/tractor/odom')} said path_error max>10s {f(e['max_after_10s'])} "
                    f"rms>10s {f(e['rms_after_10s'])})")
    acquisition = metrics.get("acquisition")
    if acquisition and not acquisition["started_on_line"]:  # a start off the line: how it came onto it
        from tractor_sil.analyse.acquisition import acquisition_lines

        rows.extend(acquisition_lines(acquisition))
    if metrics.get("field"):  # a planned field's figures
        from tractor_sil.analyse.field_metrics import summary_lines

        rows.extend(summary_lines(metrics["field"]))
    rows.append(f"reached goal {metrics['reached_goal']}  sim {metrics['sim_time_s']:.1f} s{wall}")
    return "\n".join(rows)
