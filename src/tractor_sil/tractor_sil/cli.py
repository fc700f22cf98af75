"""``tractor-sil``: run a scenario, report on or replay a bag, benchmark, list scenarios and parameters.

Exit status: 0 success, 1 a check failed (``replay`` found a difference), 2 bad input (the
message names the file, key or topic), 130 interrupted (the bag and metrics are still written).
"""

from __future__ import annotations

import argparse
import datetime
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from tractor_common.errors import TractorSilError

EXIT_OK, EXIT_CHECK_FAILED, EXIT_BAD_INPUT, EXIT_INTERRUPTED = 0, 1, 2, 130


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except TractorSilError as exc:
        print(f"tractor-sil: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("tractor-sil: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="tractor-sil", description="Tractor path-tracking software-in-the-loop (ROS-free runner and bag tools)."
    )
    sub = parser.add_subparsers(dest="command", required=True)

    run = sub.add_parser("run", help="simulate a scenario, record the bag, write metrics and plots")
    run.add_argument("--scenario", default="n_shape", help="scenario name in config/scenarios or a YAML path (default: n_shape)")
    run.add_argument("--config", type=Path, default=None, help="ROS 2 parameter file (default: config/tractor.yaml)")
    run.add_argument("--out", type=Path, default=None, help="output folder (default: a new folder under runs/)")
    run.add_argument("--model", choices=("dynamic", "kinematic"), default=None, help="plant model (default: from the config)")
    run.add_argument("--controller", default=None, help="tracking controller (default: from the config)")
    run.add_argument("--feasible-blends", action="store_true", help="size every corner blend so the tractor can follow it")
    run.add_argument("--duration", type=float, default=None, help="simulated seconds (default: trajectory + 10 s)")
    run.add_argument("--no-bag", action="store_true", help="do not record a bag (metrics and plots only)")
    run.add_argument("--no-plots", action="store_true", help="do not draw path.png and errors.png")
    run.add_argument("--quiet", action="store_true", help="no progress bar and no summary")
    faults = run.add_argument_group("fault injection")
    faults.add_argument("--drop", action="append", metavar="TOPIC:FRACTION", help="drop a fraction of a topic's messages (e.g. odom:0.2)")
    faults.add_argument("--delay", action="append", metavar="TOPIC:SECONDS", help="deliver a topic's messages late (e.g. cmd_drive:0.1)")
    faults.add_argument("--freeze-odom", metavar="START:DURATION", help="odometry repeats its last message from START for DURATION seconds")
    faults.add_argument("--odom-noise", metavar="SIGMA_M[:SIGMA_RAD]", help="Gaussian noise on odometry position [m] and yaw [rad]")
    faults.add_argument("--seed", type=int, default=0, help="seed of the injected faults (default 0)")
    run.set_defaults(func=cmd_run)

    report = sub.add_parser("report", help="metrics and plots from any bag that follows the topic contract")
    report.add_argument("bag", type=Path)
    report.add_argument("--scenario", default=None, help="measure path error against this scenario instead of the bag's /tractor/planned_path")
    report.add_argument("--config", type=Path, default=None, help="parameter file for the scenario's planner settings")
    report.add_argument("--out", type=Path, default=None, help="output folder (default: <bag>_report)")
    report.set_defaults(func=cmd_report)

    replay = sub.add_parser("replay", help="re-run the controller open loop on a bag and compare its commands")
    replay.add_argument("bag", type=Path)
    replay.add_argument("--config", type=Path, default=None, help="controller parameters (default: those stored in the bag)")
    replay.add_argument("--tolerance", type=float, default=1e-9, help="largest accepted difference (default 1e-9)")
    replay.set_defaults(func=cmd_replay)

    bench = sub.add_parser("bench", help="accuracy of every controller on every scenario, and the speed figures")
    bench.add_argument("--json", type=Path, default=None, help="write the results as JSON to this file")
    bench.add_argument("--quick", action="store_true", help="feasible blends only, RTF on the curve scenario")
    bench.add_argument("--markdown", type=Path, default=None, help="results table (default: docs/benchmarks.md of the source tree)")
    bench.set_defaults(func=cmd_bench)

    params = sub.add_parser("params", help="print every node's parameters with defaults, units and ranges (ROS 2 YAML)")
    params.set_defaults(func=cmd_params)

    scenarios = sub.add_parser("scenarios", help="list the scenario files with their length and duration")
    scenarios.set_defaults(func=cmd_scenarios)
    return parser


# --- run --------------------------------------------------------------------------------------


def _new_run_dir(scenario: str) -> Path:
    stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
    base = Path("runs") / f"{scenario}-{stamp}"
    candidate, n = base, 1
    while candidate.exists():
        n += 1
        candidate = base.with_name(f"{base.name}-{n}")
    return candidate


class ProgressBar:
    """A one-line progress bar on stderr (shown only on a terminal)."""

    def __init__(self, label: str, enabled: bool) -> None:
        self.label = label
        self.enabled = enabled and sys.stderr.isatty()

    def __call__(self, fraction: float) -> None:
        if self.enabled:
            filled = int(30 * min(fraction, 1.0))
            sys.stderr.write(f"\r{self.label} [{'#' * filled}{'.' * (30 - filled)}] {fraction:4.0%}")
            sys.stderr.flush()

    def close(self) -> None:
        if self.enabled:
            sys.stderr.write("\n")


def cmd_run(args: argparse.Namespace) -> int:
    from tractor_sil.session import run_scenario

    faults = fault_plan(args)
    out = args.out or _new_run_dir(Path(args.scenario).stem)
    progress = ProgressBar(f"{Path(args.scenario).stem}", not args.quiet)
    try:
        outcome = run_scenario(
            args.scenario,
            config=args.config,
            out_dir=out,
            model=args.model,
            controller=args.controller,
            feasible_blends=args.feasible_blends,
            duration=args.duration,
            record=not args.no_bag,
            plots=not args.no_plots,
            progress=progress,
            faults=faults,
        )
    finally:
        progress.close()
    for warning in outcome.warnings:
        print(f"tractor-sil: warning: {warning}", file=sys.stderr)
    if not args.quiet and "path_error" in outcome.metrics:
        print(summary_table(outcome.metrics))
    if not args.quiet:
        print(f"wrote {out}")
    return EXIT_INTERRUPTED if outcome.metrics.get("interrupted") else EXIT_OK


def fault_plan(args: argparse.Namespace) -> Any:
    from tractor_common.errors import ConfigError
    from tractor_sil.faults import FaultPlan, parse_interval, parse_topic_values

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
        seed=args.seed,
    )


def summary_table(metrics: dict[str, Any]) -> str:
    def f(value: Any) -> str:
        return "-" if value is None else f"{value:.3f}"

    rows = [
        f"scenario {metrics.get('scenario')}  controller {metrics.get('controller')}  model {metrics.get('model')}",
        f"{'':12s} {'max':>8s} {'rms':>8s} {'max>10s':>8s} {'rms>10s':>8s}   [m]",
    ]
    for key in ("path_error", "time_error"):
        e = metrics[key]
        rows.append(f"{key:12s} {f(e['max']):>8s} {f(e['rms']):>8s} {f(e['max_after_10s']):>8s} {f(e['rms_after_10s']):>8s}")
    rows.append(
        f"reached goal {metrics['reached_goal']}  sim {metrics['sim_time_s']:.1f} s"
        + (f"  wall {metrics['wall_time_s']:.2f} s  RTF {metrics['realtime_factor']:.0f}x" if "wall_time_s" in metrics else "")
    )
    return "\n".join(rows)


# --- report -----------------------------------------------------------------------------------


def cmd_report(args: argparse.Namespace) -> int:
    from tractor_sil.session import report_bag

    out = args.out or args.bag.with_name(args.bag.name + "_report")
    metrics, notes = report_bag(args.bag, out, scenario=args.scenario, config=args.config)
    for note in notes:
        print(f"tractor-sil: warning: {note}", file=sys.stderr)
    print(summary_table(metrics))
    print(f"wrote {out}")
    return EXIT_OK


# --- replay -----------------------------------------------------------------------------------


def cmd_replay(args: argparse.Namespace) -> int:
    from tractor_sil.session import replay_bag

    result = replay_bag(args.bag, config=args.config)
    print(
        f"replayed {result.ticks} controller ticks: largest difference drive {result.max_drive_diff:.3g} m/s, "
        f"steer {result.max_steer_diff:.3g} rad/s"
    )
    ok = max(result.max_drive_diff, result.max_steer_diff) <= args.tolerance
    print("replay matches the recorded commands" if ok else f"replay differs by more than {args.tolerance:g}")
    return EXIT_OK if ok else EXIT_CHECK_FAILED


# --- bench ----------------------------------------------------------------------------------


def cmd_bench(args: argparse.Namespace) -> int:
    from tractor_sil.bench import markdown, run_bench
    from tractor_sil.config import config_dir

    result = run_bench(quick=args.quick)
    if args.json is not None:
        write_json(args.json, result)
        print(f"wrote {args.json}")
    table = args.markdown or config_dir().resolve().parent / "docs" / "benchmarks.md"
    if table.parent.is_dir():
        table.write_text(markdown(result), encoding="utf-8")
        print(f"wrote {table}")
    print("targets:")
    for target in result["targets"]:
        value = "-" if target["value"] is None else f"{target['value']:.4g}"
        print(f"  {'MET    ' if target['met'] else 'NOT MET'} {target['name']}: {value} (target {target['limit']})")
    return EXIT_OK


def cmd_params(args: argparse.Namespace) -> int:
    from tractor_sil.config import render_parameter_file

    print(render_parameter_file(), end="")
    return EXIT_OK


# --- scenarios --------------------------------------------------------------------------------


def cmd_scenarios(args: argparse.Namespace) -> int:
    from tractor_path_planner.trajectory import build_trajectory
    from tractor_sil.config import config_dir, list_scenarios

    root = config_dir().resolve().parent
    print(f"{'name':12s} {'waypoints':>9s} {'length [m]':>10s} {'duration [s]':>12s}  file")
    for scenario in list_scenarios():
        trajectory, _ = build_trajectory(scenario)
        source = Path(scenario.source).resolve()
        shown = source.relative_to(root) if source.is_relative_to(root) else source
        print(f"{scenario.name:12s} {len(scenario.waypoints):9d} {scenario.length:10.1f} {trajectory.duration:12.1f}  {shown}")
    return EXIT_OK


def write_json(path: Path, data: dict[str, Any]) -> None:
    path.write_text(json.dumps(data, indent=2, sort_keys=False) + "\n", encoding="utf-8")


if __name__ == "__main__":
    sys.exit(main())
