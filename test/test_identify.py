"""tractor-sil identify on simulated excitation bags of known tractors: the values within their
tolerances and inside their 95 % intervals, what a bag cannot tell named with the reason, a bag
without joint states refused naming the topic, and the identified profile simulating."""

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag2 import Reader, StoragePlugin, Writer

from tractor_common.errors import BagError
from tractor_sil.analyse.identify.bag import signals_from_bag
from tractor_sil.analyse.identify.pipeline import identify_bag
from tractor_sil.cli.main import main
from tractor_sil.config.realism import load_realism
from tractor_sil.record.bag import typestore
from tractor_sil.run.session import run_scenario
from tractor_sil.study.bench.identification import IDENTIFY_CASES, IDENTIFY_TOLERANCE, identify_profile


def excitation_bag(folder: Path, case: str, seed: int = 1) -> tuple[Path, dict[str, float]]:
    profile, truth = identify_profile(IDENTIFY_CASES[case], folder, case)
    run_scenario("straight", controller="excitation", program="steering", realism=str(profile), seed=seed,
                 out_dir=folder / case, plots=False)
    return folder / case / "bag", truth


@pytest.fixture(scope="module")
def bags(tmp_path_factory):
    folder = tmp_path_factory.mktemp("identify")
    return {case: excitation_bag(folder, case) for case in ("field", "quick")}


@pytest.mark.parametrize("case", ["field", "quick"])
def test_the_actuators_of_a_known_tractor_are_recovered(bags, case, tmp_path):
    bag, truth = bags[case]
    result = identify_bag(bag, tmp_path / "out")
    for name, (tolerance, relative) in IDENTIFY_TOLERANCE.items():
        e = result.estimates[name]
        limit = tolerance * truth[name] if relative else tolerance
        assert e.identified, (name, e.reason)
        assert abs(e.value - truth[name]) <= limit, (name, e.value, truth[name])
        if name != "steer_offset":  # seed 1's noise puts it 2.4 sigma high: see the next test
            assert e.low <= truth[name] <= e.high, (name, e.low, truth[name], e.high)
    for fit in result.fits:
        assert fit.nrmse_held_out is not None and fit.nrmse_held_out < 0.1, fit.name
    # The controller's two numbers, from what was identified.
    numbers = result.controller_numbers()
    assert numbers["improved_actuation_delay"] == pytest.approx(truth["steer_dead_time"] + truth["steer_lag"], abs=0.03)
    assert numbers["improved_speed_lead"] == pytest.approx(truth["drive_lag"] + 0.04, rel=0.05)
    written = json.loads((tmp_path / "out" / "identify.json").read_text())
    assert written["parameters"]["steer_lag"]["interval_95"][0] <= truth["steer_lag"]
    assert (tmp_path / "out" / "identify.png").stat().st_size > 10_000


def test_a_whole_programme_says_it_played_to_its_end(bags):
    metrics = json.loads((bags["field"][0].parent / "metrics.json").read_text())
    assert metrics["excitation"]["ended"] == "complete"
    assert metrics["excitation"]["programme_time_s"] > 60.0


def test_the_offset_of_seed_1_is_as_far_out_as_its_yaw_rate_noise_puts_it(bags):
    """Seed 1's draw of the odometry's yaw-rate noise moves the field case's offset by +0.015 deg
    (1.8 sigma of that noise's share) and its draw of the angle sensor's noise by a further
    +0.006 deg: 2.4 sigma in all, and its 95 % interval misses the true value (over seeds the
    intervals cover: docs/identification.md, section 4). The same bag with the true yaw rate
    (the bag's ground truth, never used by identify) puts the true offset inside the interval:
    the miss is that noise, not a bias."""
    import numpy as np

    from tractor_common.messages import odometry_from_msg
    from tractor_sil.analyse.identify.bag import signals_from_bag
    from tractor_sil.analyse.identify.estimates import CONFIDENCE_Z
    from tractor_sil.analyse.identify.yaw import fit_yaw
    from tractor_sil.record.bag import read_bag
    from tractor_sil.record.identity import resolve_bag

    bag, truth = bags["field"]
    signals = signals_from_bag(bag)
    true_odometry = [odometry_from_msg(m.message) for m in read_bag(resolve_bag(bag), ["/tractor/ground_truth/odom"]).messages]
    stamps = np.array([o.stamp_ns for o in true_odometry], dtype=float)
    stamps = (stamps - stamps[0]) / 1e9 + signals.odom_t[0]  # the same instants as /tractor/odom's stamps
    noisy = fit_yaw(signals).estimates[0]
    signals.yaw_rate = np.interp(signals.odom_t, stamps, [o.yaw_rate for o in true_odometry])
    clean = fit_yaw(signals).estimates[0]
    sigma = (noisy.high - noisy.low) / (2.0 * CONFIDENCE_Z)
    assert (noisy.value - truth["steer_offset"]) / sigma > 1.5
    assert abs(clean.value - truth["steer_offset"]) < 1.0 * sigma
    assert clean.low <= truth["steer_offset"] <= clean.high


def test_the_field_slope_is_told_from_the_offset(bags, tmp_path):
    """The field falls towards +x at 8 deg: over the U-turn's headings its side slip is told from
    the 0.3 deg offset (docs/plant.md: (a_F - a_R) M g sin(slope) = 1.6 deg here)."""
    result = identify_bag(bags["field"][0], None, plots=False)
    slip, azimuth = result.estimates["side_slip"], result.estimates["side_slip_downhill_azimuth"]
    expected = (0.75 / 30000 - 0.25 / 30000) * (595 + 4 * 90) * 1.3 * 9.81 * math.sin(0.1396)
    assert slip.low <= expected <= slip.high
    assert azimuth.identified and abs(azimuth.value) < math.radians(5.0)


def test_the_identified_profile_is_a_realism_profile_that_runs(bags, tmp_path):
    out = tmp_path / "identified"
    assert main(["identify", str(bags["field"][0].parent), "--out", str(out), "--no-plots"]) == 0
    profile = load_realism(out / "identified.yaml")
    assert set(profile["controller_node"]) == {"improved_actuation_delay", "improved_speed_lead"}
    assert profile["dynamics_node"]["steer_lag"] == pytest.approx(0.2, rel=0.15)
    assert main(["run", "--scenario", "curve", "--controller", "improved", "--realism", str(out / "identified.yaml"),
                 "--duration", "5", "--no-bag", "--no-plots", "--quiet", "--out", str(tmp_path / "run")]) == 0


STRAIGHT_PROGRAMME = """
speed: 1.5
steer_rate: 0.3
area: {ahead: 100, behind: 5, left: 10, right: 10}
segments:
  - {hold: 5.0}
  - {speed: 2.0, hold: 5.0}
  - {speed: 1.0, hold: 5.0}
"""


def test_a_bag_without_steering_steps_names_what_it_cannot_identify(tmp_path, capsys):
    """A straight run with speed steps: the steering never moves and the heading never changes."""
    programme = tmp_path / "straight.yaml"
    programme.write_text(STRAIGHT_PROGRAMME)
    run_scenario("straight", controller="excitation", program=str(programme), realism="rtk",
                 out_dir=tmp_path / "straight", plots=False)
    assert main(["identify", str(tmp_path / "straight"), "--out", str(tmp_path / "id"), "--no-plots"]) == 0
    printed = capsys.readouterr().out
    document = json.loads((tmp_path / "id" / "identify.json").read_text())["parameters"]
    for name in ("steer_dead_time", "steer_lag", "steer_backlash", "steer_rate_limit", "side_slip"):
        assert document[name]["identified"] is False and "value" not in document[name]
        assert document[name]["reason"]
    assert "steering hardly moved" in document["steer_lag"]["reason"]
    assert "headings spanned only" in document["side_slip"]["reason"]
    assert document["drive_lag"]["identified"] and document["drive_lag"]["value"] == pytest.approx(0.2, rel=0.15)
    assert "steer_lag" in printed and "not identified" in printed
    profile = (tmp_path / "id" / "identified.yaml").read_text()
    assert "steer_lag: not identified" in profile and "\n    steer_lag:" not in profile
    values = load_realism(tmp_path / "id" / "identified.yaml")  # still a valid profile
    assert "improved_actuation_delay" not in values["controller_node"]
    assert "improved_speed_lead" in values["controller_node"]


def test_a_play_without_reversals_is_not_identified(tmp_path):
    """The closed loop of a straight scenario steers one way only: no reversal shows the play."""
    run_scenario("straight", controller="improved", realism="rtk", duration=25.0, out_dir=tmp_path / "run", plots=False)
    result = identify_bag(tmp_path / "run", None, plots=False)
    backlash = result.estimates["steer_backlash"]
    assert not backlash.identified and "does not constrain it" in backlash.reason


def copy_bag_without(source: Path, target: Path, topic: str) -> None:
    with Reader(source) as reader, Writer(target, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        connections = {}
        for c in reader.connections:
            if c.topic != topic:
                connections[c.id] = writer.add_connection(c.topic, c.msgtype, typestore=typestore())
        for c, stamp, raw in reader.messages():
            if c.id in connections:
                writer.write(connections[c.id], stamp, raw)


def test_a_bag_without_joint_states_is_refused_naming_the_topic(bags, tmp_path, capsys):
    target = tmp_path / "no_joints"
    copy_bag_without(bags["field"][0], target, "/tractor/joint_states")
    assert main(["identify", str(target), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("tractor-sil: error:") and "\n" not in err
    assert "topic /tractor/joint_states is missing" in err and "steering angle" in err
    assert not (tmp_path / "out").exists()
    shutil.rmtree(target)


def test_a_drivers_own_joint_names_identify_as_the_contracts(bags, rewrite, drivers_joint_names, tmp_path):
    renamed = rewrite(bags["quick"][0], tmp_path / "renamed", transform=drivers_joint_names)
    original, named = signals_from_bag(bags["quick"][0]), signals_from_bag(renamed)
    assert len(named.steer_angle) == len(original.steer_angle) > 100
    np.testing.assert_array_equal(named.steer_angle, original.steer_angle)


WALL_CLOCK_NS = 1_797_366_430_000_000_000  # a recorder's wall clock, December 2026


def test_a_wall_clock_recording_of_a_simulated_graph_is_timed_by_the_command_log_or_clock(bags, rewrite, tmp_path):
    """``ros2 bag record`` of the graph on /clock writes its receive times (wall clock), while
    the joints and the odometry carry simulated stamps: the commands are timed by the command
    log's controller clock, or without it mapped onto /clock, and without either refused."""
    original = signals_from_bag(bags["field"][0])
    wall = rewrite(bags["field"][0], tmp_path / "wall", log_time=lambda topic, index, t: t + WALL_CLOCK_NS)
    logged = signals_from_bag(wall)
    np.testing.assert_array_equal(logged.cmd_t, original.cmd_t)
    np.testing.assert_array_equal(logged.steer_cmd, original.steer_cmd)
    np.testing.assert_array_equal(logged.drive_cmd, original.drive_cmd)
    clocked = signals_from_bag(rewrite(bags["field"][0], tmp_path / "clocked", log_time=lambda topic, index, t: t + WALL_CLOCK_NS,
                                       keep=lambda topic, index: topic != "/tractor/controller/command_log"))
    np.testing.assert_allclose(clocked.cmd_t, original.cmd_t, atol=1e-6)  # float64 of the wall clock: ~0.3 us
    np.testing.assert_array_equal(clocked.steer_cmd, original.steer_cmd)
    assert any("mapped onto /clock" in note for note in clocked.notes)
    unclocked = rewrite(bags["field"][0], tmp_path / "unclocked", log_time=lambda topic, index, t: t + WALL_CLOCK_NS,
                        keep=lambda topic, index: topic not in ("/tractor/controller/command_log", "/clock"))
    with pytest.raises(BagError, match="are on different clocks: record /tractor/controller/command_log"):
        signals_from_bag(unclocked)


def test_the_excitation_run_stays_in_its_area(tmp_path):
    """The programme's area bound in the closed loop: a field 25 m long stops the programme early."""
    programme = tmp_path / "short_field.yaml"
    text = (Path(__file__).resolve().parents[1] / "config" / "excitation" / "steering.yaml").read_text()
    programme.write_text(text.replace("area: {ahead: 80.0", "area: {ahead: 25.0"))
    outcome = run_scenario("straight", controller="excitation", program=str(programme), realism="field",
                           out_dir=tmp_path / "run", plots=False)
    assert outcome.failed_checks == []
    # The run, its summary and identify say so: the programme's later steps were not driven.
    assert outcome.metrics["excitation"]["ended"] == "area bound"
    assert 5.0 < outcome.metrics["excitation"]["programme_time_s"] < 30.0
    from tractor_sil.cli.run_commands import summary_table

    summary = summary_table(outcome.metrics)
    assert "excitation programme stopped at its area bound after" in summary and "reached goal" not in summary
    notes = identify_bag(tmp_path / "run" / "bag", None, plots=False).notes
    assert any("stopped at its area bound after" in note for note in notes), notes
    from tractor_sil.run.session import prepare_simulation

    simulation = prepare_simulation("straight", controller="excitation", program=str(programme), realism="field")
    result = simulation.run(None)
    trace = result.trace_builder.build()
    start = simulation.scenario.initial_pose
    forward = (trace.x - start.x) * math.cos(start.yaw) + (trace.y - start.y) * math.sin(start.yaw)
    assert simulation.controller.tracker.ended == "area"
    assert forward.max() <= 25.0
    assert abs(trace.speed[-1]) < 0.05  # at rest at the end


def synthetic_steering(rate_limit: float, seed: int = 0, noise: float = 0.0017, dead_time: float = 0.12,
                       lag: float = 0.08, pulse: float = 0.25, rate: float = 0.6):
    """Signals whose measured angle is the steering model's own answer (plus a sensor of
    ``noise`` [rad] read to 0.1 deg) to rate pulses of ``rate`` [rad/s] for ``pulse`` [s] both ways."""
    import numpy as np

    from tractor_sil.analyse.identify.models import Grid
    from tractor_sil.analyse.identify.signals import Servo, Signals
    from tractor_sil.analyse.identify.steering import steering_angle_model

    t = np.arange(0.0, 40.0, 0.02)
    cmd = rate * (np.where((t % 4.0 > 1.0) & (t % 4.0 < 1.0 + pulse), 1.0, 0.0)
                  - np.where((t % 4.0 > 3.0) & (t % 4.0 < 3.0 + pulse), 1.0, 0.0))
    servo = Servo(40.0, 400.0)
    grid = Grid(t, cmd, float(t[-1]))
    angle = steering_angle_model(grid, dead_time, lag, math.radians(0.4), 0.01, rate_limit, servo)[::2][: t.size]
    rng = np.random.default_rng(seed)
    measured = np.round((angle + rng.normal(0.0, noise, angle.size)) / 0.0017) * 0.0017
    zeros = np.zeros_like(t)
    return Signals(t, zeros + 1.5, cmd, t, measured, zeros + 1.5, t, zeros, zeros, 2.0, 1.0, servo, Servo(10.0, 25.0))


def test_a_rate_limit_below_what_was_asked_is_identified():
    from tractor_sil.analyse.identify.steering import fit_steering

    report = fit_steering(synthetic_steering(rate_limit=0.3))
    e = {estimate.name: estimate for estimate in report.estimates}
    assert e["steer_rate_limit"].identified and e["steer_rate_limit"].low <= 0.3 <= e["steer_rate_limit"].high
    assert e["steer_rate_limit"].value == pytest.approx(0.3, abs=0.02)
    assert e["steer_dead_time"].value == pytest.approx(0.12, abs=0.02) and e["steer_lag"].value == pytest.approx(0.08, rel=0.15)
    # The same tractor with a limit it never reaches: a lower bound, no number.
    free = {estimate.name: estimate for estimate in fit_steering(synthetic_steering(rate_limit=1.0)).estimates}
    assert not free["steer_rate_limit"].identified and "at least" in free["steer_rate_limit"].reason


def test_a_fast_actuators_rounded_peaks_are_no_rate_limit():
    """Short pulses through a fast actuator: the servo and the rate's window round the angle's
    fastest motion well below what was asked, with no limit reached. The shortfall is measured
    against the model's own fastest motion over the same window, so no limit is made up (a
    made-up limit pulled the dead time down and the lag up, outside their intervals)."""
    from tractor_sil.analyse.identify.steering import fit_steering

    for seed in (0, 1):
        signals = synthetic_steering(rate_limit=1.0, seed=seed, dead_time=0.03, lag=0.05, pulse=0.06, rate=0.9)
        e = {estimate.name: estimate for estimate in fit_steering(signals).estimates}
        assert not e["steer_rate_limit"].identified and "at least" in e["steer_rate_limit"].reason
        assert e["steer_dead_time"].value == pytest.approx(0.03, abs=0.005)
        assert e["steer_lag"].value == pytest.approx(0.05, rel=0.1)


@pytest.mark.parametrize("args, expected", [
    (["--controller", "excitation"], "excitation_program: the excitation controller needs a programme file"),
    (["--controller", "improved", "--program", "steering"], "--program: plays with --controller excitation only"),
    (["--program", "nope"], "unknown excitation programme 'nope'"),
    (["--program", "BAD"], "BAD.yaml: segments[1].steer_deg: steering angle 60.00 deg is beyond"),
])
def test_bad_excitation_options_are_one_line_and_exit_2(tmp_path, capsys, args, expected):
    bad = tmp_path / "BAD.yaml"
    bad.write_text("speed: 1.0\nsteer_rate: 0.3\narea: {ahead: 50, behind: 5, left: 10, right: 10}\n"
                   "segments:\n  - {hold: 1.0}\n  - {steer_deg: 60.0, hold: 1.0}\n")
    args = [str(bad) if a == "BAD" else a for a in args]
    assert main(["run", *args, "--out", str(tmp_path / "run"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert expected in err and "\n" not in err
    assert not (tmp_path / "run" / "bag").exists()


def test_an_excitation_bag_replays_with_the_programme_it_was_recorded_with(tmp_path, capsys):
    programme = tmp_path / "short.yaml"
    programme.write_text(STRAIGHT_PROGRAMME.replace("  - {hold: 5.0}", "  - {steer_deg: 4.0, hold: 2.0}"))
    assert main(["run", "--program", str(programme), "--realism", "rtk", "--out", str(tmp_path / "run"),
                 "--no-plots", "--quiet"]) == 0
    programme.write_text(STRAIGHT_PROGRAMME.replace("  - {hold: 5.0}", "  - {steer_deg: -4.0, hold: 2.0}"))
    assert main(["replay", str(tmp_path / "run")]) == 0
    assert "replay matches the recorded commands" in capsys.readouterr().out


def test_a_fit_the_optimiser_cannot_do_names_its_parameters_instead_of_crashing(monkeypatch):
    import tractor_sil.analyse.identify.result as identify  # identify_signals looks fit_drive up here

    def degenerate(signals):
        raise ValueError("Residuals are not finite in the initial point.")

    monkeypatch.setattr(identify, "fit_drive", degenerate)
    result = identify.identify_signals(synthetic_steering(rate_limit=1.0))
    drive = result.estimates["drive_lag"]
    assert not drive.identified and "the drive fit failed on this bag: Residuals are not finite" in drive.reason
    assert result.estimates["steer_lag"].identified


def synthetic_yaw(offset: float, seed: int | None = None):
    """Signals of the `slow` tractor's world (the field profile's 8 deg slope, 30 kN/rad tyres,
    +30 % mass, offset ``offset``) driving the steering programme's angles: the yaw rate is the
    plant's own slip model (docs/plant.md), at 50 Hz. With ``seed``: the field profile's yaw-rate
    noise and the 0.1 deg steering-angle sensor (noise and resolution)."""
    import numpy as np

    from tractor_dynamics.model import PlantParams, TerrainParams, TractorParams, planar_rates_of
    from tractor_sil.analyse.identify.signals import Signals

    plant = PlantParams(TractorParams(m_p=595.0 * 1.3, m_w=90.0 * 1.3), model="kinematic",
                        terrain=TerrainParams(0.1396, 0.0, 30000.0, 30000.0), steer_offset=offset)
    rates = planar_rates_of(plant)
    t = np.arange(0.0, 64.0, 0.02)
    # Steps of 3 and 6 deg both ways, a U-turn at 15 deg, +-4 deg toggles; 1.5 m/s with a step to 2.
    levels = [(4, 0), (6.5, 3), (9, 0), (11.5, -3), (14, 0), (16.5, 6), (19, 0), (21.5, -6), (24, 0), (41, 15),
              (42.5, 0), (44, 4), (45.6, -4), (47.2, 4), (48, -4), (50.4, 4), (51.2, -4), (52, 0), (64, 0)]
    phi = np.radians(np.select([t < end for end, _ in levels], [angle for _, angle in levels]))
    phi = np.convolve(phi, np.ones(15) / 15, mode="same")  # the actuator's finite rate
    v = np.where((t > 52.0) & (t < 58.0), 2.0, 1.5)
    v[t < 2.0] = 0.75 * t[t < 2.0]
    yaw, yaw_rate = np.zeros_like(t), np.zeros_like(t)
    for k in range(t.size):
        yaw_rate[k] = rates(yaw[k], phi[k], v[k])[2]
        if k + 1 < t.size:
            yaw[k + 1] = yaw[k] + yaw_rate[k] * 0.02
    measured = phi
    if seed is not None:
        rng = np.random.default_rng(seed)
        yaw_rate = yaw_rate + rng.normal(0.0, 0.003, t.size)
        measured = np.round((phi + rng.normal(0.0, 0.0017, t.size)) / 0.0017) * 0.0017
    # The steering commands are the angle's rate (where the steering stood still, the angle sensor's
    # error is measured).
    return Signals(t, v, np.gradient(phi, t), t, measured, v, t, yaw, yaw_rate, 2.0, 1.0, None, None)


def test_the_yaw_model_is_the_plants_slip_at_both_axles():
    """Noise-free, the steering offset comes back exactly: the slip is shared between the axles as
    the plant shares it (front 2.4 deg, rear 0.8 deg on this slope). A model with all the slip at
    one axle (or an interval spanning the front and the rear form) misses by 0.002 deg here, a
    third of the interval's sigma on a noisy bag: the bias the seeds showed."""
    from tractor_sil.analyse.identify.yaw import fit_yaw

    offset = math.radians(1.0)
    e = {estimate.name: estimate for estimate in fit_yaw(synthetic_yaw(offset)).estimates}
    assert e["steer_offset"].value == pytest.approx(offset, abs=math.radians(1e-4))
    # beta_F / (beta_F - beta_R) = (3/4 M / C_F) / (3/4 M / C_F - 1/4 M / C_R) = 1.5
    assert e["front_slip_share"].value == pytest.approx(1.5, abs=0.01)


def test_the_offset_over_noisy_seeds_is_unbiased_and_its_intervals_cover():
    """Twelve noise draws: the mean error over the sigmas within 3 / sqrt(12) of zero (the old
    model's bias, 0.3 sigma without noise and 0.7 on the bags, fails it with this one's spread),
    and the interval holds the true value at least 10 times in 12."""
    import numpy as np

    from tractor_sil.analyse.identify.estimates import CONFIDENCE_Z
    from tractor_sil.analyse.identify.yaw import fit_yaw

    offset, z, inside = math.radians(1.0), [], 0
    for seed in range(12):
        e = fit_yaw(synthetic_yaw(offset, seed)).estimates[0]
        sigma = (e.high - e.low) / (2.0 * CONFIDENCE_Z)
        z.append((e.value - offset) / sigma)
        inside += e.low <= offset <= e.high
    assert abs(float(np.mean(z))) < 3.0 / math.sqrt(12), z
    assert inside >= 10, z


def test_the_seed_study_summary_counts_errors_in_sigmas():
    from tractor_sil.analyse.identify.estimates import CONFIDENCE_Z
    from tractor_sil.study.bench.identification import seed_study_summary

    def row(value):  # an interval of sigma 0.01 about the value
        half = CONFIDENCE_Z * 0.01
        return {"case": "slow", "parameters": {"steer_offset": {"true": 1.0, "value": value,
                                                                "interval_95": [value - half, value + half]}}}

    summary = seed_study_summary([row(1.01), row(1.03), row(0.99)])["slow"]["steer_offset"]
    assert summary["n"] == 3 and summary["mean_z"] == pytest.approx(1.0)
    assert summary["sd_z"] == pytest.approx(2.0) and summary["mean_z_se"] == pytest.approx(2.0 / math.sqrt(3))
    assert summary["inside"] == 2  # 3 sigma out once


def test_the_coverage_pools_the_noisy_intervals_and_counts_the_seeds_that_hold_all():
    """An interval at the optimiser's resolution (a noise-free signal's fit) is left out of the
    pooled share, but a seed holds all only if it too holds the true value."""
    from tractor_sil.analyse.identify.estimates import CONFIDENCE_Z, RESOLUTION, USEFUL_HALF_WIDTH
    from tractor_sil.study.bench.identification import interval_coverage

    def row(seed, offset, lag):
        half = CONFIDENCE_Z * 0.01
        floor = RESOLUTION * USEFUL_HALF_WIDTH["drive_lag"]
        return {"seed": seed, "case": "slow", "parameters": {
            "steer_offset": {"true": 1.0, "value": offset, "interval_95": [offset - half, offset + half]},
            "drive_lag": {"true": 0.3, "value": lag, "interval_95": [lag - floor, lag + floor]}}}

    coverage = interval_coverage([row(1, 1.01, 0.3), row(2, 1.03, 0.3), row(3, 0.99, 0.3 + 1e-3)])
    assert coverage["intervals"] == 3 and coverage["inside"] == 2  # the drive lag's three are not counted
    assert coverage["share"] == pytest.approx(2 / 3)
    assert coverage["seeds"] == 3 and coverage["seeds_all_inside"] == 1  # seed 2's offset, seed 3's drive lag


def test_the_bench_targets_the_pooled_coverage_and_prints_it_per_parameter():
    from tractor_sil.study.bench.identification import (
        TARGET_IDENTIFY_COVERAGE,
        identify_markdown,
        identify_targets,
        seed_study_summary,
    )

    def section(share):
        rows = [{"seed": 1, "case": "field", "parameters": {"steer_lag": {"true": 0.2, "value": 0.201,
                                                                          "interval_95": [0.199, 0.203]}}}]
        coverage = {"seeds": 16, "intervals": 256, "inside": round(256 * share), "share": share, "noisy_per_seed": 16.0,
                    "seeds_all_inside": 7, "summary": seed_study_summary(rows)}
        return {"recovery": [], "closed_loop": [], "coverage": coverage}

    [met] = identify_targets(section(0.95))
    [missed] = identify_targets(section(TARGET_IDENTIFY_COVERAGE - 0.01))
    assert met.met and not missed.met and "seeds 1-16" in met.name
    few = section(0.5)
    few["coverage"]["intervals"] = 8  # a quick bench's two seeds: printed, no target
    assert identify_targets(few) == []
    text = "\n".join(identify_markdown(section(0.95)))
    assert "| field | steer_lag | +0.98 |" in text and "1/1 |" in text
    assert "every interval held on 7 of 16 seeds" in text


def test_the_angle_sensors_error_is_measured_from_the_bag():
    """From the angle's second differences where the steering stood still: the noise and the
    rounding of a 0.1 deg sensor with 0.1 deg of noise, sqrt(0.1^2 + 0.1^2 / 12) = 0.104 deg; the
    same sensor without noise (its rounding of a still angle is constant) adds none."""
    from tractor_sil.analyse.identify.yaw import angle_error_variance

    measured = math.sqrt(angle_error_variance(synthetic_steering(rate_limit=1.0)))
    assert measured == pytest.approx(0.0017 * math.sqrt(1.0 + 1.0 / 12.0), rel=0.05)
    assert angle_error_variance(synthetic_steering(rate_limit=1.0, noise=0.0)) < (0.0017 * 0.01) ** 2


def test_the_corrected_score_removes_the_angle_noises_bias_on_the_offset(monkeypatch):
    """Errors in variables: the measured angle is the yaw fit's regressor, and its noise biases
    least squares. With 0.5 deg of white noise (25 times the field sensor's variance: the bias,
    which grows with the variance, then stands out of six draws' spread, which grows with its
    root) and the true yaw rate, least squares puts the offset 0.13 deg high; corrected with
    the noise's variance measured in the signals, the mean error over the draws is within 3
    standard errors of zero and under a tenth of the naive bias."""
    from dataclasses import replace

    import tractor_sil.analyse.identify.yaw as identify  # fit_yaw and angle_error_variance

    offset, clean = math.radians(1.0), synthetic_yaw(math.radians(1.0))
    rng = np.random.default_rng(7)
    corrected, naive = [], []
    for _ in range(6):
        signals = replace(clean, steer_angle=clean.steer_angle + rng.normal(0.0, math.radians(0.5), clean.steer_angle.size))
        corrected.append(identify.fit_yaw(signals).estimates[0].value - offset)
        with monkeypatch.context() as patched:  # no correction: least squares on the noisy angle
            patched.setattr(identify, "angle_error_variance", lambda signals: 0.0)
            naive.append(identify.fit_yaw(signals).estimates[0].value - offset)
    se = float(np.std(naive, ddof=1)) / math.sqrt(len(naive))
    assert float(np.mean(naive)) > 5.0 * se > 0.0, naive
    assert abs(float(np.mean(corrected))) < 3.0 * float(np.std(corrected, ddof=1)) / math.sqrt(len(corrected)), corrected
    assert abs(float(np.mean(corrected))) < 0.1 * float(np.mean(naive))


def test_the_corrected_score_is_the_classical_correction_of_a_straight_line():
    """y = a + b x observed through w = x + u: least squares on w shrinks b by var(x) / (var(x) +
    var(u)); the corrected score, given var(u), gives back a and b to the spread of the noise."""
    from tractor_sil.analyse.identify.fitting import corrected_score

    rng = np.random.default_rng(3)
    x = rng.uniform(-1.0, 1.0, 20000)
    w = x + rng.normal(0.0, 0.3, x.size)
    y = 0.5 + 2.0 * x + rng.normal(0.0, 0.05, x.size)
    design = np.column_stack([np.ones_like(w), w])
    naive = np.linalg.lstsq(design, y, rcond=None)[0]
    assert naive[1] == pytest.approx(2.0 / (1.0 + 0.09 / (1.0 / 3.0)), rel=0.02)  # attenuated

    def line(p, regressor):
        return p[0] + p[1] * regressor

    fixed, _, _ = corrected_score(line, naive, w, y, np.full(w.size, 0.09), np.array([1e-4, 1e-4]))
    assert fixed[0] == pytest.approx(0.5, abs=0.01) and fixed[1] == pytest.approx(2.0, abs=0.03)


def test_the_sandwich_covariance_follows_heteroscedastic_residuals():
    """A straight line with noise ten times as large at its ends (where the slope's information
    is) as in its middle: over 4000 draws the sandwich's variance of the slope is on average
    within 5 % of the slopes' own variance; the homoscedastic s^2 (J^T J)^-1 is half of it."""
    from tractor_sil.analyse.identify.fitting import sandwich_covariance

    rng = np.random.default_rng(5)
    x = np.linspace(-1.0, 1.0, 400)
    jac = np.column_stack([np.ones_like(x), x])
    slopes, sandwich, homoscedastic = [], [], []
    for _ in range(4000):
        y = x + rng.normal(0.0, 0.1 + 0.9 * x**2)
        fit = np.linalg.lstsq(jac, y, rcond=None)[0]
        residual = y - jac @ fit
        slopes.append(fit[1])
        sandwich.append(sandwich_covariance(jac, jac * residual[:, None])[1, 1])
        homoscedastic.append(float(residual @ residual) / (x.size - 2) * np.linalg.inv(jac.T @ jac)[1, 1])
    spread = float(np.var(slopes))
    assert float(np.mean(sandwich)) == pytest.approx(spread, rel=0.05)
    assert float(np.mean(homoscedastic)) < 0.6 * spread


def test_a_small_identified_value_is_written_as_a_yaml_number():
    """PyYAML reads ``9e-05`` (no dot) as a string: the profile writes such values in full."""
    import yaml

    from tractor_sil.analyse.identify.report import _yaml_number

    for value in (9e-05, -9e-05, 1e-7, 0.1, 2.0):
        assert yaml.safe_load(_yaml_number(value)) == pytest.approx(value, abs=1e-12)


def test_an_interpolated_angle_keeps_less_of_the_sensors_noise():
    """Halfway between two samples the interpolated angle averages two errors: half the variance."""
    from tractor_sil.analyse.identify.yaw import interpolation_variance_share

    share = interpolation_variance_share(np.array([0.0, 0.02, 0.04]), np.array([0.0, 0.01, 0.015, 0.04]))
    np.testing.assert_allclose(share, [1.0, 0.5, 0.625, 1.0])


def test_a_parameter_fitted_to_its_bound_zero_keeps_an_exact_jacobian():
    """A straight line whose slope is bounded at 0 and fitted there (as the play of a tractor
    without any): scipy's relative difference step would be ~1e-15 of nothing, rounding noise;
    the step's floor (a share of the parameter's scale) gives the line's exact Jacobian, so the
    sigmas are those of the linear fit's covariance."""
    import numpy as np

    from tractor_sil.analyse.identify.fitting import _least_squares, correlation_inflation

    t = np.linspace(0.0, 1.0, 400)
    y = 1.0 - 0.2 * t + np.random.default_rng(0).normal(0.0, 0.01, t.size)
    fit = _least_squares(lambda x: x[0] + x[1] * t - y, (0.5, 0.1), ((-5.0, 0.0), (5.0, 5.0)), (1.0, 0.1),
                         diff_step=(1e-3, 1e-3))
    assert fit.x[1] == pytest.approx(0.0, abs=1e-9)
    jac = np.stack([np.ones_like(t), t], axis=1)
    residuals = fit.x[0] + fit.x[1] * t - y
    expected = np.sqrt(np.diag(np.linalg.inv(jac.T @ jac)) * float(residuals @ residuals) / (t.size - 2)
                       * correlation_inflation(residuals))
    assert fit.sigma == pytest.approx(expected, rel=1e-3)


def test_the_steering_limit_cuts_the_servos_overshoot_as_the_plants_cylinder_does():
    """A step of the rate command to the limit: the servo overshoots it, and the cylinder (after
    the servo) cuts the overshoot, so the wheels turn less than the command asked."""
    from tractor_sil.analyse.identify.models import Grid, servo_response
    from tractor_sil.analyse.identify.signals import Servo
    from tractor_sil.analyse.identify.steering import steering_angle_model

    t = np.arange(0.0, 3.0, 0.02)
    command = np.where((t > 0.5) & (t < 1.5), 1.0, 0.0)
    asked = float(np.sum(command[:-1] * np.diff(t)))  # [rad]
    grid = Grid(t, command, 3.0)
    servo = Servo(40.0, 400.0)
    angle = steering_angle_model(grid, 0.0, 0.0, 0.0, 0.0, 1.0, servo)
    wheels = servo_response(grid.delayed(0.0), servo, grid.h)
    assert wheels.max() > 1.1  # the overshoot
    assert angle[-1] == pytest.approx(float(np.sum(np.clip(wheels, -1.0, 1.0)[:-1])) * grid.h, abs=1e-9)
    assert angle[-1] < asked - 0.01
    unlimited = steering_angle_model(grid, 0.0, 0.0, 0.0, 0.0, 2.0, servo)
    assert unlimited[-1] == pytest.approx(asked, abs=1e-6)


def test_the_profile_bounds_a_parameter_from_above_with_the_others_refitted():
    from tractor_sil.analyse.identify.fitting import profile_upper_end

    n = 100
    u, v = np.ones(n), np.linspace(-1.0, 1.0, n)
    noise = np.random.default_rng(0).normal(0.0, 0.1, n)
    noise -= noise.mean()  # the sum of squares then rises by n theta^2 alone

    def alone(x):
        return x[0] * u + noise

    assert profile_upper_end(alone, np.array([0.0]), 0, np.zeros((n, 0)), 10.0, 4.0) == pytest.approx(0.2, rel=1e-6)
    # With a second parameter whose regressor overlaps the first's, only the part of u outside v counts.
    mixed = u + 0.5 * v

    def both(x):
        return x[0] * mixed + x[1] * v + noise - noise @ v / (v @ v) * v

    outside = mixed - (mixed @ v) / (v @ v) * v
    expected = math.sqrt(4.0 / float(outside @ outside))
    assert profile_upper_end(both, np.array([0.0, 0.0]), 0, v[:, None], 10.0, 4.0) == pytest.approx(expected, rel=1e-6)
    assert profile_upper_end(alone, np.array([0.0]), 0, np.zeros((n, 0)), 0.1, 4.0) == math.inf  # not by the bound


def test_a_lag_below_the_grids_step_gets_a_one_sided_interval_and_the_controller_numbers():
    """No drive lag: the model is nearly flat near zero (a lag far below the 10 ms step behaves
    as none), so its slope gives a sigma of seconds; the interval is one-sided, from the fit's
    profile, and the dead time's is the one with the lag at its bound."""
    from tractor_sil.analyse.identify.drive import fit_drive, speed_model
    from tractor_sil.analyse.identify.models import Grid
    from tractor_sil.analyse.identify.signals import Servo, Signals

    t = np.arange(0.0, 30.0, 0.02)
    command = np.select([t < 2.0, t < 10.0, t < 18.0], [0.0, 1.0, 1.6], 0.6)
    servo, zeros = Servo(10.0, 25.0), np.zeros_like(t)
    grid = Grid(t, command, float(t[-1]))
    inside = {"dead time": 0, "lag": 0}
    one_sided = 0
    for seed in range(4):
        speed = speed_model(grid, 0.05, 0.0, servo)[: t.size * 2 : 2] + np.random.default_rng(seed).normal(0.0, 0.003, t.size)
        signals = Signals(t, command, zeros, t, zeros, speed, t, zeros, zeros, 2.0, 1.0, Servo(40.0, 400.0), servo)
        dead_time, lag = fit_drive(signals).estimates
        assert lag.identified and 0.0 < lag.high < 0.01, lag
        assert dead_time.identified and dead_time.high - dead_time.low < 0.01, dead_time
        inside["dead time"] += dead_time.low <= 0.05 <= dead_time.high
        inside["lag"] += lag.low == 0.0
        if "one-sided" in lag.reason:  # else the fit landed off the flat part (a lag of a few ms)
            one_sided += 1
            assert lag.low == 0.0 and lag.value < 0.005
    assert one_sided >= 1 and min(inside.values()) >= 3, inside


def test_a_model_that_does_not_explain_the_bag_says_so():
    from tractor_sil.analyse.identify.result import GOOD_NRMSE, identify_signals

    clean = identify_signals(synthetic_steering(rate_limit=1.0))
    assert clean.fits[0].nrmse_held_out < GOOD_NRMSE and not any("does not explain" in n for n in clean.notes)
    noisy = identify_signals(synthetic_steering(rate_limit=1.0, noise=0.01))  # 0.6 deg of noise: no good bag
    assert noisy.fits[0].nrmse_held_out > GOOD_NRMSE
    assert any(note.startswith("the steering model leaves NRMSE") for note in noisy.notes), noisy.notes


def test_a_flat_parameter_lets_its_partner_range_over_its_one_sided_interval(tmp_path):
    """The drive programme's one steering step leaves the steering dead time flat at its bound 0
    and bounded only loosely (below about 0.16 s): the lag, which trades with it, must not get
    the narrow interval of a dead time held at 0 (0.227-0.256 s, missing the true 0.2 s)."""
    run_scenario("straight", controller="excitation", program="drive", realism="field", out_dir=tmp_path / "run",
                 plots=False)
    estimates = identify_bag(tmp_path / "run" / "bag", None, plots=False).estimates
    assert not estimates["steer_dead_time"].identified and "below" in estimates["steer_dead_time"].reason
    lag = estimates["steer_lag"]
    assert not lag.identified or lag.low <= 0.2 <= lag.high, lag


def test_a_programme_cut_by_the_runs_end_is_noted_by_identify(bags, tmp_path):
    run_scenario("straight", controller="excitation", program="steering", realism="field", duration=20.0,
                 out_dir=tmp_path / "run", plots=False)
    notes = identify_bag(tmp_path / "run" / "bag", None, plots=False).notes
    assert any("was still playing when the bag ends" in note for note in notes), notes
    whole = identify_bag(bags["field"][0], None, plots=False).notes
    assert not any("still playing" in note or "area bound" in note for note in whole), whole


def test_an_excitation_run_follows_no_scenario_so_it_warns_of_no_corners(tmp_path, capsys):
    assert main(["run", "--program", "steering", "--duration", "2", "--no-bag", "--no-plots",
                 "--out", str(tmp_path / "run")]) == 0
    captured = capsys.readouterr()
    assert "blend too sharp" not in captured.err
    assert json.loads((tmp_path / "run" / "metrics.json").read_text())["scenario"] == "straight"
