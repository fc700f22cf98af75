"""``tractor-sil import-log`` and ``export-log``: a foreign log (CSV, NMEA 0183) into a bag of the
topic contract through a column map, and a bag's signals back into such a CSV (docs/real_logs.md)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from tractor_sil.cli.common import EXIT_OK


def add_log_parsers(sub: Any) -> None:
    imp = sub.add_parser("import-log", help="a tractor's CSV or NMEA 0183 log into a bag, through a column map "
                                             "(docs/real_logs.md)")
    imp.add_argument("log", type=Path, help="the log: a CSV file with a header row, or an NMEA 0183 recording")
    imp.add_argument("--columns", type=Path, default=None, metavar="MAP.yaml",
                     help="the column map: each signal's column, unit and convention (config/logs/example.yaml); "
                          "optional for NMEA (antenna, tractor, origin)")
    imp.add_argument("--out", type=Path, required=True, metavar="BAG", help="the bag directory to write (must not exist)")
    imp.add_argument("--quiet", action="store_true", help="no summary")
    imp.set_defaults(func=cmd_import_log)

    exp = sub.add_parser("export-log", help="a bag's signals into a CSV log through a column map (the inverse of "
                                             "import-log)")
    exp.add_argument("bag", type=Path, help="a rosbag2 bag directory, a run folder (with bag/) or the bag's .mcap file")
    exp.add_argument("--columns", type=Path, required=True, metavar="MAP.yaml",
                     help="the column map: which signal goes to which column, in which unit and convention")
    exp.add_argument("--out", type=Path, required=True, metavar="LOG.csv", help="the CSV file to write (must not exist)")
    exp.add_argument("--quiet", action="store_true", help="no summary")
    exp.set_defaults(func=cmd_export_log)



def cmd_import_log(args: argparse.Namespace) -> int:
    from tractor_sil.record.log_import import import_log

    summary = import_log(args.log, args.columns, args.out)
    if not args.quiet:
        print("\n".join(summary.lines()))
    return EXIT_OK


def cmd_export_log(args: argparse.Namespace) -> int:
    from tractor_sil.record.log_export import export_log

    summary = export_log(args.bag, args.columns, args.out)
    if not args.quiet:
        print("\n".join(summary.lines()))
    return EXIT_OK
