"""``tractor-sil``: run a scenario, report on, replay or identify from a bag, benchmark, list scenarios
and parameters.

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

from tractor_common.errors import ConfigError, TractorSilError
from tractor_fuzzy_pid.controller_logic import CONTROLLER_MODES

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
    run.add_argument("--scenario", default=None, help="scenario name in config/scenarios or a YAML path (default: n_shape; "
                     "straight for an excitation programme, which follows no path: only its start pose is used)")
    run.add_argument("--config", type=Path, action="append", default=None, metavar="FILE",
                     help="ROS 2 parameter file layered on config/tractor.yaml; repeat it to layer several (later wins)")
    run.add_argument("--out", type=Path, default=None, help="output folder (default: a new folder under runs/)")
    run.add_argument("--model", choices=("dynamic", "kinematic"), default=None, help="plant model (default: from the config)")
    run.add_argument("--controller", default=None, metavar="NAME",
                     help=f"tracking controller: {', '.join(CONTROLLER_MODES)} (default: from the config)")
    run.add_argument("--feasible-blends", action="store_true", help="size every corner blend so the tractor can follow it")
    run.add_argument("--duration", default=None, metavar="S", help="simulated seconds (default: trajectory + 10 s)")
    run.add_argument("--max-path-error", default=None, metavar="M",
                     help="fail (exit 1) if the max path error after the first 10 s exceeds M metres")
    run.add_argument("--max-time-error", default=None, metavar="M",
                     help="fail (exit 1) if the max time error after the first 10 s exceeds M metres")
    run.add_argument("--realism", default=None, metavar="NAME|FILE",
                     help="the world's imperfections: a profile in config/realism (ideal, rtk, field) or a YAML path "
                          "(default: ideal, the perfect world)")
    run.add_argument("--program", default=None, metavar="NAME|FILE",
                     help="play an excitation programme: config/excitation/NAME.yaml (steering, drive) or a YAML "
                          "path; implies --controller excitation (docs/identification.md)")
    run.add_argument("--no-bag", action="store_true", help="do not record a bag (metrics and plots only)")
    run.add_argument("--no-plots", action="store_true", help="do not draw path.png and errors.png")
    run.add_argument("--quiet", action="store_true", help="no progress bar and no summary")
    faults = run.add_argument_group("fault injection")
    faults.add_argument("--drop", action="append", metavar="TOPIC:FRACTION", help="drop a fraction of a topic's messages (e.g. odom:0.2)")
    faults.add_argument("--delay", action="append", metavar="TOPIC:SECONDS", help="deliver a topic's messages late (e.g. cmd_drive:0.1)")
    faults.add_argument("--freeze-odom", metavar="START:DURATION", help="odometry repeats its last message from START for DURATION seconds")
    faults.add_argument("--odom-noise", metavar="SIGMA_M[:SIGMA_RAD]", help="Gaussian noise on odometry position [m] and yaw [rad]")
    faults.add_argument("--seed", default=None, metavar="N",
                        help="seed of the injected faults and the realism profile's noise, an integer >= 0 (default 0)")
    operator = run.add_argument_group("operator actions (the engage service and `ros2 param set` of the ROS graph)")
    operator.add_argument("--engage-at", action="append", metavar="SECONDS",
                          help="engage the controller at this simulated time (it starts disengaged; the reference's clock starts then)")
    operator.add_argument("--disengage-at", action="append", metavar="SECONDS",
                          help="disengage the controller: zero commands, the reference holds until the next engagement")
    operator.add_argument("--set-param-at", action="append", metavar="T:controller_node.NAME=VALUE",
                          help="change a controller parameter while it runs (e.g. 30:controller_node.distance_kp0=0.8)")
    run.set_defaults(func=cmd_run)

    compare = sub.add_parser("compare", help="the paper's controller and the improved mode side by side on one scenario")
    compare.add_argument("--scenario", default="n_shape", help="scenario name in config/scenarios or a YAML path (default: n_shape)")
    compare.add_argument("--config", type=Path, action="append", default=None, metavar="FILE",
                         help="ROS 2 parameter file layered on config/tractor.yaml (repeatable)")
    compare.add_argument("--realism", default=None, metavar="NAME|FILE", help="the world (default: ideal)")
    compare.add_argument("--seed", default=None, metavar="N", help="seed of the realism profile's noise (default 0)")
    compare.add_argument("--out", type=Path, default=None,
                         help="output folder, one run folder per row (default: runs/compare-<scenario>-<time>)")
    compare.set_defaults(func=cmd_compare)

    report = sub.add_parser("report", help="metrics and plots from any bag that follows the topic contract")
    report.add_argument("bag", type=Path, help="a rosbag2 bag directory, a run folder (with bag/) or the bag's .mcap file")
    report.add_argument("--scenario", default=None,
                        help="measure path error against this scenario (re-planned with the bag's planner settings) "
                             "instead of the bag's /tractor/planned_path")
    report.add_argument("--config", type=Path, action="append", default=None, metavar="FILE",
                        help="re-plan with the bag's planner settings and this parameter file on top (repeatable)")
    report.add_argument("--out", type=Path, default=None, help="output folder (default: <bag>_report)")
    report.add_argument("--max-path-error", default=None, metavar="M",
                        help="fail (exit 1) if the max path error after the first 10 s exceeds M metres")
    report.add_argument("--max-time-error", default=None, metavar="M",
                        help="fail (exit 1) if the max time error after the first 10 s exceeds M metres")
    report.add_argument("--remap", action="append", default=None, metavar="FROM:=TO",
                        help="read the bag's topic FROM as TO (repeatable), e.g. /gnss/odom:=/tractor/odom")
    report.set_defaults(func=cmd_report)

    replay = sub.add_parser("replay", help="re-run the controller open loop on a bag and compare its commands")
    replay.add_argument("bag", type=Path, help="a rosbag2 bag directory, a run folder (with bag/) or the bag's .mcap file")
    replay.add_argument("--config", type=Path, action="append", default=None, metavar="FILE",
                        help="a parameter file layered on the controller parameters the bag carries (repeatable)")
    replay.add_argument("--tolerance", default="1e-9", metavar="X", help="largest accepted difference (default 1e-9)")
    replay.add_argument("--remap", action="append", default=None, metavar="FROM:=TO",
                        help="read the bag's topic FROM as TO (repeatable), e.g. /drive_cmd:=/tractor/cmd/drive")
    replay.set_defaults(func=cmd_replay)

    identify = sub.add_parser("identify", help="identify the tractor from an (excitation) bag: a realism profile of it "
                                                "(docs/identification.md)")
    identify.add_argument("bag", type=Path, help="a rosbag2 bag directory, a run folder (with bag/) or the bag's .mcap file")
    identify.add_argument("--out", type=Path, default=None, help="output folder (default: <bag>_identified)")
    identify.add_argument("--no-plots", action="store_true", help="do not draw identify.png")
    identify.set_defaults(func=cmd_identify)

    bench = sub.add_parser("bench", help="accuracy of every controller on every scenario, and the speed figures")
    bench.add_argument("--json", type=Path, default=None, help="write the results as JSON to this file")
    bench.add_argument("--quick", action="store_true", help="feasible blends only, RTF on the curve scenario (never writes the docs)")
    bench.add_argument("--write-docs", action="store_true", help="rewrite docs/benchmarks.md of the source tree (full bench only)")
    bench.add_argument("--markdown", type=Path, default=None, help="write the results table to this file")
    bench.add_argument("--check", action="store_true", help="exit 1 if a target is not met")
    bench.set_defaults(func=cmd_bench)

    sweep = sub.add_parser("sweep", help="grid and Monte-Carlo studies: many runs, one table, a summary (docs/sweeps.md)")
    sweep.add_argument("spec", type=Path, help="the sweep's SPEC file (config/sweeps/*.yaml)")
    sweep.add_argument("--workers", default="1", metavar="N", help="local worker processes (default 1)")
    sweep.add_argument("--scheduler", default=None, metavar="ADDRESS",
                       help="a Dask distributed scheduler, e.g. tcp://HOST:8786, instead of local workers")
    sweep.add_argument("--out", type=Path, default=None, help="output folder (default: runs/sweep-<name>-<time>)")
    sweep.add_argument("--resume", action="store_true", help="run only what the folder's results.csv does not hold yet")
    sweep.add_argument("--quiet", action="store_true", help="no progress bar and no summary")
    sweep.set_defaults(func=cmd_sweep)

    tune = sub.add_parser("tune", help="tune a controller's gains over a sweep's worlds with Optuna (docs/tuning.md)")
    tune.add_argument("spec", type=Path, help="the tuning SPEC file (config/tuning/*.yaml)")
    tune.add_argument("--trials", default=None, metavar="N", help="trials in the study (default: the SPEC's, else 50)")
    tune.add_argument("--workers", default="1", metavar="N", help="local worker processes for each trial's runs (default 1)")
    tune.add_argument("--scheduler", default=None, metavar="ADDRESS",
                      help="a Dask distributed scheduler, e.g. tcp://HOST:8786, instead of local workers")
    tune.add_argument("--out", type=Path, default=None, help="output folder (default: runs/tune-<name>-<time>)")
    tune.add_argument("--resume", action="store_true", help="go on with the folder's study (its journal) up to --trials")
    tune.add_argument("--seed", default=None, metavar="N", help="the sampler's seed (default: the SPEC's, else 0)")
    tune.add_argument("--quiet", action="store_true", help="no progress bar and no summary")
    tune.set_defaults(func=cmd_tune)

    params = sub.add_parser("params", help="print every node's parameters with defaults, units and ranges (ROS 2 YAML)")
    params.add_argument("--config", type=Path, action="append", default=None, metavar="FILE",
                        help="check this parameter file (repeatable: layered in order) and print every node's values")
    params.set_defaults(func=cmd_params)

    from tractor_sil.field_cli import add_plan_parser

    add_plan_parser(sub)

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


def number(text: str | None, option: str) -> float | None:
    """A numeric option's value (range checks are the job's, so they are the same for every caller)."""
    if text is None:
        return None
    try:
        return float(text)
    except ValueError:
        raise ConfigError(f"{option}: expected a number, got {text!r}") from None


def integer(text: str, option: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = -1
    if value < 0:
        raise ConfigError(f"{option}: expected an integer >= 0, got {text!r}")
    return value


class ProgressBar:
    """Simulated time and ETA on stderr with tqdm, only on a terminal (never in logs)."""

    def __init__(self, label: str, enabled: bool) -> None:
        self.label = label
        self.enabled = enabled and sys.stderr.isatty()
        self.bar: Any = None

    def start(self, total_s: float) -> None:
        if self.enabled:
            from tqdm import tqdm

            self.bar = tqdm(total=round(total_s, 1), desc=self.label, unit="sim s", leave=False,
                            bar_format="{desc} {bar} {n:.0f}/{total:.0f} sim s [{elapsed}<{remaining}]")

    def __call__(self, fraction: float) -> None:
        if self.bar is not None:
            self.bar.n = round(min(fraction, 1.0) * self.bar.total, 1)
            self.bar.refresh()

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def cmd_run(args: argparse.Namespace) -> int:
    from tractor_sil.session import Thresholds, run_scenario

    faults = fault_plan(args)
    thresholds = Thresholds(number(args.max_path_error, "--max-path-error"), number(args.max_time_error, "--max-time-error"))
    duration = number(args.duration, "--duration")
    if args.scenario is None:
        args.scenario = "straight" if args.program or args.controller == "excitation" else "n_shape"
    out = args.out or _new_run_dir(Path(args.scenario).stem)
    progress = ProgressBar(f"{Path(args.scenario).stem}", not args.quiet)

    def announce(simulation: Any, total_s: float) -> None:
        print_profile_replacements(args.config, args.realism)
        print_planner_warnings(simulation)
        if simulation.planner_config.feasible_blends and not args.quiet:
            lengths = ", ".join(f"{h:.2f}" for h in simulation.planner.blend_half_lengths)
            print(f"feasible blends: half-lengths {lengths} m" if lengths else "feasible blends: no corners to blend",
                  file=sys.stderr)
        progress.start(total_s)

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
            faults=faults,
            thresholds=thresholds,
            announce=announce,
            realism=args.realism,
            seed=integer(args.seed, "--seed") if args.seed is not None else None,
            actions=operator_actions(args),
            program=args.program,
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


def operator_actions(args: argparse.Namespace) -> list[Any]:
    from tractor_sil.actions import parse_set_param, parse_times

    return (parse_times("engage", args.engage_at, "--engage-at") + parse_times("disengage", args.disengage_at, "--disengage-at")
            + [parse_set_param(item) for item in args.set_param_at or []])


def print_profile_replacements(config: Any, realism: str | None) -> None:
    """One warning line for each --config value the realism profile replaces (session.profile_replacements)."""
    from tractor_sil.session import profile_replacements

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


# The main job's comparison: the paper's controller as the paper ran it, the same with blends
# the tractor can follow, and the improved mode (README, "What you should see").
COMPARED_RUNS = (
    ("paper", "paper", False, "paper's fuzzy PID, the scenario's blends"),
    ("paper-feasible", "paper", True, "paper's fuzzy PID, feasible blends"),
    ("improved", "improved", True, "improved fuzzy PID, feasible blends"),
)
PAPER_FIGURES = "the paper reports 1.02 m path and 2.89 m time error (docs/paper_notes.md)"


def cmd_compare(args: argparse.Namespace) -> int:
    from tractor_sil.session import check_out_dir, run_scenario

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
            progress.start(total_s)

        try:
            outcomes.append(run_scenario(args.scenario, config=args.config, out_dir=out / folder, controller=controller,
                                         feasible_blends=feasible, progress=progress, announce=announce,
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
        from tractor_sil.metrics import excitation_line

        return "\n".join([*rows, excitation_line(metrics["excitation"]), f"sim {metrics['sim_time_s']:.1f} s{wall}"])
    rows.append(f"{'':12s} {'max':>8s} {'rms':>8s} {'max>10s':>8s} {'rms>10s':>8s}   [m]")
    for key in ("path_error", "time_error"):
        e = metrics[key]
        rows.append(f"{key:12s} {f(e['max']):>8s} {f(e['rms']):>8s} {f(e['max_after_10s']):>8s} {f(e['rms_after_10s']):>8s}")
    sensed = metrics.get("sensed")
    if sensed:
        e = sensed["path_error"]
        rows.append(f"(measured against ground truth; /tractor/odom said path_error max>10s {f(e['max_after_10s'])} "
                    f"rms>10s {f(e['rms_after_10s'])})")
    if metrics.get("field"):  # a planned field's figures
        from tractor_sil.field_metrics import summary_lines

        rows.extend(summary_lines(metrics["field"]))
    rows.append(f"reached goal {metrics['reached_goal']}  sim {metrics['sim_time_s']:.1f} s{wall}")
    return "\n".join(rows)


# --- report -----------------------------------------------------------------------------------


def cmd_report(args: argparse.Namespace) -> int:
    from tractor_sil.bag import parse_remaps
    from tractor_sil.session import Thresholds, report_bag

    thresholds = Thresholds(number(args.max_path_error, "--max-path-error"), number(args.max_time_error, "--max-time-error"))
    out = args.out or args.bag.with_name(args.bag.name + "_report")
    metrics, notes = report_bag(args.bag, out, scenario=args.scenario, config=args.config,
                                remap=parse_remaps(args.remap), thresholds=thresholds)
    for note in notes:
        print(f"tractor-sil: warning: {note}", file=sys.stderr)
    print(summary_table(metrics))
    print(f"wrote {out}")
    for failure in metrics["failed_checks"]:
        print(f"tractor-sil: check failed: {failure}", file=sys.stderr)
    return EXIT_CHECK_FAILED if metrics["failed_checks"] else EXIT_OK


# --- replay -----------------------------------------------------------------------------------


def cmd_replay(args: argparse.Namespace) -> int:
    from tractor_sil.session import check_number, replay_bag

    tolerance = number(args.tolerance, "--tolerance")
    check_number(tolerance, "--tolerance", inclusive=True)
    from tractor_sil.bag import parse_remaps

    result = replay_bag(args.bag, config=args.config, remap=parse_remaps(args.remap))
    for note in result.notes:
        print(f"tractor-sil: note: {note}", file=sys.stderr)
    print(
        f"recomputed {result.compared} commands (and {result.watchdog} watchdog stops): largest difference "
        f"drive {result.max_drive_diff:.3g} m/s, steer {result.max_steer_diff:.3g} rad/s"
    )
    for reason, count in sorted(result.unpaired.items()):
        print(f"not compared: {count} commands: {reason}")
    if result.cut_off:
        print(f"not compared: {result.cut_off} commands at the end: their odometry reached the controller "
              "but not the bag, which had stopped recording")
    ok = max(result.max_drive_diff, result.max_steer_diff) <= tolerance and not result.unpaired
    if ok:
        print("replay matches the recorded commands")
    elif result.unpaired:
        print(f"replay could not compare {sum(result.unpaired.values())} commands")
    else:
        print(f"replay differs by more than {tolerance:g}")
    return EXIT_OK if ok else EXIT_CHECK_FAILED


# --- identify -------------------------------------------------------------------------------


def cmd_identify(args: argparse.Namespace) -> int:
    from tractor_sil.identify import identify_bag, summary_lines
    from tractor_sil.session import check_out_dir

    out = args.out or args.bag.with_name(args.bag.name + "_identified")
    check_out_dir(out, "identification", ("identified.yaml", "identify.json", "identify.png"))
    result = identify_bag(args.bag, out, plots=not args.no_plots)
    for note in result.notes:
        print(f"tractor-sil: note: {note}", file=sys.stderr)
    print("\n".join(summary_lines(result)))
    print(f"wrote {out / 'identified.yaml'} (tractor-sil run --realism {out / 'identified.yaml'}), identify.json"
          + ("" if args.no_plots else ", identify.png"))
    return EXIT_OK


# --- bench ----------------------------------------------------------------------------------


def cmd_bench(args: argparse.Namespace) -> int:
    from tractor_sil.bench import markdown, run_bench
    from tractor_sil.config import config_dir

    if args.write_docs and args.quick:
        raise ConfigError("--write-docs: only a full bench may rewrite docs/benchmarks.md; drop --quick")
    result = run_bench(quick=args.quick)
    if args.json is not None:
        write_json(args.json, result)
        print(f"wrote {args.json}")
    tables = [args.markdown] if args.markdown is not None else []
    if args.write_docs:
        tables.append(config_dir().resolve().parent / "docs" / "benchmarks.md")
    for table in tables:
        table.write_text(markdown(result), encoding="utf-8")
        print(f"wrote {table}")
    print("targets:")
    for target in result["targets"]:
        value = "-" if target["value"] is None else f"{target['value']:.4g}"
        print(f"  {'MET    ' if target['met'] else 'NOT MET'} {target['name']}: {value} (target {target['limit']})")
    missed = [t for t in result["targets"] if not t["met"]]
    if args.check and missed:
        print(f"tractor-sil: check failed: {len(missed)} of {len(result['targets'])} targets not met", file=sys.stderr)
        return EXIT_CHECK_FAILED
    return EXIT_OK


def cmd_sweep(args: argparse.Namespace) -> int:
    from tractor_sil.session import stop_on_signals
    from tractor_sil.sweep import STATUS_ERROR, STATUS_OK, load_spec, plan, run_sweep

    workers = integer(args.workers, "--workers")
    if workers < 1:
        raise ConfigError(f"--workers: expected an integer >= 1, got {args.workers!r}")
    spec = load_spec(args.spec)
    out = args.out or _new_run_dir(f"sweep-{spec.name}")
    total = len(plan(spec))
    bar = None
    if not args.quiet and sys.stderr.isatty():
        from tqdm import tqdm

        bar = tqdm(total=total, desc=spec.name, unit="run", leave=False)
    failed = 0

    def progress(row: dict[str, Any]) -> None:
        nonlocal failed
        failed += row["status"] != STATUS_OK
        if bar is not None:
            bar.update(1)
            bar.set_postfix(failed=failed)

    with stop_on_signals() as stop:
        def progress_or_stop(row: dict[str, Any]) -> None:
            progress(row)
            if stop():
                raise KeyboardInterrupt
        try:
            outcome = run_sweep(spec, out, workers=workers, scheduler=args.scheduler, resume=args.resume,
                                progress=progress_or_stop)
        finally:
            if bar is not None:
                bar.close()
    rows = outcome.rows
    errors = sum(r["status"] == STATUS_ERROR for r in rows)
    if not args.quiet:
        if not outcome.interrupted:
            print((out / "summary.md").read_text(encoding="utf-8"), end="")
        print(f"{'interrupted: ' if outcome.interrupted else ''}{len(rows)} of {total} runs in {out / 'results.csv'} "
              f"({outcome.ran} run now in {outcome.wall_s:.1f} s, {outcome.skipped} already there; "
              f"{sum(r['status'] != STATUS_OK for r in rows)} not ok, {errors} errors)")
    return EXIT_INTERRUPTED if outcome.interrupted else EXIT_OK


def cmd_tune(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from tractor_sil.session import stop_on_signals
    from tractor_sil.sweep import plan
    from tractor_sil.tune import load_tune_spec, run_study

    workers = integer(args.workers, "--workers")
    if workers < 1:
        raise ConfigError(f"--workers: expected an integer >= 1, got {args.workers!r}")
    spec = load_tune_spec(args.spec)
    if args.seed is not None:
        spec = replace(spec, seed=integer(args.seed, "--seed"))
    trials = spec.trials if args.trials is None else integer(args.trials, "--trials")
    if trials < 1:
        raise ConfigError(f"--trials: expected an integer >= 1, got {args.trials!r}")
    out = args.out or _new_run_dir(f"tune-{spec.name}")
    runs_per_trial = len(plan(spec.evaluation))
    bar = None
    if not args.quiet and sys.stderr.isatty():
        from tqdm import tqdm

        bar = tqdm(total=trials, desc=spec.name, unit="trial", leave=False)
    best = [float("inf")]
    runs = [0]

    def progress(event: str, value: Any) -> None:
        if event == "run":
            runs[0] += 1
        elif value.value is not None:
            best[0] = min(best[0], value.value)
        if bar is not None:
            if event == "trial":
                bar.update(1)
            bar.set_postfix(best=f"{best[0]:.4g}", run=f"{runs[0] % runs_per_trial or runs_per_trial}/{runs_per_trial}")

    with stop_on_signals() as stop:
        def progress_or_stop(event: str, value: Any) -> None:
            progress(event, value)
            if stop():
                raise KeyboardInterrupt
        try:
            outcome = run_study(spec, out, trials=trials, workers=workers, scheduler=args.scheduler, resume=args.resume,
                                progress=progress_or_stop)
        finally:
            if bar is not None:
                bar.close()
    if not args.quiet:
        if not outcome.interrupted and (out / "summary.md").exists():
            print((out / "summary.md").read_text(encoding="utf-8"), end="")
        print(f"{'interrupted: ' if outcome.interrupted else ''}{len(outcome.trials)} of {trials} trials in {out} "
              f"({outcome.ran} run now in {outcome.wall_s:.1f} s)")
    return EXIT_INTERRUPTED if outcome.interrupted else EXIT_OK


def cmd_params(args: argparse.Namespace) -> int:
    from tractor_sil.config import load_parameters, render_parameter_file

    if args.config is None:
        print(render_parameter_file(), end="")
        return EXIT_OK
    import yaml

    values = load_parameters(args.config)  # raises, naming the file and key, if it is refused
    document = {node: {"ros__parameters": params} for node, params in values.items()}
    files = " + ".join(str(c) for c in args.config)
    print(f"# {files}: accepted; every node's values (config/tractor.yaml where the files say nothing)")
    print(yaml.safe_dump(document, sort_keys=False), end="")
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
