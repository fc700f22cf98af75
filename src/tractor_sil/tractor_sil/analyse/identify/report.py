"""An identification as text: the table ``tractor-sil identify`` prints, and identified.yaml, a
realism profile (config/realism format) of the identified tractor.
"""

from __future__ import annotations

import math

from tractor_sil.analyse.identify.estimates import DISPLAY, UNITS
from tractor_sil.analyse.identify.result import Identification


def summary_lines(result: Identification) -> list[str]:
    """The table ``tractor-sil identify`` prints: each parameter, its 95 % interval or why not."""
    lines = [f"identified from {result.duration_s:.1f} s of bag in {result.wall_time_s:.1f} s "
             f"({result.cpu_time_s:.1f} s CPU)",
             f"{'parameter':28s} {'value':>10s} {'95 % interval':>23s}  unit"]
    for name, e in result.estimates.items():
        unit, scale = DISPLAY.get(UNITS.get(name, ""), (UNITS.get(name, ""), 1.0))
        if name == "side_slip_downhill_azimuth":
            unit, scale = "deg", math.degrees(1.0)
        if e.identified:
            assert e.value is not None and e.low is not None and e.high is not None
            lines.append(f"{name:28s} {e.value * scale:10.4g} [{e.low * scale:10.4g}, {e.high * scale:10.4g}]  {unit}"
                         + (f"  ({e.reason})" if e.reason else ""))
        else:
            lines.append(f"{name:28s} {'-':>10s} not identified: {e.reason}")
    for fit in result.fits:
        orders = fit.details.get("orders", {})
        for order, figures in orders.items():  # the angle servo: both lag orders, the chosen one marked
            if figures["nrmse_held_out"] is not None:
                chosen = " (chosen)" if order == fit.details.get("order") else ""
                lines.append(f"{fit.name} servo, {order}-order lag{chosen}: NRMSE {figures['nrmse_held_out']:.4f} on "
                             f"the held-out blocks ({figures['nrmse_train']:.4f} on the fitted ones)")
        if "noise_floor_nrmse" in fit.details:
            lines.append(f"{fit.name} servo: the angle sensor's noise floor is NRMSE {fit.details['noise_floor_nrmse']:.4f} "
                         "(its resolution's q/sqrt(12) or its noise, the larger): no model goes below it")
        if fit.nrmse_held_out is not None and not orders:
            lines.append(f"{fit.name} model: NRMSE {fit.nrmse_held_out:.4f} on the held-out blocks "
                         f"({fit.nrmse_train:.4f} on the fitted ones)")
    numbers = result.controller_numbers()
    if numbers:
        lines.append("controller: " + ", ".join(f"{k} {v:g} s" for k, v in numbers.items()))
    return lines


def _yaml_number(value: float) -> str:
    """``value`` as YAML reads a float: PyYAML takes ``9e-05`` (no dot) for a string."""
    text = repr(float(value))
    if "e" in text:
        text = f"{value:.12f}".rstrip("0")
    return text + "0" if text.endswith(".") else text


def profile_text(result: Identification) -> str:
    """identified.yaml: a realism profile (config/realism format) of the identified tractor."""
    values, numbers = result.profile_values(), result.controller_numbers()
    lines = [
        f"# Identified by `tractor-sil identify` from {result.bag}",
        "# (docs/identification.md). Only the actuators and the steering offset are identified; the",
        "# localisation's noise, the slope and the tyres are not (add them from your receiver's and",
        "# field's figures: docs/plant.md).",
    ]
    angle = result.command_interface == "ackermann"
    if angle:
        lines += ["# An angle-commanded steering: its servo (steer_servo_*) follows the angle target; run it with",
                  "# the ackermann interface and the improved controller, told the servo's delay below:",
                  "#   tractor-sil run --realism identified.yaml --command-interface ackermann --controller improved",
                  "# (the rate actuator's steer_dead_time and steer_lag are 0 under the servo)."]
    for name, estimate in result.estimates.items():
        if not estimate.identified:
            lines.append(f"# {name}: not identified: {estimate.reason}")
    lines += ["dynamics_node:", "  ros__parameters:"]
    if angle:
        lines += ["    steer_dead_time: 0.0  # [s] the servo replaces the rate actuator's dead time and lag",
                  "    steer_lag: 0.0  # [s]"]
    for name, value in values.items():
        e = result.profile_estimate(name)
        lines.append(f"    {name}: {_yaml_number(value)}  # [{UNITS[name]}] 95 % interval [{e.low:.5g}, {e.high:.5g}]"
                     + (f"; {e.reason}" if e.reason else ""))
    if not values and not angle:
        lines[-1] = "  ros__parameters: {}"
    lines += ["controller_node:", "  ros__parameters:"]
    if angle:  # a servo lags its targets: a target from the wheels' angle would ask for ever less
        lines.append('    angle_target_from: "commanded"  # the steering ECU runs its own angle servo')
    for name, value in numbers.items():
        lines.append(f"    {name}: {_yaml_number(value)}  # [s]")
    if not numbers and not angle:
        lines[-1] = "  ros__parameters: {}"
    tractor = []
    rate = values.get("steer_servo_rate_limit")
    if angle and rate:  # the wheels turn no faster: every node shares the tractor's limit
        tractor.append(f"    max_steer_rate: {_yaml_number(rate)}  # [rad/s] the servo's rate limit, the tractor's")
    if "wheelbase" in result.tractor:  # the log's tractor: the simulated one, the controller's and the planner's
        tractor.append(f"    wheelbase: {_yaml_number(result.tractor['wheelbase'])}  # [m] the log's tractor (its column map)")
    if tractor:
        lines += ["/**:", "  ros__parameters:", *tractor]
    return "\n".join(lines) + "\n"
