"""``tractor-sil report``, ``replay`` and ``identify``: the commands that read a bag."""

from __future__ import annotations

import argparse
import sys

from tractor_sil.cli.common import EXIT_CHECK_FAILED, EXIT_OK, ProgressBar, number
from tractor_sil.cli.run_commands import summary_table


def cmd_report(args: argparse.Namespace) -> int:
    from tractor_sil.analyse.checks import Thresholds
    from tractor_sil.analyse.report import report_bag
    from tractor_sil.record.bag import parse_remaps

    thresholds = Thresholds(number(args.max_path_error, "--max-path-error"), number(args.max_time_error, "--max-time-error"))
    out = args.out or args.bag.with_name(args.bag.name + "_report")
    progress = ProgressBar(f"report {args.bag.name}", True)
    progress.start(0.0)
    progress.stage("reading the bag")
    try:
        metrics, notes = report_bag(args.bag, out, scenario=args.scenario, config=args.config,
                                    remap=parse_remaps(args.remap), thresholds=thresholds, stage=progress.stage,
                                    export=args.export)
    finally:
        progress.close()
    for note in notes:
        print(f"tractor-sil: warning: {note}", file=sys.stderr)
    print(summary_table(metrics))
    print(f"wrote {out}")
    for failure in metrics["failed_checks"]:
        print(f"tractor-sil: check failed: {failure}", file=sys.stderr)
    return EXIT_CHECK_FAILED if metrics["failed_checks"] else EXIT_OK


def cmd_replay(args: argparse.Namespace) -> int:
    from tractor_sil.analyse.replay import replay_bag
    from tractor_sil.config.options import check_number

    tolerance = number(args.tolerance, "--tolerance")
    check_number(tolerance, "--tolerance", inclusive=True)
    from tractor_sil.record.bag import parse_remaps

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


def cmd_identify(args: argparse.Namespace) -> int:
    from tractor_sil.analyse.identify.pipeline import identify_bag
    from tractor_sil.analyse.identify.report import summary_lines
    from tractor_sil.config.options import check_out_dir

    out = args.out or args.bag.with_name(args.bag.name + "_identified")
    check_out_dir(out, "identification", ("identified.yaml", "identify.json", "identify.png"))
    result = identify_bag(args.bag, out, plots=not args.no_plots, force=args.force)
    for note in result.notes:
        print(f"tractor-sil: note: {note}", file=sys.stderr)
    print("\n".join(summary_lines(result)))
    if result.all_doubtful:
        why = "; ".join(f"{fit.name}: {result.doubtful(fit)}" for fit in result.fits)
        if not args.force:
            print(f"tractor-sil: every model is doubtful on this bag ({why}): nothing written; "
                  "record an excitation run (tractor-sil run --program steering), or --force to write it anyway",
                  file=sys.stderr)
            return EXIT_CHECK_FAILED
        print(f"tractor-sil: warning: every model is doubtful on this bag ({why}); written anyway (--force)",
              file=sys.stderr)
    interface = "" if result.command_interface == "float64" else f" --command-interface {result.command_interface}"
    if result.controller_numbers():  # the profile tells the improved mode its delays: the controller it is made for
        interface += " --controller improved"
    print(f"wrote {out / 'identified.yaml'} (tractor-sil run --realism {out / 'identified.yaml'}{interface}), identify.json"
          + ("" if args.no_plots else ", identify.png"))
    return EXIT_OK


def cmd_validate(args: argparse.Namespace) -> int:
    from tractor_sil.analyse.validate.pipeline import validate_bag
    from tractor_sil.analyse.validate.report import summary_lines
    from tractor_sil.config.options import check_out_dir

    window = number(args.window, "--window")
    out = args.out or args.bag.with_name(args.bag.name + "_validate")
    check_out_dir(out, "validation", ("validation.json", "validate.png"))
    progress = ProgressBar(f"validate {args.bag.name}", True)
    try:
        result = validate_bag(args.bag, args.realism, window, out, plots=not args.no_plots, progress=progress)
    finally:
        progress.close()
    for note in result.notes + result.skipped:
        print(f"tractor-sil: note: {note}", file=sys.stderr)
    print("\n".join(summary_lines(result)))
    print(f"wrote {out / 'validation.json'}" + ("" if args.no_plots else f", {out / 'validate.png'}"))
    return EXIT_OK
