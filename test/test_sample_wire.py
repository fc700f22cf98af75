"""The sample wire: an unrecorded run hands the nodes' samples from node to node without
building messages. Each value must be what a subscriber decodes from the message, and a whole
run on it must give the commands and metrics of the run on messages: on every scenario,
controller and realism profile, and with faults."""

import json
import math
import random

import numpy as np
import pytest

from tractor_common.driver_commands import AckermannCommand, TwistCommand  # noqa: E402
from tractor_common.samples import JointSample, OdometrySample, PathSample, ReferenceSample, StatusReport
from tractor_common.wire import AS_RECEIVED, DECODE, ENCODE
from tractor_dynamics import dynamics_io
from tractor_fuzzy_pid.controller_logic import CONTROLLERS
from tractor_sil.analyse.metrics import compute_metrics
from tractor_sil.config.files import config_dir, list_scenarios
from tractor_sil.record.bag import typestore
from tractor_sil.run.faults import FaultPlan
from tractor_sil.run.runner import Bus
from tractor_sil.run.session import prepare_simulation

TYPES = typestore().types
PROFILES = sorted(p.stem for p in (config_dir() / "realism").glob("*.yaml"))
SCENARIOS = [s.name for s in list_scenarios()]
DURATION = 130.0  # [s] every scenario's start, its first corner and (curve) its goal


def awkward_angles(rng):
    """Yaws a subscriber gets back rounded or wrapped: near +-pi, past it, signed zeros."""
    return [0.0, -0.0, math.pi, -math.pi, math.nextafter(math.pi, 0.0), 3.5, -3.5, 7.0, 1e-17, -40.0] + [
        rng.uniform(-10.0, 10.0) for _ in range(300)
    ]


def same(a, b):
    """Equal, including the sign of zeros and NaN in the same places (bit for bit)."""
    if isinstance(a, float) and isinstance(b, float):
        return (math.isnan(a) and math.isnan(b)) or (a == b and math.copysign(1.0, a) == math.copysign(1.0, b))
    if isinstance(a, tuple) and isinstance(b, tuple):
        return type(a) is type(b) and len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    if isinstance(a, StatusReport) and isinstance(b, StatusReport):
        return (a.stamp_ns, a.level, a.message) == (b.stamp_ns, b.level, b.message) and list(a.values) == list(b.values) \
            and all(same(a.values[k], b.values[k]) and type(a.values[k]) is type(b.values[k]) for k in a.values)
    return type(a) is type(b) and a == b


def samples_of(key, rng):
    angles = awkward_angles(rng)
    if key in ("odom", "ground_truth"):
        return [OdometrySample(rng.randrange(0, 10**12), rng.uniform(-200, 200), rng.uniform(-200, 200), yaw,
                               rng.uniform(-3, 3), rng.uniform(-1, 1), rng.choice([0.0, 1e-4]), rng.choice([0.0, 2e-5]))
                for yaw in angles]
    if key == "joint_states":
        return [JointSample(rng.randrange(0, 10**12), a / 20.0, rng.uniform(-1, 1), -0.0 if k % 7 == 0 else rng.uniform(0, 6))
                for k, a in enumerate(angles)]
    if key in ("reference", "reference_twist"):
        return [ReferenceSample(rng.randrange(0, 10**12), rng.uniform(-200, 200), rng.uniform(-200, 200), yaw,
                                rng.choice([0.0, 1e-12, rng.uniform(0, 2)]), rng.uniform(-0.5, 0.5)) for yaw in angles]
    if key in ("cmd_drive", "cmd_steer"):
        return [rng.uniform(-3, 3) for _ in range(100)] + [0.0, -0.0, 1e300, -5e-324]
    if key == "status":
        return [StatusReport(rng.randrange(0, 10**12), rng.choice(["ok", "warn", "error"]), "tracking the reference",
                             {"controller": "paper", "mode": "tracking", "distance_error": rng.uniform(0, 3), "nan": math.nan,
                              "big": 1e22, "negative_zero": -0.0, "count": rng.randrange(0, 100), "flag": bool(k % 2),
                              "digits": "12", "decimal": "0.5", "word": "nan", "degraded": int(k % 3 == 0)})
                for k in range(50)]
    if key == "cmd_ackermann":  # float32 fields on the wire
        return [AckermannCommand(rng.randrange(0, 10**12), rng.uniform(-3, 3), a / 20.0, rng.uniform(0, 1)) for a in angles]
    if key == "cmd_twist":
        return [TwistCommand(rng.randrange(0, 10**12), rng.uniform(-3, 3), rng.uniform(-1, 1)) for _ in range(100)] + [
            TwistCommand(0, -0.0, 0.0)]
    if key == "planned_path":
        rows = np.array([[rng.uniform(-500, 500), rng.uniform(-500, 500), yaw] for yaw in angles] + [[-0.0, 0.0, -0.0]])
        return [PathSample(rng.randrange(0, 10**12), rows), PathSample(0, np.zeros((0, 3)))]
    raise AssertionError(f"no samples for {key}")


@pytest.mark.parametrize("key", sorted(AS_RECEIVED))
def test_as_received_is_the_decoded_message(key):
    rng = random.Random(key)
    for sample in samples_of(key, rng):
        expected = DECODE[key](ENCODE[key](sample, TYPES))
        got = AS_RECEIVED[key](sample)
        assert same(got, expected), (key, sample, got, expected)


def test_every_topic_a_subscriber_reads_can_travel_on_either_wire():
    # A hot topic has AS_RECEIVED; any other decoded topic is carried as decode(encode(sample)).
    assert set(AS_RECEIVED) <= set(DECODE)
    assert {"odom", "joint_states", "reference", "reference_twist", "cmd_drive", "cmd_steer"} <= set(AS_RECEIVED)


def test_a_recorded_run_cannot_use_the_sample_wire(tmp_path):
    from tractor_sil.analyse.metrics import TraceBuilder
    from tractor_sil.record.bag import BagRecorder

    with pytest.raises(ValueError, match="recorded run needs the messages wire"):
        Bus(BagRecorder(tmp_path / "bag", typestore()), TraceBuilder(), wire="samples")
    with pytest.raises(ValueError, match="expected one of messages, samples"):
        Bus(None, TraceBuilder(), wire="pigeons")


def run_on(wire, scenario, monkeypatch, duration=DURATION, **options):
    """One unrecorded run on ``wire``: every command the dynamics got (time, topic, value), the
    trace and the metrics."""
    simulation = prepare_simulation(scenario, **options)
    commands = []
    # Every interface's table: a profile with an angle servo runs under ackermann.
    for table in dynamics_io.ACCEPT_BY_INTERFACE.values():
        for key, accept in list(table.items()):
            def recording(logic, value, now_ns, key=key, accept=accept):
                commands.append((now_ns, key, value))
                return accept(logic, value, now_ns)
            monkeypatch.setitem(table, key, recording)
    result = simulation.run(None, duration, wire=wire)
    monkeypatch.undo()
    trace = result.trace_builder.build()
    metrics = compute_metrics(trace, goal=simulation.scenario.waypoints[-1])
    metrics["latency"] = result.trace_builder.command_latency_ms()
    metrics["controller"] = (simulation.controller.stale_events, simulation.controller.rejected.total)
    metrics["dynamics"] = (simulation.dynamics.watchdog_trips, simulation.dynamics.rejected, simulation.dynamics.state)
    return commands, trace, metrics, result


def assert_same_run(messages, samples):
    commands_m, trace_m, metrics_m, result_m = messages
    commands_s, trace_s, metrics_s, result_s = samples
    assert len(commands_m) > 1000
    assert commands_s == commands_m  # every command, at the same instant, to the last bit
    assert json.dumps(metrics_s, sort_keys=True) == json.dumps(metrics_m, sort_keys=True)
    for name in ("t", "x", "y", "yaw", "speed", "ref_t", "ref_x", "ref_y", "path", "steer_angle_t", "steer_angle",
                 "steer_rate", "steer_cmd", "status_t"):
        assert np.array_equal(getattr(trace_s, name), getattr(trace_m, name), equal_nan=True), name
    assert trace_s.status.keys() == trace_m.status.keys() and trace_s.status
    for key in trace_m.status:
        assert np.array_equal(trace_s.status[key], trace_m.status[key], equal_nan=True), key
    assert result_s.counts == result_m.counts and result_s.dropped == result_m.dropped


@pytest.mark.parametrize("profile", PROFILES)
@pytest.mark.parametrize("controller", CONTROLLERS)
def test_the_sample_wire_gives_the_runs_of_the_message_wire(controller, profile, monkeypatch):
    for scenario in SCENARIOS:
        options = dict(controller=controller, realism=profile, seed=3, feasible_blends=scenario == "n_shape")
        messages = run_on("messages", scenario, monkeypatch, **options)
        samples = run_on("samples", scenario, monkeypatch, **options)
        assert_same_run(messages, samples)


def test_the_sample_wire_with_faults_and_the_kinematic_model(monkeypatch):
    faults = FaultPlan(drop={"odom": 0.05, "cmd_steer": 0.02}, delay={"reference": 0.03}, freeze_start=40.0,
                       freeze_duration=1.0, odom_position_noise=0.01, odom_yaw_noise=0.002, seed=9)
    for model in ("dynamic", "kinematic"):
        options = dict(controller="improved", model=model, faults=faults, realism="field", seed=4)
        messages = run_on("messages", "curve", monkeypatch, duration=70.0, **options)
        samples = run_on("samples", "curve", monkeypatch, duration=70.0, **options)
        assert messages[3].dropped > 50 and messages[2]["controller"][0] >= 1  # the faults did strike
        assert_same_run(messages, samples)


def test_unrecorded_runs_use_the_sample_wire_and_leave_out_what_nobody_reads():
    result = prepare_simulation("curve").run(None, 5.0, status_trace=False)
    on_messages = prepare_simulation("curve").run(None, 5.0, wire="messages")
    assert result.trace_builder.build().status_t.size == 0  # the status was not produced...
    assert result.counts == on_messages.counts  # ... but counted, as on messages (t = 0 .. 5 s at 10 Hz)
    assert result.counts["/tractor/controller/status"] == 51
    assert "/tf" not in result.counts and "/tractor/controller/command_log" not in result.counts


def test_a_run_reports_its_loop_apart_from_what_comes_before_it():
    result = prepare_simulation("straight").run(None, 2.0)
    assert 0.0 < result.loop_wall_time_s <= result.wall_time_s
    assert result.loop_realtime_factor >= result.realtime_factor


@pytest.mark.parametrize("record", [False, True])
def test_the_loop_leaves_nothing_for_the_paused_garbage_collector(tmp_path, record):
    """The runner pauses Python's cyclic collector during its loop (runner._collector_paused):
    safe only while the loop makes no reference cycles. A run of 40 s leaves no more cyclic
    garbage than one of 1 s (what a run sets up, the same for both), on either wire."""
    import gc

    def cyclic_garbage(duration, name):
        simulation = prepare_simulation("n_shape", controller="improved")
        gc.collect()
        gc.disable()
        try:
            result = simulation.run(tmp_path / name if record else None, duration)
            found = gc.collect()
        finally:
            gc.enable()
        assert result.sim_time_s == pytest.approx(duration)
        return found

    cyclic_garbage(1.0, "warm-up")  # first-time imports and caches
    assert cyclic_garbage(40.0, "long") == cyclic_garbage(1.0, "short")
    assert gc.isenabled()
