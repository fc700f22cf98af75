"""The excitation programme: a controller mode that plays steering and speed steps instead of
tracking, so that the tractor can be identified from its own bag (docs/identification.md).

A programme is one YAML file in ``config/excitation/``::

    name: steering
    speed: 1.5                 # working speed [m/s], (0, 3]
    steer_rate: 0.3            # rate of each steering step [rad/s], at most the tractor's limit
    area: {ahead: 110, behind: 5, left: 40, right: 40}   # [m] in the start pose's frame
    stop_time: 1.5             # [s] look-ahead of the area check: v * stop_time before the edge
    accel: 1.0                 # [m/s^2] speed changes are ramps this steep (default 1, at most 2)
    segments:
      - {hold: 4}                          # keep the steering, keep the speed [s]
      - {steer_deg: 4, hold: 3}            # steer to 4 deg (left) at steer_rate, then hold [s]
      - {steer_deg: -4, steer_rate: 1.0, hold: 3}   # the same at this rate [rad/s] (max: the tractor's limit)
      - {speed: 2.0, hold: 4}              # a speed step, then hold [s]
      - {prbs: {amplitude_deg: 3, bit: 0.6, bits: 20, seed: 1}}   # angle toggling between +-A
      - {chirp: {amplitude_deg: 2, f0: 0.1, f1: 0.8, duration: 12}}   # a sine sweep of the angle [Hz]

It is compiled into a schedule of (time, drive speed, steering rate) pieces: the controller
publishes the same two commands as every tracker (``/tractor/cmd/drive`` [m/s],
``/tractor/cmd/steer`` [rad/s]), so the programme runs unchanged on a real tractor's driver.
The steering is open loop (rates only: the identification needs the input to be what was
planned, not a loop's answer to the noise). The programme ends, and stops the tractor, when the
point ``v * stop_time`` ahead would leave the area, or when it is done.
"""

from __future__ import annotations

import bisect
import math
import random
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tractor_common.errors import ConfigError
from tractor_common.params import did_you_mean
from tractor_fuzzy_pid.tracking import Reference, TrackerOutput, VehicleState

MAX_WORKING_SPEED = 3.0  # [m/s] an excitation programme is driven at a working speed, never faster
ANGLE_MARGIN = 0.8  # the programme's steering angles stay within this share of the angle limit
CHIRP_STEP = 0.02  # [s] chirps and speed ramps are played as commands held over this step (the control period)
DEFAULT_ACCEL = 1.0  # [m/s^2] speed changes are ramps this steep: a step to the drive, gentle to the tractor
MAX_ACCEL = 2.0  # [m/s^2]
FULL_RATE = "max"  # a step's steer_rate: the tractor's max_steer_rate (an angle servo's limit is tested beyond it)
_AREA_SIDES = ("ahead", "behind", "left", "right")


@dataclass(frozen=True)
class Area:
    """The rectangle the tractor may use, in the frame of the pose where the programme starts
    (x ahead, y left) [m]."""

    ahead: float
    behind: float
    left: float
    right: float

    def contains(self, forward: float, leftward: float) -> bool:
        return -self.behind <= forward <= self.ahead and -self.right <= leftward <= self.left


@dataclass(frozen=True)
class Programme:
    """A compiled programme: from ``times[i]`` on, drive ``speeds[i]`` and steer at ``rates[i]``.

    Attributes:
        name: The programme's name.
        times: Start of each piece [s after the programme starts], increasing, from 0.
        speeds: Drive command of each piece [m/s].
        rates: Steering-rate command of each piece [rad/s].
        duration: End of the last piece [s].
        area: Where the tractor may drive.
        stop_time: Look-ahead of the area check [s].
        segment_of_piece: Index of the file's segment each piece comes from (for the status).
    """

    name: str
    times: tuple[float, ...]
    speeds: tuple[float, ...]
    rates: tuple[float, ...]
    duration: float
    area: Area
    stop_time: float
    segment_of_piece: tuple[int, ...]
    text: str = ""  # the file it was read from, as published in the bag's /tractor/parameters

    def command(self, t: float) -> tuple[float, float, int]:
        """(drive [m/s], steering rate [rad/s], segment index) at ``t`` s into the programme;
        a stop (0, 0, -1) before it starts and after it ends."""
        if t < 0.0 or t >= self.duration:
            return 0.0, 0.0, -1
        i = bisect.bisect_right(self.times, t) - 1
        return self.speeds[i], self.rates[i], self.segment_of_piece[i]

    def planned_angles(self) -> list[float]:
        """The steering angle planned at the start of each piece, and at the end [rad]
        (relative to the angle at the start)."""
        angles = [0.0]
        for i, rate in enumerate(self.rates):
            end = self.times[i + 1] if i + 1 < len(self.times) else self.duration
            angles.append(angles[-1] + rate * (end - self.times[i]))
        return angles


def _number(value: Any, where: str, *, minimum: float | None = None, maximum: float | None = None,
            positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ConfigError(f"{where}: expected a number, got {value!r}")
    value = float(value)
    if positive and value <= 0.0:
        raise ConfigError(f"{where}: expected a number > 0, got {value!r}")
    if minimum is not None and value < minimum:
        raise ConfigError(f"{where}: expected a number >= {minimum:g}, got {value!r}")
    if maximum is not None and value > maximum:
        raise ConfigError(f"{where}: expected a number <= {maximum:g}, got {value!r}")
    return value


def _mapping(value: Any, where: str, required: Sequence[str], optional: Sequence[str] = (),
             expected: str | None = None, elsewhere: Sequence[str] = ()) -> Mapping[str, Any]:
    """``value`` as a mapping of the given keys; ``expected`` says what is accepted when it is
    more than these keys, ``elsewhere`` the keys of the other kinds (a segment's), for the hint."""
    if not isinstance(value, Mapping):
        raise ConfigError(f"{where}: expected a mapping with {', '.join(required)}, got {value!r}")
    unknown = sorted(set(map(str, value)) - set(required) - set(optional))
    if unknown:
        hint = did_you_mean(unknown[0], [key for key in (*required, *optional, *elsewhere) if key != unknown[0]])
        raise ConfigError(f"{where}: unknown key '{unknown[0]}'{hint} "
                          f"(expected {expected or ', '.join([*required, *optional])})")
    missing = [key for key in required if key not in value]
    if missing:
        raise ConfigError(f"{where}: missing key '{missing[0]}'")
    return value


class _Builder:
    """Appends pieces and tracks the planned steering angle, checking the tractor's limits."""

    def __init__(self, where: str, speed: float, steer_rate: float, accel: float, max_angle: float,
                 max_rate: float) -> None:
        self.where, self.speed, self.steer_rate, self.accel = where, 0.0, steer_rate, accel
        self.max_angle, self.max_rate = max_angle, max_rate
        self.t, self.angle = 0.0, 0.0
        self.times: list[float] = []
        self.speeds: list[float] = []
        self.rates: list[float] = []
        self.segments: list[int] = []
        self.segment = 0

    def piece(self, duration: float, rate: float) -> None:
        if duration <= 0.0:
            return
        if abs(rate) > self.max_rate + 1e-9:
            raise ConfigError(f"{self.where}: steering rate {rate:.3g} rad/s exceeds the tractor's "
                              f"max_steer_rate {self.max_rate:g} rad/s")
        self.times.append(self.t)
        self.speeds.append(self.speed)
        self.rates.append(rate)
        self.segments.append(self.segment)
        self.t += duration
        self.angle += rate * duration

    def check_angle(self, angle: float, where: str) -> float:
        limit = ANGLE_MARGIN * self.max_angle
        if abs(angle) > limit + 1e-12:
            raise ConfigError(f"{where}: steering angle {math.degrees(angle):.2f} deg is beyond "
                              f"{ANGLE_MARGIN:g} x max_steer_angle ({math.degrees(limit):.2f} deg)")
        return angle

    def speed_to(self, speed: float) -> None:
        """Change the drive command at ``accel``: a ramp of CHIRP_STEP pieces (the steering held)."""
        delta = speed - self.speed
        n = math.ceil(abs(delta) / (self.accel * CHIRP_STEP) - 1e-9)
        start = self.speed
        for k in range(1, n + 1):
            self.speed = start + delta * k / n
            self.piece(CHIRP_STEP if k < n else abs(delta) / self.accel - (n - 1) * CHIRP_STEP, 0.0)
        self.speed = speed

    def steer_to(self, angle: float, rate: float | None = None) -> float:
        """Ramp to ``angle`` at the step rate; returns the ramp's duration [s]."""
        rate = self.steer_rate if rate is None else rate
        delta = angle - self.angle
        duration = abs(delta) / rate
        self.piece(duration, math.copysign(rate, delta) if delta else 0.0)
        self.angle = angle  # exact, whatever the rounding of rate * duration
        return duration


_STEP_OPTIONAL = ("steer_deg", "steer_rate", "speed")
# Every key a segment may have: a step's, or one of the generated inputs (a key of its own).
SEGMENT_KEYS = f"a step of hold with {', '.join(_STEP_OPTIONAL)}, or a prbs or chirp segment"
_ALL_SEGMENT_KEYS = ("hold", *_STEP_OPTIONAL, "prbs", "chirp")


def compile_programme(document: Any, where: str, *, max_steer_angle: float, max_steer_rate: float) -> Programme:
    """A validated, compiled programme from a parsed YAML document; errors name ``where`` and the key."""
    top = _mapping(document, where, ("speed", "steer_rate", "area", "segments"),
                   ("name", "description", "stop_time", "accel"))
    speed = _number(top["speed"], f"{where}: speed", positive=True, maximum=MAX_WORKING_SPEED)
    steer_rate = _number(top["steer_rate"], f"{where}: steer_rate", positive=True, maximum=max_steer_rate)
    area_doc = _mapping(top["area"], f"{where}: area", _AREA_SIDES)
    area = Area(*(_number(area_doc[side], f"{where}: area.{side}", minimum=0.0) for side in _AREA_SIDES))
    stop_time = _number(top.get("stop_time", 1.5), f"{where}: stop_time", minimum=0.0)
    accel = _number(top.get("accel", DEFAULT_ACCEL), f"{where}: accel", positive=True, maximum=MAX_ACCEL)
    segments = top["segments"]
    if not isinstance(segments, list) or not segments:
        raise ConfigError(f"{where}: segments: expected a non-empty list, got {segments!r}")
    build = _Builder(where, speed, steer_rate, accel, max_steer_angle, max_steer_rate)
    build.speed_to(speed)  # from rest to the working speed
    for index, segment in enumerate(segments):
        at = f"{where}: segments[{index}]"
        build.segment = index
        build.where = at
        kind = next((k for k in ("prbs", "chirp") if isinstance(segment, Mapping) and k in segment), None)
        if kind is not None:  # a generated input: its key alone
            spec = _mapping(segment, at, (kind,), expected=f"{kind} alone; {SEGMENT_KEYS}", elsewhere=_ALL_SEGMENT_KEYS)
            (_prbs if kind == "prbs" else _chirp)(build, spec[kind], f"{at}.{kind}")
        else:
            step = _mapping(segment, at, ("hold",), _STEP_OPTIONAL, expected=SEGMENT_KEYS, elsewhere=_ALL_SEGMENT_KEYS)
            if "speed" in step:
                build.speed_to(_number(step["speed"], f"{at}.speed", minimum=0.0, maximum=MAX_WORKING_SPEED))
            if "steer_deg" in step:
                angle = math.radians(_number(step["steer_deg"], f"{at}.steer_deg"))
                rate = None
                if step.get("steer_rate") == FULL_RATE:  # the tractor's own limit, whatever it is
                    rate = max_steer_rate
                elif "steer_rate" in step:
                    rate = _number(step["steer_rate"], f"{at}.steer_rate", positive=True, maximum=max_steer_rate)
                build.steer_to(build.check_angle(angle, f"{at}.steer_deg"), rate)
            elif "steer_rate" in step:
                raise ConfigError(f"{at}.steer_rate: only with steer_deg (the rate of that step)")
            build.piece(_number(step["hold"], f"{at}.hold", positive=True), 0.0)
    build.segment = len(segments) - 1
    build.speed_to(0.0)  # and to rest, as gently
    name = str(top.get("name") or Path(where).stem)
    return Programme(name, tuple(build.times), tuple(build.speeds), tuple(build.rates), build.t, area, stop_time,
                     tuple(build.segments))


def _prbs(build: _Builder, spec: Any, at: str) -> None:
    """The angle toggles between +-amplitude at random bit boundaries (seeded), ramping at the
    step rate: a broadband input for the lag and dead time."""
    spec = _mapping(spec, at, ("amplitude_deg", "bit", "bits"), ("seed",))
    amplitude = build.check_angle(math.radians(_number(spec["amplitude_deg"], f"{at}.amplitude_deg", positive=True)),
                                  f"{at}.amplitude_deg")
    bit = _number(spec["bit"], f"{at}.bit", positive=True)
    bits = int(_number(spec["bits"], f"{at}.bits", minimum=1))
    ramp = 2.0 * amplitude / build.steer_rate
    if bit < ramp:
        raise ConfigError(f"{at}.bit: {bit:g} s is shorter than a full swing at steer_rate ({ramp:.3g} s)")
    rng = random.Random(int(_number(spec.get("seed", 0), f"{at}.seed", minimum=0)))
    level = amplitude
    for _ in range(bits):
        if rng.random() < 0.5:
            level = -level
        build.piece(bit - build.steer_to(level), 0.0)


def _chirp(build: _Builder, spec: Any, at: str) -> None:
    """phi(t) = phi_0 + A sin(2 pi (f0 t + (f1 - f0) t^2 / (2 T))): a linear sine sweep of the
    angle about where it stands, played as the rates between samples CHIRP_STEP apart."""
    spec = _mapping(spec, at, ("amplitude_deg", "f0", "f1", "duration"))
    amplitude = math.radians(_number(spec["amplitude_deg"], f"{at}.amplitude_deg", positive=True))
    f0 = _number(spec["f0"], f"{at}.f0", positive=True)
    f1 = _number(spec["f1"], f"{at}.f1", positive=True)
    duration = _number(spec["duration"], f"{at}.duration", positive=True)
    centre = build.angle
    build.check_angle(centre + math.copysign(amplitude, centre or 1.0), f"{at}.amplitude_deg")
    n = max(1, round(duration / CHIRP_STEP))
    h = duration / n

    def angle(t: float) -> float:
        return centre + amplitude * math.sin(2.0 * math.pi * (f0 * t + 0.5 * (f1 - f0) * t * t / duration))

    for k in range(n):
        build.piece(h, (angle((k + 1) * h) - angle(k * h)) / h)
    build.angle = angle(duration)


def programme_from_text(text: str, where: str, *, max_steer_angle: float, max_steer_rate: float) -> Programme:
    """Compile a programme from its file's text (``where`` names it in the errors)."""
    from dataclasses import replace

    from tractor_common.yaml_file import parse_yaml

    document = parse_yaml(text, where, ConfigError)
    programme = compile_programme(document, where, max_steer_angle=max_steer_angle, max_steer_rate=max_steer_rate)
    return replace(programme, text=text)


def load_programme(path: Path | str, *, max_steer_angle: float, max_steer_rate: float) -> Programme:
    """Read and compile a programme file (errors name the file and the key)."""
    if not str(path):
        raise ConfigError("excitation_program: the excitation controller needs a programme file (--program FILE)")
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read excitation programme: {exc.strerror or exc}") from exc
    return programme_from_text(text, str(path), max_steer_angle=max_steer_angle, max_steer_rate=max_steer_rate)


class ExcitationTracker:
    """The controller mode ``excitation``: plays a :class:`Programme` from the first odometry
    on, with the area bound; tracks nothing (the reference is not needed)."""

    name = "excitation"
    needs_path = False
    needs_reference = False
    needs_joints = False  # open loop: the programme plays rates, whatever the angle

    def __init__(self, programme: Programme) -> None:
        self.programme = programme
        self.reset()
        self._start: tuple[float, float, float, float] | None = None  # stamp [s], x, y, yaw
        self._anchor = 0.0  # [rad] the measured steering angle at the start
        self.ended = ""  # why the programme ended ("" while it plays)
        self._angles = programme.planned_angles()
        self.planned_angle: float | None = None  # [rad] the angle the programme asks for now (None: not started)

    @property
    def duration(self) -> float:
        return self.programme.duration

    def _planned(self, t: float) -> float:
        """The steering angle planned ``t`` s into the programme [rad] (relative to the start's;
        the end's after it): its rates integrated from the planned angles of its pieces."""
        p = self.programme
        t = min(max(t, 0.0), p.duration)
        i = max(bisect.bisect_right(p.times, t) - 1, 0)
        return self._angles[i] + p.rates[i] * (t - p.times[i])

    def reset(self) -> None:
        """A stale input stops the tractor (the logic sends zeros); the programme's clock runs on."""

    def set_path(self, points: Sequence[tuple[float, float]]) -> None:
        """The programme drives no path."""

    def step(self, state: VehicleState, ref: Reference, dt: float) -> TrackerOutput:
        if self._start is None:
            self._start = (state.stamp, state.x, state.y, state.yaw)
            self._anchor = state.steer_angle
        t0, x0, y0, yaw0 = self._start
        t = state.stamp - t0
        values: dict[str, float] = {"programme_time": t}
        if not self.ended:
            # The angle the rates ask for, open loop from the start's angle: the target an angle
            # interface sends (controller_io.driver_command), held where the programme ends.
            self.planned_angle = self._anchor + self._planned(t)
            drive, steer, segment = self.programme.command(t)
            # The area check looks ahead by the distance the tractor needs to stop.
            reach = abs(state.speed) * self.programme.stop_time
            ahead_x = state.x + reach * math.cos(state.yaw) - x0
            ahead_y = state.y + reach * math.sin(state.yaw) - y0
            c, s = math.cos(yaw0), math.sin(yaw0)
            if not self.programme.area.contains(c * ahead_x + s * ahead_y, -s * ahead_x + c * ahead_y):
                self.ended = "area"
            elif segment < 0 and t >= 0.0:
                self.ended = "done"
            else:
                values["segment"] = float(segment)
                values["programme_ended"] = 0.0
                return TrackerOutput(drive, steer, values)
        values["programme_ended"] = 1.0
        values["stopped_at_area_bound"] = float(self.ended == "area")
        return TrackerOutput(0.0, 0.0, values)
