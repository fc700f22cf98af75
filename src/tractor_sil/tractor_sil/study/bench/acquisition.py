"""The bench's acquisition section: every controller engaged beside its line (the acquire
scenario's start, and one with a heading error), on the rtk tractor (its rate-commanded
steering actuator) and on a tractor with an angle servo (the servo profile, Ackermann
commands): the times to within 5 and 2 cm, the overshoot and the steering effort
(docs/interfaces.md, "Line acquisition"), and the target a real tractor's log sets."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from tractor_sil.study.bench.common import CONTROLLERS, Target, figure

# (label, realism profile, command interface): the rtk tractor as the controller commands it
# (a steering rate through 50 ms dead time and 0.1 s lag), and an angle-servo tractor
WORLDS = (("rtk, rate actuator", "rtk", "float64"), ("servo, angle commands", "servo", "ackermann"))
# (label, the scenario's start): the log's engagement, and one on the line but 8.6 deg off it
STARTS = (("0.85 m at 1.35 m/s", {"offset": 0.85, "heading_error": 0.0, "speed": 1.35}),
          ("0 m, 8.6 deg at 1.35 m/s", {"offset": 0.0, "heading_error": 0.15, "speed": 1.35}))
DURATION = 25.0  # [s] simulated: the acquisition and some metres of tracking after it
# A real autosteer log (150 hp tractor, hydraulic valve: 0.1 s dead time, 0.13 s lag, 30 deg/s):
# engaged 0.85 m off at 1.35 m/s, within 5 cm about 7 s later.
TARGET_TIME_TO_5CM = 7.0  # [s], the improved mode on the servo tractor
TARGET_OVERSHOOT = 0.05  # [m]


def acquisition_rows(starts: tuple[tuple[str, dict[str, float]], ...], log: Callable[[str], None]) -> list[dict[str, Any]]:
    """One row per world x start x controller (the world's profile skipped, and said, when absent)."""
    from tractor_common.errors import ConfigError
    from tractor_sil.analyse.acquisition import acquisition_figures
    from tractor_sil.config.files import realism_path
    from tractor_sil.run.session import prepare_simulation

    rows = []
    for world, profile, interface in WORLDS:
        try:
            realism_path(profile)
        except ConfigError as exc:  # a profile this checkout lacks
            log(f"  {world}: not measured ({exc})")
            continue
        for start_label, start in starts:
            for controller in CONTROLLERS:
                simulation = prepare_simulation("acquire", controller=controller, realism=profile, seed=1,
                                                overrides={"/**.command_interface": interface}, start=start)
                figures = acquisition_figures(simulation.run(None, DURATION, status_trace=False).trace_builder.build())
                rows.append({"world": world, "realism": profile, "interface": interface, "start": start_label,
                             "controller": controller, "acquisition": figures})
                log(f"  {world:22s} {start_label:24s} {controller:12s} {_line(figures)}")
    return rows


def _line(f: dict[str, Any]) -> str:
    return (f"5 cm {figure(f['time_to_5cm_s'], 2)} s, 2 cm {figure(f['time_to_2cm_s'], 2)} s, overshoot "
            f"{figure(_cm(f['overshoot_m']), 1)} cm, steering RMS {figure(_deg(f['steering_rate_rms_rad_s']), 1)} deg/s, "
            f"travel {figure(_deg(f['steering_travel_rad']), 0)} deg, max {figure(_deg(f['max_steering_angle_rad']), 1)} deg")


def _cm(x: float | None) -> float | None:
    return None if x is None else 100.0 * x


def _deg(x: float | None) -> float | None:
    return None if x is None else math.degrees(x)


def acquisition_section(quick: bool, log: Callable[[str], None]) -> list[dict[str, Any]]:
    log(f"line acquisition (the acquire scenario, seed 1, {DURATION:g} s):")
    return acquisition_rows(STARTS[:1] if quick else STARTS, log)


def acquisition_targets(rows: list[dict[str, Any]]) -> list[Target]:
    targets = []
    for row in rows:
        if (row["realism"], row["start"], row["controller"]) != ("servo", STARTS[0][0], "improved"):
            continue
        f = row["acquisition"]
        at = f["time_to_5cm_s"]
        targets.append(Target("improved on the servo tractor, 0.85 m at 1.35 m/s: time to within 5 cm [s]", at,
                              f"<= {TARGET_TIME_TO_5CM:g}", at is not None and at <= TARGET_TIME_TO_5CM))
        targets.append(Target("improved on the servo tractor, 0.85 m at 1.35 m/s: overshoot [m]", f["overshoot_m"],
                              f"<= {TARGET_OVERSHOOT:g}", f["overshoot_m"] <= TARGET_OVERSHOOT))
    return targets


def acquisition_markdown(rows: list[dict[str, Any]] | None) -> list[str]:
    lines = [
        "",
        "## Line acquisition (docs/interfaces.md, \"Line acquisition\"; the acquire scenario, seed 1)",
        "",
        "Engaged beside a straight line at 1.35 m/s: the time until the true tractor stays within 5 cm and 2 cm",
        "of the line for 1 s, the largest excursion to the other side, and the steering's RMS rate, travel",
        "(the integral of |steering rate|) and largest angle until it holds 2 cm. `rtk, rate actuator`: the rtk",
        "profile, steering-rate commands; `servo, angle commands`: the servo profile's angle servo, Ackermann",
        f"commands. Target (a real tractor's log): the improved mode on the servo tractor within 5 cm in <= "
        f"{TARGET_TIME_TO_5CM:g} s from 0.85 m, no overshoot beyond {TARGET_OVERSHOOT * 100:g} cm. The servo profile",
        "tells every controller the servo's rate (the tractor's max_steer_rate) and the improved mode its delay",
        "(docs/controller.md); the baselines, which compensate no delay, swing about the line through the servo's",
        "0.23 s (`-`: not within the band by the end of the run), and Stanley does so at 1.35 m/s under rtk too, from",
        "the line as well.",
        "",
        "| world | start | controller | to 5 cm [s] | to 2 cm [s] | overshoot [cm] | steering RMS [deg/s] | travel [deg] | max angle [deg] |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows or []:
        f = r["acquisition"]
        lines.append(f"| {r['world']} | {r['start']} | {r['controller']} | {figure(f['time_to_5cm_s'], 2)} | "
                     f"{figure(f['time_to_2cm_s'], 2)} | {figure(_cm(f['overshoot_m']), 1)} | "
                     f"{figure(_deg(f['steering_rate_rms_rad_s']), 1)} | {figure(_deg(f['steering_travel_rad']), 0)} | "
                     f"{figure(_deg(f['max_steering_angle_rad']), 1)} |")
    return lines
