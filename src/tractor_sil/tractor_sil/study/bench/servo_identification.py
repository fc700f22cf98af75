"""The bench's servo-identification section (docs/real_logs.md, "Identifying the steering
servo"): angle-commanded tractors of known servos (the servo profile's sensors and noise) driven
through the ackermann interface by the servo programme, their bags identified, and the recovery
table: the true value, the identified one, its 95 % interval and the error; the targets."""

from __future__ import annotations

import math
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

from tractor_sil.study.bench.common import Target

# Servos to recover, over the servo profile's world: the fast one of a 50 Hz autosteer log, a
# slower valve behind a second-order lag, and one between them.
SERVO_CASES: dict[str, dict[str, float]] = {
    "fast": {"steer_servo_dead_time": 0.1, "steer_servo_time_constant": 0.13, "steer_servo_second_time_constant": 0.0,
             "steer_servo_rate_limit": math.radians(30.0), "steer_servo_dead_band": math.radians(0.1),
             "steer_servo_offset": math.radians(0.3)},
    "second_order": {"steer_servo_dead_time": 0.2, "steer_servo_time_constant": 0.25,
                     "steer_servo_second_time_constant": 0.1, "steer_servo_rate_limit": math.radians(15.0),
                     "steer_servo_dead_band": math.radians(0.3), "steer_servo_offset": math.radians(-0.5)},
    "middle": {"steer_servo_dead_time": 0.15, "steer_servo_time_constant": 0.2, "steer_servo_second_time_constant": 0.0,
               "steer_servo_rate_limit": math.radians(20.0), "steer_servo_dead_band": math.radians(0.2),
               "steer_servo_offset": 0.0},
}
# Tolerance of each recovered value (the feature's targets): absolute [SI] or relative.
SERVO_TOLERANCE = {"steer_servo_dead_time": (0.020, False), "steer_servo_time_constant": (0.15, True),
                   "steer_servo_second_time_constant": (0.15, True), "steer_servo_rate_limit": (0.10, True),
                   "steer_servo_dead_band": (math.radians(0.1), False), "steer_servo_offset": (math.radians(0.1), False)}
SERVO_PROGRAMME = "servo"  # config/excitation/servo.yaml
ANGLE_KEYS = ("steer_servo_rate_limit", "steer_servo_dead_band", "steer_servo_offset")
# Each bag is identified as it is and through a CSV (export-log, import-log: the ECU's log a
# real tractor gives, with its row clock and without the simulator's identity).
SERVO_PATHS = ("bag", "csv")


def servo_world(case: dict[str, float], folder: Path, name: str) -> tuple[Path, Path]:
    """The servo profile's world with ``case``'s servo, and a parameter file that runs both nodes
    through the ackermann interface with the targets an angle servo needs."""
    import yaml

    from tractor_sil.config.files import realism_path
    from tractor_sil.config.realism import load_realism

    base = load_realism(realism_path("servo"))
    # The tractor's cylinder at the default 1 rad/s, beyond its servo's limit (the servo profile
    # gives every node its servo's 30 deg/s: a programme's steps could not go beyond it then).
    world = {key: value for key, value in {**base["dynamics_node"], **case}.items() if key != "max_steer_rate"}
    numbers = {key: value for key, value in base["controller_node"].items() if key != "max_steer_rate"}
    profile = folder / f"{name}.yaml"
    profile.write_text(yaml.safe_dump({"dynamics_node": {"ros__parameters": world},
                                       "controller_node": {"ros__parameters": numbers}}), encoding="utf-8")
    interface = folder / "ackermann.yaml"
    interface.write_text(yaml.safe_dump({node: {"ros__parameters": {"command_interface": "ackermann"}}
                                         for node in ("controller_node", "dynamics_node")}), encoding="utf-8")
    return profile, interface


def servo_bag(case: dict[str, float], folder: Path, name: str, seed: int = 1) -> Path:
    """The servo programme played through the ackermann interface on ``case``'s tractor: its bag."""
    from tractor_sil.run.session import run_scenario

    profile, interface = servo_world(case, folder, name)
    run_scenario("straight", config=[interface], controller="excitation", program=SERVO_PROGRAMME, realism=str(profile),
                 seed=seed, out_dir=folder / name, plots=False)
    return folder / name / "bag"


def recovery_row(name: str, truth: dict[str, float], result: Any) -> dict[str, Any]:
    """One case's row: per parameter the true and identified values, the interval, the error and
    whether it is within its tolerance."""
    row: dict[str, Any] = {"case": name, "wall_time_s": result.wall_time_s, "cpu_time_s": result.cpu_time_s,
                           "duration_s": result.duration_s, "parameters": {}}
    steering = next(fit for fit in result.fits if fit.name == "steering")
    row["order"] = steering.details.get("order")
    row["nrmse_held_out"] = {order: figures["nrmse_held_out"] for order, figures in steering.details.get("orders", {}).items()}
    for key, (tolerance, relative) in SERVO_TOLERANCE.items():
        # a log this simulator wrote: its true servo is the one the simulator replays (an imported
        # log's table is the servo alone, which takes the simulator's PI servo in)
        e, true = result.profile_estimate(key), truth[key]
        limit = tolerance * true if relative and true > 0.0 else (tolerance if not relative else 0.0)
        if key == "steer_servo_second_time_constant" and true == 0.0:
            limit = 0.02  # [s] a first-order servo: its second lag is 0, or one too short to matter
        error = None if e.value is None else e.value - true
        row["parameters"][key] = {"true": true, "value": e.value, "interval_95": [e.low, e.high], "error": error,
                                  "tolerance": limit, "within": error is not None and abs(error) <= limit + 1e-12,
                                  "reason": e.reason}
    return row


def csv_round_trip(bag: Path, folder: Path, column_map: Path | None = None) -> Path:
    """``bag`` written as an ECU's CSV log (export-log, the example column map) and read back
    (import-log): the imported log's bag, as identify reads a real tractor's."""
    from tractor_sil.config.files import config_dir
    from tractor_sil.record.log_export import export_log
    from tractor_sil.record.log_import import import_log

    column_map = column_map or config_dir() / "logs" / "example.yaml"
    folder.mkdir(parents=True, exist_ok=True)
    export_log(bag, column_map, folder / "log.csv")
    import_log(folder / "log.csv", column_map, folder / "imported")
    return folder / "imported"


def servo_recovery(cases: dict[str, dict[str, float]], folder: Path, log: Callable[[str], None],
                   seed: int = 1, paths: tuple[str, ...] = SERVO_PATHS) -> list[dict[str, Any]]:
    """For each case and path (the run's bag; its CSV export imported again): identified; the
    recovery rows."""
    from tractor_sil.analyse.identify.pipeline import identify_bag

    rows = []
    for name, case in cases.items():
        run_bag = servo_bag(case, folder, name, seed)
        for path in paths:
            bag = run_bag if path == "bag" else csv_round_trip(run_bag, folder / name)
            row = recovery_row(name, case, identify_bag(bag, folder / name / f"identified_{path}", plots=False))
            row["path"] = path
            rows.append(row)
            log(f"  {name:12s} {path:3s} {row['order']} order  " + "  ".join(
            f"{k.removeprefix('steer_servo_')} {shown(k, p['true'])}->{shown(k, p['value'])}{'' if p['within'] else '!'}"
                for k, p in row["parameters"].items()) + f"  ({row['cpu_time_s']:.1f} s CPU)")
    return rows


def servo_section(quick: bool, log: Callable[[str], None]) -> dict[str, Any]:
    """The section as the bench runs it: every case, or (quick) the fast servo alone."""
    cases = {"fast": SERVO_CASES["fast"]} if quick else SERVO_CASES
    log("servo identification (the servo programme through the ackermann interface, servo profile's sensors, seed 1):")
    with tempfile.TemporaryDirectory(prefix="tractor-sil-servo-") as tmp:
        return {"recovery": servo_recovery(cases, Path(tmp), log)}


def servo_targets(section: dict[str, Any]) -> list[Target]:
    return [Target(f"servo identify {row['case']} ({row['path']}): {key} within {shown(key, p['tolerance'])}",
                   in_shown_unit(key, p["value"]), f"true {shown(key, p['true'])}", bool(p["within"]))
            for row in section["recovery"] for key, p in row["parameters"].items()]


def in_shown_unit(key: str, value: float | None) -> float | None:
    """A servo parameter [SI] in the unit the table shows it in: angles in degrees, times in seconds."""
    if value is None:
        return None
    return math.degrees(value) if key == "steer_servo_rate_limit" or key in ANGLE_KEYS else value


def shown(key: str, value: float | None) -> str:
    """A servo parameter as the table shows it, with its unit."""
    if value is None:
        return "-"
    if key == "steer_servo_rate_limit":
        return f"{in_shown_unit(key, value):.2f} deg/s"
    return f"{in_shown_unit(key, value):.3f} deg" if key in ANGLE_KEYS else f"{value:.4f} s"


def servo_markdown(section: dict[str, Any] | None) -> list[str]:
    """The recovery table, led by a blank line."""
    if not section:
        return []
    lines = ["", "## Servo identification (`tractor-sil identify` on angle-commanded tractors; docs/real_logs.md)", "",
             "The servo programme (config/excitation/servo.yaml) through the ackermann interface, the servo profile's "
             "sensors (angle noise 0.05 deg, resolution 0.1 deg), seed 1; each run's bag identified as it is (bag) and "
             "written as an ECU's CSV log and imported again (csv: export-log, import-log with config/logs/example.yaml).",
             "",
             "| case | path | parameter | true | identified | 95 % interval | error | within |", "|---|---|---|---|---|---|---|---|"]
    for row in section["recovery"]:
        for key, p in row["parameters"].items():
            low, high = p["interval_95"]
            error = "-" if p["error"] is None else shown(key, p["error"])
            lines.append(f"| {row['case']} | {row['path']} | {key} | {shown(key, p['true'])} | {shown(key, p['value'])} | "
                         f"{shown(key, low)} .. {shown(key, high)} | {error} | {'yes' if p['within'] else '**no**'} |")
    lines += ["", "| case | path | order chosen | held-out NRMSE first / second | identify CPU [s] | bag [s] |",
              "|---|---|---|---|---|---|"]
    for row in section["recovery"]:
        nrmse = " / ".join("-" if row["nrmse_held_out"].get(o) is None else f"{row['nrmse_held_out'][o]:.4f}"
                           for o in ("first", "second"))
        lines.append(f"| {row['case']} | {row['path']} | {row['order']} | {nrmse} | {row['cpu_time_s']:.2f} | {row['duration_s']:.1f} |")
    return lines
