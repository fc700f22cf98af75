"""``tractor-sil params`` and ``scenarios``: what the config folder holds."""

from __future__ import annotations

import argparse
from pathlib import Path

from tractor_sil.cli.common import EXIT_OK


def cmd_params(args: argparse.Namespace) -> int:
    from tractor_sil.config.parameters import load_parameters, render_parameter_file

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


def cmd_scenarios(args: argparse.Namespace) -> int:
    from tractor_path_planner.trajectory import build_trajectory
    from tractor_sil.config.files import config_dir, list_scenarios

    root = config_dir().resolve().parent
    print(f"{'name':12s} {'waypoints':>9s} {'length [m]':>10s} {'duration [s]':>12s}  file")
    for scenario in list_scenarios():
        trajectory, _ = build_trajectory(scenario)
        source = Path(scenario.source).resolve()
        shown = source.relative_to(root) if source.is_relative_to(root) else source
        print(f"{scenario.name:12s} {len(scenario.waypoints):9d} {scenario.length:10.1f} {trajectory.duration:12.1f}  {shown}")
    return EXIT_OK
