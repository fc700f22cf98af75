"""``tractor-sil``: run a scenario, report on, replay or identify from a bag, benchmark, list scenarios
and parameters, import a tractor's own log (and export a bag as one).

Exit status: 0 success, 1 a check failed (``replay`` found a difference), 2 bad input (the
message names the file, key or topic), 130 interrupted (the bag and metrics are still written).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from tractor_common.errors import TractorSilError
from tractor_fuzzy_pid.controller_logic import CONTROLLER_MODES
from tractor_sil.cli.bag_commands import cmd_identify, cmd_replay, cmd_report
from tractor_sil.cli.common import EXIT_BAD_INPUT, EXIT_INTERRUPTED
from tractor_sil.cli.config_commands import cmd_params, cmd_scenarios
from tractor_sil.cli.run_commands import cmd_compare, cmd_run
from tractor_sil.cli.study_commands import cmd_bench, cmd_sweep, cmd_tune


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args, extras = parser.parse_known_args(argv)
    if extras:  # argparse's own message, with the option a misspelt one most likely meant
        parser.error(f"unrecognized arguments: {' '.join(extras)}{option_hint(parser, args, extras)}")
    try:
        return int(args.func(args))
    except TractorSilError as exc:
        print(f"tractor-sil: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("tractor-sil: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


def option_hint(parser: argparse.ArgumentParser, args: argparse.Namespace, extras: Sequence[str]) -> str:
    """"; did you mean --width?" for the first unknown option close to one the command takes."""
    import difflib

    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    command = sub.choices.get(getattr(args, "command", None) or "")
    known = [o for a in (command or parser)._actions for o in a.option_strings if o.startswith("--")]
    for extra in extras:
        if extra.startswith("--"):
            close = difflib.get_close_matches(extra.split("=", 1)[0], known, n=1, cutoff=0.6)
            if close:
                return f" (did you mean {close[0]}?)"
    return ""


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
                     help="the world's imperfections: a profile in config/realism (ideal, rtk, field, servo) or a YAML path "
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
    start = run.add_argument_group("line acquisition (a start off the line: the scenario's start, docs/interfaces.md)")
    start.add_argument("--start-offset", default=None, metavar="M",
                       help="start this far left of the path's first pose (negative: right) [m]")
    start.add_argument("--start-heading-error", default=None, metavar="RAD",
                       help="start heading this far from the path's first direction (positive: CCW) [rad]")
    start.add_argument("--start-speed", default=None, metavar="M/S",
                       help="start rolling at this speed, the controller engaged; the reference starts with it [m/s]")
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
    report.add_argument("--export", action="store_true",
                        help="a field run: also write the covered area per swath in WGS84 as covered.geojson and "
                             "covered.shp (docs/farm_data.md)")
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
    identify.add_argument("--force", action="store_true",
                          help="write identified.yaml even when every model is doubtful on the bag (default: nothing "
                               "is written, exit 1)")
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

    from tractor_sil.cli.field_commands import add_plan_parser
    from tractor_sil.cli.log_commands import add_log_parsers

    add_plan_parser(sub)
    add_log_parsers(sub)

    scenarios = sub.add_parser("scenarios", help="list the scenario files with their length and duration")
    scenarios.set_defaults(func=cmd_scenarios)
    return parser
