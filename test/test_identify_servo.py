"""tractor-sil identify on an angle-commanded steering: the servo of docs/interfaces.md (dead time,
first- or second-order lag, rate limit, dead band, offset) recovered from the commanded and the
measured angle, on the engaged spans only; what a log cannot tell named with the reason; and the
bag path (/tractor/cmd/ackermann, /tractor/joint_states, /tractor/engaged) to identified.yaml.

The data: a reference simulation of the servo written here, step by step at the simulator's
physics step as the contract states it, sampled at 50 Hz with the angle sensor's noise."""

import json
import math
import random

import numpy as np
import pytest

from tractor_common.driver_commands import AckermannCommand
from tractor_common.messages import ackermann_to_msg, bool_to_msg, header_to_msg, parameters_to_msg
from tractor_common.topics import TOPIC_BY_KEY
from tractor_sil.analyse.identify.angle_bag import angle_signals_from_bag, engaged_spans, is_angle_bag, split_at_gaps
from tractor_sil.analyse.identify.pipeline import identify_bag
from tractor_sil.analyse.identify.result import GOOD_NRMSE, NOISE_MARGIN, identify_angle_signals
from tractor_sil.analyse.identify.servo import AngleServo, delayed, servo_angle
from tractor_sil.analyse.identify.servo_fit import fit_servo
from tractor_sil.analyse.identify.signals import AngleSignals
from tractor_sil.cli.main import main
from tractor_sil.config.realism import load_realism
from tractor_sil.record.bag import BagRecorder, typestore
from tractor_sil.study.bench.servo_identification import SERVO_CASES, csv_round_trip, recovery_row, servo_bag

DT = 0.01  # [s] the simulator's physics step
PERIOD = 0.02  # [s] the log's sample period (50 Hz)
NOISE = math.radians(0.05)  # [rad] the angle sensor's noise (1 sigma)
FAST = {"dead_time": 0.1, "time_constant": 0.13, "second_time_constant": 0.0, "rate_limit": math.radians(30.0),
        "dead_band": math.radians(0.1), "offset": math.radians(0.3)}
SLOW = {"dead_time": 0.2, "time_constant": 0.25, "second_time_constant": 0.1, "rate_limit": math.radians(15.0),
        "dead_band": math.radians(0.3), "offset": math.radians(-0.5)}


def reference(target: list[float], true: dict[str, float], phi0: float = 0.0) -> np.ndarray:
    """The contract's servo at DT from the target held at each step (a list at DT), the angle at
    each step: u = target(t - Td) interpolated between steps, e = u + o - phi, r* = 0 within the
    dead band else clip(e (1 - exp(-dt / tau1)) / dt, -R, R), the second lag on the rate."""
    td, tau1, tau2 = true["dead_time"], true["time_constant"], true["second_time_constant"]
    rate_limit, band, offset = true["rate_limit"], true["dead_band"], true["offset"]
    m, f = int(td / DT + 1e-9), td / DT - int(td / DT + 1e-9)
    phi, r, out = phi0, 0.0, []
    for k in range(len(target)):
        u = (1 - f) * target[max(k - m, 0)] + f * target[max(k - m - 1, 0)]
        out.append(phi)
        e = u + offset - phi
        wanted = 0.0 if abs(e) <= band else min(max(e * (1 - math.exp(-DT / tau1)) / DT, -rate_limit), rate_limit)
        if tau2 > 0:
            r += (wanted - r) * (1 - math.exp(-DT / tau2))
            wanted = min(max(r, -rate_limit), rate_limit)
        phi += wanted * DT
    return np.asarray(out)


def programme(seed: int = 3) -> list[float]:
    """Targets every PERIOD [rad]: ramps at 0.3 rad/s and steps of 3 and 6 deg held 2.5 s, a step
    of 12 deg (beyond the rate limit times the lag), steps of 0.5 deg, a PRBS of +-4 deg."""
    deg = math.radians
    steps = [(0.0, 2.0, None), (deg(3), 2.5, 0.3), (0.0, 2.5, 0.3), (deg(-3), 2.5, 0.3), (0.0, 2.5, 0.3),
             (deg(6), 2.5, None), (0.0, 2.5, None), (deg(-6), 2.5, None), (0.0, 2.5, 1.0), (deg(0.5), 2.0, None),
             (0.0, 2.0, None), (deg(-0.5), 2.0, None), (0.0, 2.0, None), (deg(12), 2.5, None), (0.0, 2.5, None)]
    rng = random.Random(seed)
    steps += [(deg(4) * rng.choice((1, -1)), 0.8, 0.3) for _ in range(12)] + [(0.0, 2.0, None)]
    values, angle = [0.0], 0.0
    for target, hold, rate in steps:
        n = int(abs(target - angle) / rate / PERIOD) if rate else 0
        values += [angle + (target - angle) * i / n for i in range(1, n + 1)]
        values += [target] * (int(hold / PERIOD) + 1)
        angle = target
    return values


def logged(true: dict[str, float], seed: int = 1, targets: list[float] | None = None) -> AngleSignals:
    """The programme's commands at 50 Hz, the reference servo's angle sampled at 50 Hz with noise."""
    targets = programme() if targets is None else targets
    at_dt = [value for value in targets for _ in range(round(PERIOD / DT))]
    angle = reference(at_dt, true)[:: round(PERIOD / DT)]
    t = np.arange(len(targets)) * PERIOD
    noisy = angle + np.random.default_rng(seed).normal(0.0, NOISE, angle.size)
    return AngleSignals(t, np.asarray(targets), np.zeros(len(targets)), t, noisy, [(0.0, float(t[-1]))])


def within(estimates: dict, true: dict[str, float]) -> None:
    assert abs(estimates["steer_servo_dead_time"].value - true["dead_time"]) <= 0.020
    assert estimates["steer_servo_time_constant"].value == pytest.approx(true["time_constant"], rel=0.15)
    assert estimates["steer_servo_rate_limit"].value == pytest.approx(true["rate_limit"], rel=0.10)
    assert abs(estimates["steer_servo_dead_band"].value - true["dead_band"]) <= math.radians(0.1)
    assert abs(estimates["steer_servo_offset"].value - true["offset"]) <= math.radians(0.1)


def test_the_model_is_the_contracts_servo():
    """servo_angle at DT gives the reference's angle to rounding, both orders; a dead time of a
    fraction of a step interpolates between the neighbouring held targets."""
    targets = [value for value in programme()[:1500] for _ in range(2)]
    for true in (FAST, SLOW):
        modelled, _ = servo_angle(np.asarray(targets), AngleServo(**true), DT, 0.0)
        assert np.max(np.abs(modelled - reference(targets, true))) < 1e-9
    u = np.array([0.0, 0.0, 1.0, 1.0, 1.0])
    assert delayed(u, 0.025, DT).tolist() == pytest.approx([0.0, 0.0, 0.0, 0.0, 0.5])


@pytest.mark.parametrize("name, true, order", [("fast", FAST, "first"), ("slow", SLOW, "second")])
def test_a_known_servo_is_recovered_and_its_order_chosen(name, true, order):
    report = fit_servo(logged(true))
    estimates = {e.name: e for e in report.estimates}
    assert all(e.identified for e in report.estimates), [(e.name, e.reason) for e in report.estimates]
    within(estimates, true)
    if order == "second":
        assert estimates["steer_servo_second_time_constant"].value == pytest.approx(true["second_time_constant"], rel=0.15)
    assert report.details["order"] == order
    orders = report.details["orders"]
    assert set(orders) == {"first", "second"} and all(o["nrmse_held_out"] is not None for o in orders.values())
    assert report.nrmse_held_out < 0.05
    assert any(f"{order}-order lag chosen" in note for note in report.notes)


def test_a_span_engaged_on_a_full_lock_command_is_primed_with_the_commands_before_it():
    """An ECU engages on the very row of its first command, here a step to 20 deg: the dead time
    holds the commands logged before the span (0, not the step), the servo starts from the angle
    measured there."""
    deg = math.radians
    targets = [0.0] * 100 + [deg(20.0)] * 150 + [0.0] * 150 + programme()[:1200]
    signals = logged(FAST, targets=targets)
    signals.segments = [(2.0, float(signals.target_t[-1]))]
    estimates = {e.name: e for e in fit_servo(signals).estimates}
    within(estimates, FAST)


def small_steps(big: float = 0.0) -> list[float]:
    """Targets every PERIOD [rad]: a step of ``big`` deg and back, then steps of 0.5 to 1.5 deg
    from either side, each held 2 s (the servo settles within its dead band)."""
    deg = math.radians
    values = [0.0] * 50 + [deg(big)] * 125 + [0.0] * 125
    for size in (1.0, -1.0, 1.5, -0.5, 0.5, -1.5, 1.0, -1.0) * 2:
        values += [deg(size)] * 100 + [0.0] * 100
    return values


def test_a_limit_barely_reached_is_a_lower_bound():
    """One step of 7 deg, whose first samples ask the servo for 54 deg/s against its 30: the
    limit cuts for some 0.2 s, which the fit places where a few samples want it: named, not
    identified."""
    estimates = {e.name: e for e in fit_servo(logged(FAST, targets=small_steps(7.0))).estimates}
    rate = estimates["steer_servo_rate_limit"]
    assert not rate.identified and rate.reason.startswith("barely reached"), rate
    assert float(rate.reason.split("at least about ")[1].split()[0]) <= FAST["rate_limit"] * 1.05  # the noise: "about"
    assert abs(estimates["steer_servo_dead_time"].value - FAST["dead_time"]) <= 0.02


def test_small_steering_at_the_sensors_resolution_is_not_doubtful():
    """Steps of a degree read by a 0.1 deg sensor: the quantisation's q/sqrt(12) is a tenth of
    the angle's spread, so the best model's NRMSE is above 0.05; within 1.5 times the sensor's
    noise floor it is as good as the log can show, and not called doubtful."""
    signals = logged(FAST, targets=small_steps())
    q = math.radians(0.1)
    signals.steer_angle = np.round(signals.steer_angle / q) * q
    result = identify_angle_signals(signals)
    fit = result.fits[0]
    assert fit.nrmse_held_out > GOOD_NRMSE  # the fixed rule would have called it doubtful
    assert fit.details["noise_floor_nrmse"] > fit.nrmse_held_out / NOISE_MARGIN
    assert result.doubtful(fit) is None
    assert abs(result.value("steer_servo_dead_time") - FAST["dead_time"]) <= 0.02


def test_a_limit_never_reached_and_a_band_never_dwelt_in_are_named():
    """Only slow ramps (the servo never asked for its limit) and a sine (the command never stood
    still): the rate limit and the dead band not identified, with the reason; the rest is."""
    t = np.arange(3000) * PERIOD
    sweep = (math.radians(4.0) * np.sin(2 * math.pi * 0.2 * t) * np.minimum(t / 5.0, 1.0)).tolist()
    report = fit_servo(logged(FAST, targets=sweep))
    estimates = {e.name: e for e in report.estimates}
    assert not estimates["steer_servo_rate_limit"].identified
    assert estimates["steer_servo_rate_limit"].reason.startswith("never reached")
    assert not estimates["steer_servo_dead_band"].identified
    assert "never dwelt within it" in estimates["steer_servo_dead_band"].reason
    assert abs(estimates["steer_servo_dead_time"].value - FAST["dead_time"]) <= 0.02


def test_a_command_that_hardly_moves_identifies_nothing():
    report = fit_servo(logged(FAST, targets=[math.radians(0.5)] * 1000))
    assert not any(e.identified for e in report.estimates)
    assert "hardly moved" in report.estimates[0].reason


def test_engaged_spans():
    ns = 1_000_000_000
    assert engaged_spans([], 0, 0.0, 9.0) == [(0.0, 9.0)]
    assert engaged_spans([(1 * ns, True), (4 * ns, False), (6 * ns, True)], 0, 0.0, 9.0) == [(1.0, 4.0), (6.0, 9.0)]
    assert engaged_spans([(0, False)], 0, 0.0, 9.0) == []


def write_angle_bag(path, signals: AngleSignals, engaged: list[tuple[float, bool]] | None, identity: dict | None = None):
    """An imported log's bag (the contract's topics): the targets on /tractor/cmd/ackermann, the
    measured angle on /tractor/joint_states (front_steer only), the engaged states."""
    store = typestore()
    types = store.types
    topics = [TOPIC_BY_KEY[key] for key in ("cmd_ackermann", "joint_states", "engaged", "parameters")]
    t0 = 1_700_000_000 * 10**9  # a log's own epoch time
    with BagRecorder(path, store, topics) as bag:
        bag.write(TOPIC_BY_KEY["parameters"], t0, parameters_to_msg(
            "log_import", {"steering_command_kind": "angle", **(identity or {})}, types))
        for state_t, state in engaged or []:
            bag.write(TOPIC_BY_KEY["engaged"], t0 + round(state_t * 1e9), bool_to_msg(state, types))
        for t, angle in zip(signals.target_t, signals.target):
            stamp = t0 + round(t * 1e9)
            bag.write(TOPIC_BY_KEY["cmd_ackermann"], stamp, ackermann_to_msg(AckermannCommand(stamp, 1.3, angle, 0.0), types))
        for t, angle in zip(signals.joint_t, signals.steer_angle):
            stamp = t0 + round(t * 1e9)
            msg = types["sensor_msgs/msg/JointState"](
                header=header_to_msg(stamp, "base_link", types), name=["front_steer"],
                position=np.array([angle]), velocity=np.zeros(0), effort=np.zeros(0))
            bag.write(TOPIC_BY_KEY["joint_states"], stamp, msg)
    return path


def test_an_angle_servo_profile_runs_under_ackermann_unless_told_otherwise(tmp_path, capsys):
    """A profile with an angle servo (steer_servo_time_constant > 0) selects the ackermann
    interface (the float64 rate commands would bypass the servo), and the run says so; the
    option, the profile or a --config file naming the interface wins."""
    from tractor_sil.config.files import scenario_path
    from tractor_sil.run.session import prepare_parameters

    profile = tmp_path / "identified.yaml"
    profile.write_text("dynamics_node:\n  ros__parameters:\n    steer_dead_time: 0.0\n    steer_lag: 0.0\n"
                       "    steer_servo_time_constant: 0.13\n    steer_servo_dead_time: 0.1\n")
    straight = scenario_path("straight")

    def interfaces(**given):
        parameters = prepare_parameters(given.pop("config", None), straight, realism=str(profile), **given)
        return {parameters[node]["command_interface"] for node in ("controller_node", "dynamics_node")}

    assert interfaces() == {"ackermann"}
    assert interfaces(command_interface="float64") == {"float64"}
    config = tmp_path / "float64.yaml"
    config.write_text('/**:\n  ros__parameters:\n    command_interface: "float64"\n')
    assert interfaces(config=str(config)) == {"float64"}
    assert {prepare_parameters(None, straight)[node]["command_interface"]
            for node in ("controller_node", "dynamics_node")} == {"float64"}
    run = tmp_path / "run"
    assert main(["run", "--scenario", "straight", "--realism", str(profile), "--duration", "2", "--no-plots",
                 "--no-bag", "--quiet", "--out", str(run)]) == 0
    err = capsys.readouterr().err
    assert "note: command_interface ackermann" in err and "bypass" not in err and "without it" not in err


def test_an_imported_logs_bag_is_identified_on_its_engaged_spans(tmp_path, capsys):
    """Disengaged, a driver steers by hand (here: the wheels somewhere else entirely): those
    spans are left out, and identified.yaml carries the servo's keys for the ackermann interface."""
    signals = logged(FAST)
    hand = (signals.joint_t > 20.0) & (signals.joint_t < 24.0)
    signals.steer_angle[hand] += math.radians(5.0)
    bag = write_angle_bag(tmp_path / "bag", signals, [(0.0, True), (19.9, False), (24.2, True)], {"wheelbase": 2.9})
    assert is_angle_bag(bag)
    read = angle_signals_from_bag(bag)
    assert read.segments == [pytest.approx((0.0, 19.9)), pytest.approx((24.2, float(signals.target_t[-1])))]
    assert read.plant_rate == math.inf  # a foreign log: no simulated plant's limit behind it
    out = tmp_path / "out"
    assert main(["identify", str(bag), "--out", str(out), "--no-plots"]) == 0
    # the profile is made for the improved controller (told the servo's delay): the hint names it
    assert "--command-interface ackermann --controller improved" in capsys.readouterr().out
    result = identify_bag(bag, None)
    # The log's servo has no simulator behind it: the servo alone is its own, and the table's
    # (the figures fitted through the simulator's steering-rate servo are those identified.yaml
    # replays, and only those).
    within(result.estimates, FAST)
    replayed = result.fits[0].details["simulator"]["values"]
    assert any("the servo alone is reported" in note for note in result.notes)
    profile = load_realism(out / "identified.yaml")["dynamics_node"]
    for name in ("steer_servo_dead_time", "steer_servo_time_constant"):
        assert profile[name] == pytest.approx(replayed[name], abs=1e-5)
        assert abs(replayed[name] - result.value(name)) < 0.03  # a PI servo of 40/s: a few ms moved
    text = (out / "identified.yaml").read_text()
    assert "--command-interface ackermann" in text
    for key in ("steer_servo_dead_time", "steer_servo_time_constant", "steer_servo_rate_limit", "steer_servo_dead_band",
                "steer_servo_offset", "steer_dead_time: 0.0", "steer_lag: 0.0"):
        assert key in text, key
    # the log's tractor (its column map's wheelbase) is the simulated one, and the controller's
    whole = load_realism(out / "identified.yaml")
    assert whole["dynamics_node"]["wheelbase"] == whole["controller_node"]["wheelbase"] == 2.9
    written = json.loads((out / "identify.json").read_text())
    assert set(written["fits"]["steering"]["orders"]) == {"first", "second"}
    assert written["controller_node"]["improved_actuation_delay"] == pytest.approx(0.23, abs=0.04)


def test_a_bag_without_the_measured_angle_is_refused(tmp_path, capsys):
    signals = logged(FAST, targets=programme()[:200])
    bag = write_angle_bag(tmp_path / "bag", signals, None)
    # the joint states without the steering joint: a log of another joint only
    broken = tmp_path / "broken"
    store = typestore()
    with BagRecorder(broken, store, [TOPIC_BY_KEY["cmd_ackermann"], TOPIC_BY_KEY["joint_states"]]) as writer:
        for t, angle in zip(signals.target_t, signals.target):
            stamp = round(t * 1e9) + 1
            writer.write(TOPIC_BY_KEY["cmd_ackermann"], stamp,
                         ackermann_to_msg(AckermannCommand(stamp, 1.0, angle, 0.0), store.types))
            writer.write(TOPIC_BY_KEY["joint_states"], stamp, store.types["sensor_msgs/msg/JointState"](
                header=header_to_msg(stamp, "base_link", store.types), name=["rear_wheel"], position=np.zeros(1),
                velocity=np.zeros(1), effort=np.zeros(0)))
    assert main(["identify", str(broken), "--out", str(tmp_path / "o1"), "--no-plots"]) == 2
    err = capsys.readouterr().err
    assert "/tractor/joint_states" in err and "front_steer" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o1" / "identified.yaml").exists()
    assert angle_signals_from_bag(bag).notes[-1].startswith("the bag has no /tractor/engaged")


@pytest.fixture(scope="module")
def simulated(tmp_path_factory):
    """The servo programme through the ackermann interface on the fast servo (the servo profile's
    sensors: angle noise 0.05 deg, resolution 0.1 deg): the run's bag, and its CSV round trip."""
    folder = tmp_path_factory.mktemp("servo")
    bag = servo_bag(SERVO_CASES["fast"], folder, "fast")
    return bag, csv_round_trip(bag, folder / "csv")


@pytest.mark.parametrize("path", ["bag", "csv"])
def test_a_simulated_angle_commanded_tractor_is_recovered(simulated, path, tmp_path):
    """As the run recorded it, and as an ECU's CSV log read back (export-log, import-log): each
    servo parameter within its target of the true value."""
    bag = simulated[0] if path == "bag" else simulated[1]
    if path == "bag":  # the programme's targets, at the servo's own rate
        assert not np.any(angle_signals_from_bag(bag).target_cap)
    row = recovery_row("fast", SERVO_CASES["fast"], identify_bag(bag, tmp_path / "out", plots=False))
    assert row["order"] == "first"
    for key, p in row["parameters"].items():
        assert p["within"], (key, p)
    assert all(nrmse < 0.05 for nrmse in row["nrmse_held_out"].values())


def test_the_identified_profile_runs_the_angle_servo(simulated, tmp_path, capsys):
    """identified.yaml is a realism profile of that servo, run with the ackermann interface."""
    out = tmp_path / "identified"
    assert main(["identify", str(simulated[1]), "--out", str(out), "--no-plots"]) == 0
    assert "--command-interface ackermann --controller improved" in capsys.readouterr().out
    profile = load_realism(out / "identified.yaml")
    dynamics = profile["dynamics_node"]
    assert dynamics["steer_servo_dead_time"] == pytest.approx(0.1, abs=0.02)
    assert dynamics["steer_dead_time"] == 0.0 and dynamics["steer_lag"] == 0.0
    assert profile["controller_node"]["angle_target_from"] == "commanded"
    run = tmp_path / "run"
    assert main(["run", "--scenario", "straight", "--realism", str(out / "identified.yaml"), "--command-interface",
                 "ackermann", "--duration", "5", "--no-plots", "--quiet", "--out", str(run)]) == 0
    recorded = angle_signals_from_bag(run / "bag")
    assert recorded.plant_servo is not None and recorded.target.size > 100  # the angle targets were sent


def test_an_excitation_programme_sends_its_planned_angles_through_the_ackermann_interface():
    """Open loop from the angle at its start: the target is the programme's angle, whatever the
    wheels do meanwhile, at the servo's own rate (steering_angle_velocity 0)."""
    from tractor_fuzzy_pid.excitation import ExcitationTracker, compile_programme
    from tractor_fuzzy_pid.tracking import Reference, VehicleState

    programme = compile_programme({"speed": 1.0, "steer_rate": 0.3, "area": {"ahead": 100, "behind": 5, "left": 20,
                                   "right": 20}, "segments": [{"steer_deg": 6.0, "hold": 1.0}]}, "test.yaml",
                                  max_steer_angle=math.radians(35.0), max_steer_rate=1.0)
    tracker = ExcitationTracker(programme)
    ref = Reference(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    tracker.step(VehicleState(0.0, 0.0, 0.0, 0.0, 0.01, 0.0), ref, 0.02)  # the wheels at 0.01 rad at the start
    assert tracker.planned_angle == pytest.approx(0.01)
    ramp_end = 1.0 + math.radians(6.0) / 0.3  # from rest to 1 m/s first
    tracker.step(VehicleState(0.0, 0.0, 0.0, 1.0, -0.2, ramp_end + 0.5), ref, 0.02)  # the wheels anywhere
    assert tracker.planned_angle == pytest.approx(0.01 + math.radians(6.0))


def test_a_gap_in_the_log_splits_a_span():
    t = np.concatenate([np.arange(0.0, 2.0, 0.02), np.arange(3.0, 5.0, 0.02)])
    assert split_at_gaps([(0.0, 5.0)], t) == [(0.0, pytest.approx(1.98)), (3.0, 5.0)]
    assert split_at_gaps([(0.0, 1.0), (3.5, 5.0)], t) == [(0.0, 1.0), (3.5, 5.0)]


def test_a_step_at_the_tractors_full_rate():
    from tractor_fuzzy_pid.excitation import compile_programme

    document = {"speed": 1.0, "steer_rate": 0.3, "area": {"ahead": 100, "behind": 5, "left": 20, "right": 20},
                "segments": [{"steer_deg": 6.0, "steer_rate": "max", "hold": 1.0}]}
    programme = compile_programme(document, "test.yaml", max_steer_angle=math.radians(35.0), max_steer_rate=0.5)
    assert max(programme.rates) == pytest.approx(0.5)


def test_a_curvature_commanded_log_is_identified_as_angles_and_says_so(tmp_path):
    """import-log turned the curvature into angles (atan(kappa L)); its identity says so."""
    signals = logged(FAST, targets=programme()[:1200])
    bag = write_angle_bag(tmp_path / "bag", signals, None, {"steering_command_kind": "curvature", "wheelbase": 2.9})
    read = angle_signals_from_bag(bag)
    assert read.kind == "curvature"
    assert any("curvature, turned into angles with the wheelbase 2.9 m" in note for note in read.notes)
