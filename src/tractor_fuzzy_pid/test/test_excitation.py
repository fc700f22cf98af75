"""The excitation programme: compiled from its file within the tractor's limits, refused with
one line naming the file and key, played by the controller with its area bound."""

import math
from pathlib import Path

import pytest

from tractor_common.errors import ConfigError
from tractor_fuzzy_pid.excitation import ExcitationTracker, compile_programme, load_programme
from tractor_fuzzy_pid.tracking import Reference, VehicleState

CONFIG = Path(__file__).resolve().parents[3] / "config" / "excitation"
LIMITS = dict(max_steer_angle=math.radians(35.0), max_steer_rate=1.0)


def programme(segments, **top):
    document = {"speed": 1.5, "steer_rate": 0.3, "area": {"ahead": 100, "behind": 5, "left": 20, "right": 20},
                "segments": segments, **top}
    return compile_programme(document, "test.yaml", **LIMITS)


@pytest.mark.parametrize("name", ["steering", "drive"])
def test_the_shipped_programmes_compile_within_the_limits(name):
    p = load_programme(CONFIG / f"{name}.yaml", **LIMITS)
    assert all(abs(rate) <= 1.0 + 1e-12 for rate in p.rates)
    assert max(abs(a) for a in p.planned_angles()) <= 0.8 * math.radians(35.0) + 1e-12
    assert max(p.speeds) <= 3.0 and p.speeds[-1] < 0.05  # and it ends at rest
    assert abs(p.planned_angles()[-1]) < 1e-9  # the wheels come back straight
    if name == "steering":
        assert 55.0 <= p.duration <= 70.0
        rates = [r for r in p.rates if r]
        assert any(r > 0 for r in rates) and any(r < 0 for r in rates)  # both directions


def test_a_step_ramps_at_the_step_rate_and_holds():
    p = programme([{"steer_deg": 6.0, "hold": 2.0}, {"steer_deg": -3.0, "steer_rate": 1.0, "hold": 1.0}])
    ramp_up = math.radians(6.0) / 0.3
    start = 1.5 / 1.0  # from rest to 1.5 m/s at 1 m/s^2 first
    assert p.command(start + 0.5 * ramp_up)[:2] == pytest.approx((1.5, 0.3))
    assert p.command(start + ramp_up + 1.0)[:2] == pytest.approx((1.5, 0.0))
    assert p.command(start + ramp_up + 2.0 + 0.05)[:2] == pytest.approx((1.5, -1.0))
    assert p.planned_angles()[-1] == pytest.approx(math.radians(-3.0))
    assert p.command(p.duration + 0.1) == (0.0, 0.0, -1)


def test_speed_changes_are_ramps_at_accel():
    p = programme([{"hold": 1.0}, {"speed": 2.5, "hold": 1.0}], accel=0.5)
    steps = [b - a for a, b in zip(p.speeds, p.speeds[1:])]
    assert max(abs(s) for s in steps) <= 0.5 * 0.02 + 1e-9
    assert max(p.speeds) == pytest.approx(2.5)


@pytest.mark.parametrize("change, expected", [
    ({"speed": 5.0}, "test.yaml: speed: expected a number <= 3"),
    ({"steer_rate": 2.0}, "test.yaml: steer_rate: expected a number <= 1"),
    ({"area": {"ahead": 10}}, "test.yaml: area: missing key 'behind'"),
    ({"segments": []}, "test.yaml: segments: expected a non-empty list"),
    ({"segments": [{"steer_deg": 40.0, "hold": 1.0}]}, "test.yaml: segments[0].steer_deg: steering angle 40.00 deg"),
    ({"segments": [{"hold": -1.0}]}, "test.yaml: segments[0].hold: expected a number > 0"),
    ({"segments": [{"hold": 1.0, "steer": 3}]}, "test.yaml: segments[0]: unknown key 'steer'"),
    ({"segments": [{"prbs": {"amplitude_deg": 5.0, "bit": 0.1, "bits": 4}}]}, "segments[0].prbs.bit: 0.1 s is shorter"),
    ({"segments": [{"chirp": {"amplitude_deg": 2.0, "f0": 0.1, "f1": "x", "duration": 5}}]}, "segments[0].chirp.f1: expected a number"),
    ({"segments": [{"steer_deg": 5.0, "steer_rate": 3.0, "hold": 1.0}]}, "segments[0].steer_rate: expected a number <= 1"),
    ({"bogus": 1}, "test.yaml: unknown key 'bogus'"),
])
def test_a_bad_programme_is_one_line_naming_file_and_key(change, expected):
    document = {"speed": 1.5, "steer_rate": 0.3, "area": {"ahead": 100, "behind": 5, "left": 20, "right": 20},
                "segments": [{"hold": 1.0}]}
    document.update(change)
    with pytest.raises(ConfigError) as info:
        compile_programme(document, "test.yaml", **LIMITS)
    assert expected in str(info.value) and "\n" not in str(info.value)


@pytest.mark.parametrize("segment", [{"hold": 1.0, "steer": 3}, {"prsb": {"amplitude_deg": 4.0}},
                                     {"prbs": {"amplitude_deg": 4.0, "bit": 0.8, "bits": 9}, "hold": 1.0}])
def test_an_unknown_segment_key_lists_every_key_a_segment_accepts(segment):
    with pytest.raises(ConfigError) as info:
        programme([segment])
    message = str(info.value)
    listed = message.partition("(expected ")[2]
    for key in ("hold", "steer_deg", "steer_rate", "speed", "prbs", "chirp"):
        assert key in listed, message
    assert ("did you mean 'prbs'?" in message) == ("prsb" in segment) and "did you mean 'hold'" not in message
    # and each kind listed is one the loader takes
    programme([{"hold": 1.0, "steer_deg": 2.0, "steer_rate": 0.5, "speed": 1.0},
               {"prbs": {"amplitude_deg": 2.0, "bit": 0.8, "bits": 4}},
               {"chirp": {"amplitude_deg": 2.0, "f0": 0.1, "f1": 0.5, "duration": 5}}])


def test_a_missing_programme_file_is_named(tmp_path):
    with pytest.raises(ConfigError, match="needs a programme file"):
        load_programme("", **LIMITS)
    with pytest.raises(ConfigError, match="nope.yaml: cannot read excitation programme"):
        load_programme(tmp_path / "nope.yaml", **LIMITS)


def drive(tracker, seconds, yaw=0.0, dt=0.02):
    """Integrate eq. 1 on the tracker's commands (an ideal tractor); returns the poses and commands."""
    x = y = phi = 0.0
    speed = 0.0
    out = []
    for k in range(int(seconds / dt)):
        o = tracker.step(VehicleState(x, y, yaw, speed, phi, k * dt), Reference(0.0, 0.0, 0.0), dt)
        speed, phi = o.drive, phi + o.steer * dt
        x += speed * math.cos(yaw) * dt
        y += speed * math.sin(yaw) * dt
        yaw += speed * math.tan(phi) / 2.0 * dt
        out.append((x, y, o))
    return out


def test_the_programme_stops_before_it_leaves_its_area():
    # 30 s straight at 2 m/s would drive 60 m; the area ends 20 m ahead of the start.
    p = programme([{"hold": 30.0}], speed=2.0, area={"ahead": 20, "behind": 5, "left": 5, "right": 5}, stop_time=1.0)
    tracker = ExcitationTracker(p)
    trace = drive(tracker, 30.0, yaw=1.0)
    stopped = [i for i, (_, _, o) in enumerate(trace) if o.values.get("stopped_at_area_bound")]
    assert stopped and tracker.ended == "area"
    x, y, first = trace[stopped[0]]
    assert (first.drive, first.steer) == (0.0, 0.0)
    forward = x * math.cos(1.0) + y * math.sin(1.0)
    assert 20.0 - 2.0 * 1.0 - 0.1 <= forward <= 20.0  # stopped v * stop_time before the edge, inside it
    assert all(o.drive == 0.0 for _, _, o in trace[stopped[0]:])  # and stays stopped


def test_the_programme_plays_to_its_end_inside_a_large_area():
    p = programme([{"steer_deg": 4.0, "hold": 2.0}, {"steer_deg": -4.0, "hold": 2.0}, {"steer_deg": 0.0, "hold": 1.0}])
    tracker = ExcitationTracker(p)
    trace = drive(tracker, p.duration + 2.0)
    assert tracker.ended == "done"
    assert trace[-1][2].values["stopped_at_area_bound"] == 0.0
    assert any(o.steer > 0 for _, _, o in trace) and any(o.steer < 0 for _, _, o in trace)
