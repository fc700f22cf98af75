"""Headland turns and lane changes the tractor can drive: forward, continuous curvature.

Every manoeuvre is a chain of clothoids and arcs (:mod:`tractor_path_planner.segments`) whose
curvature never exceeds ``kappa_max`` and changes at most at ``sharpness`` per metre, the
steering limits at turn speed v (``dkappa/ds = dphi/dt / (L v cos^2 phi)``, least at phi = 0):

    kappa_max = tan(margin_angle * max_steer_angle) / L
    sharpness = margin_rate * max_steer_rate / (L v)

A **turn** joins a swath's end (pose (0, 0, 0) in the turn's frame) to the next swath's start at
(0, d, pi) (d > 0: the next line is to the left). It is symmetric under the reflection
y -> d - y with the direction reversed, so only its first half is solved: the half must end
on the midline y = d/2 heading +y. One parameter ``p`` moves continuously through the family:

* p < 0 -- **wide U** (d >= 2R): clothoid up to kappa, arc, clothoid down (to 0 for |p| >= kappa,
  then a straight of |p| - kappa);
* p >= 0 -- **bulb (Omega)** (d < 2R): first away from the next line, clothoid to -min(p, kappa)
  (then an arc of p - kappa at -kappa), clothoid over to +kappa, arc to the midline.

The midline height decreases monotonically with p, so ``brentq`` finds the turn for any d.
A **lane change** (around an obstacle) is the point-symmetric S of two such halves.

A **K-turn** (fishtail, with reverse) joins the same two poses with cusps. Its pattern is the
shortest Reeds-Shepp word from ``rsplan`` at radius 1/kappa (for neighbouring lines
L+ R- L+: forward left, reverse with the steering to the right, forward left). A Reeds-Shepp
path jumps in curvature wherever two pieces meet; here a jump is allowed only at a cusp, where
the tractor is at rest and the timed path waits for the steering
(:class:`~tractor_path_planner.timed_path.CuspSteering`). Everywhere else -- off the swath,
between two pieces driven in one direction, back onto the next swath -- a clothoid of the
turns' sharpness is put in, and the pieces' lengths are solved again (``least_squares`` from
the Reeds-Shepp lengths) so the chain still ends on the next line's start pose. Each piece is
``(length, k0, k1, direction)``.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

from scipy.optimize import brentq

from tractor_path_planner.segments import Segment, chain
from tractor_path_planner.timed_path import CuspSteering

Piece = tuple  # (length [m], k0 [1/m], k1 [1/m]) forward, or with a 4th element, the direction (+1 / -1)
K_TURN_TOLERANCE = 1e-9  # [m], [rad] how close a K-turn must end to the next line's start


@dataclass(frozen=True)
class TurnLimits:
    """What the tractor can steer at turn speed."""

    kappa_max: float  # [1/m]
    sharpness: float  # [1/m^2] max dkappa/ds
    speed: float  # [m/s] turn speed
    wheelbase: float = 0.0  # [m] L (0: unknown, no cusps)
    steer_rate: float = 0.0  # [rad/s] the steering rate turns plan with (max_steer_rate times the margin)

    @classmethod
    def for_tractor(cls, wheelbase: float, max_steer_angle: float, max_steer_rate: float, turn_speed: float,
                    angle_margin: float = 0.8, rate_margin: float = 0.5) -> TurnLimits:
        return cls(math.tan(angle_margin * max_steer_angle) / wheelbase,
                   rate_margin * max_steer_rate / (wheelbase * turn_speed), turn_speed,
                   wheelbase, rate_margin * max_steer_rate)

    def cusp_steering(self) -> CuspSteering:
        """What sizes the stop at a cusp: the steering turns at the rate the turns plan with."""
        if not (self.wheelbase > 0.0 and self.steer_rate > 0.0):
            raise ValueError("TurnLimits.cusp_steering: needs the wheelbase and steering rate (for_tractor)")
        return CuspSteering(self.wheelbase, self.steer_rate)

    @property
    def kappa(self) -> float:
        """The curvature turns use: kappa_max, lower if the two clothoids of a quarter turn
        alone would turn more than 90 deg (kappa^2 / sharpness <= pi / 2)."""
        return min(self.kappa_max, math.sqrt(0.5 * math.pi * self.sharpness))


def _half_turn(p: float, limits: TurnLimits) -> list[Piece]:
    """The first half of the turn of parameter ``p`` (module docstring), ending at heading pi/2."""
    k, sigma = limits.kappa, limits.sharpness
    if p < 0.0:  # wide U
        q = -p
        k_mid = max(k - q, 0.0)
        arc = (0.5 * math.pi - k * k / sigma + k_mid * k_mid / (2.0 * sigma)) / k
        return [(k / sigma, 0.0, k), (arc, k, k), ((k - k_mid) / sigma, k, k_mid), (max(q - k, 0.0), 0.0, 0.0)]
    k_out = min(p, k)
    away = max(p - k, 0.0)
    arc = (0.5 * math.pi + k_out * k_out / sigma - k * k / (2.0 * sigma) + k_out * away) / k
    return [(k_out / sigma, 0.0, -k_out), (away, -k_out, -k_out), ((k + k_out) / sigma, -k_out, k), (arc, k, k)]


def _end_of(pieces: list[Piece]) -> tuple[float, float, float]:
    pose = (0.0, 0.0, 0.0)
    for length, k0, k1 in pieces:
        if length > 0.0:
            pose = Segment("turn", 0, *pose, length, k0, k1, 1.0).end()
    return pose


def turn_pieces(d: float, limits: TurnLimits) -> tuple[list[Piece], str]:
    """The pieces of the turn onto a line ``d`` [m] to the left (d > 0) and its type ("U" or
    "omega"); mirror the curvatures for a turn to the right."""
    pieces, kind = _turn_pieces(d, limits)
    return list(pieces), kind


@functools.lru_cache(maxsize=1024)  # a plan's turns mostly reach the same few distances
def _turn_pieces(d: float, limits: TurnLimits) -> tuple[tuple[Piece, ...], str]:
    if d <= 0.0:
        raise ValueError("turn_pieces: d must be > 0")

    def miss(p: float) -> float:
        return _end_of(_half_turn(p, limits))[1] - 0.5 * d

    low, high = -1.0, 1.0
    while miss(low) < 0.0:
        low *= 2.0
    while miss(high) > 0.0:
        high *= 2.0
        if high > 1e4:
            raise ValueError(f"turn_pieces: no turn reaches a line {d:g} m away")
    p = brentq(miss, low, high, xtol=1e-13, rtol=1e-15, maxiter=200)
    half = _half_turn(p, limits)
    # second half: the reflection with the direction reversed keeps each piece's curvature
    whole = half + [(length, k1, k0) for length, k0, k1 in reversed(half)]
    return tuple(whole), ("U" if p < 0.0 else "omega")


def lane_change_pieces(h: float, limits: TurnLimits, max_angle: float = 0.25 * math.pi) -> list[Piece]:
    """An S to a parallel line ``h`` [m] to the left (h < 0: right), point-symmetric about its
    midpoint; the heading swings out at most ``max_angle`` [rad]."""
    return list(_lane_change_pieces(h, limits, max_angle))


@functools.lru_cache(maxsize=1024)  # the lane changes round one obstacle are tried on many lines and widths
def _lane_change_pieces(h: float, limits: TurnLimits, max_angle: float) -> tuple[Piece, ...]:
    k_lim, sigma = limits.kappa, limits.sharpness
    side = math.copysign(1.0, h)

    def half(p: float) -> list[Piece]:
        angle = max_angle * min(p, 1.0)
        k = min(k_lim, math.sqrt(angle * sigma))
        arc = (angle - k * k / sigma) / k if k > 0.0 else 0.0
        return [(k / sigma, 0.0, k), (arc, k, k), (k / sigma, k, 0.0), (max(p - 1.0, 0.0) * 10.0, 0.0, 0.0)]

    def miss(p: float) -> float:
        return _end_of(half(p))[1] - 0.5 * abs(h)

    high = 1.0
    while miss(high) < 0.0:
        high *= 2.0
    p = brentq(miss, 1e-9, high, xtol=1e-13, rtol=1e-15, maxiter=200)
    first = half(p)
    whole = first + [(length, -k1, -k0) for length, k0, k1 in reversed(first)]
    return tuple((length, side * k0, side * k1) for length, k0, k1 in whole)


def mirrored(pieces: list[Piece]) -> list[Piece]:
    """The manoeuvre reflected about its start heading (a turn to the right); the direction stays."""
    return [(piece[0], -piece[1], -piece[2], *piece[3:]) for piece in pieces]


def reeds_shepp_word(d: float, limits: TurnLimits) -> list[tuple[int, int, float]]:
    """The shortest Reeds-Shepp path (``rsplan``) from (0, 0, 0) to (0, d, pi) at radius
    1/kappa: per piece (steering sign: +1 left, -1 right, 0 straight; direction; length [m])."""
    try:
        import rsplan  # only plans that reverse need it
    except ImportError:
        from tractor_common.errors import ScenarioError

        raise ScenarioError("K-turns (--allow-reverse) need the Python package rsplan, which this Python lacks: "
                            "pip install 'rsplan>=1.0.10' (or the planner's extra: tractor_path_planner[fields])") from None

    path = rsplan.path((0.0, 0.0, 0.0), (0.0, d, math.pi), 1.0 / limits.kappa, 0.0, 0.05)
    sign = {"left": 1, "right": -1, "straight": 0}
    return [(sign[s.type], int(s.direction), float(abs(s.length))) for s in path.segments if abs(s.length) > 0.0]


def _smoothed(word: list[tuple[int, int, float]], lengths: list[float], limits: TurnLimits) -> list[Piece]:
    """The word's pieces with these lengths, and a clothoid wherever the curvature changes
    while moving (off the swath at curvature 0, between pieces of one direction, back onto
    the next swath); at a cusp the curvature jumps (the tractor is at rest)."""
    k, sigma = limits.kappa, limits.sharpness
    pieces: list[Piece] = []
    curvature, direction = 0.0, 1
    for (steer, new_direction, _), length in zip(word, lengths):
        target = steer * k
        if new_direction == direction and target != curvature:
            pieces.append((abs(target - curvature) / sigma, curvature, target, direction))
        pieces.append((length, target, target, new_direction))
        curvature, direction = target, new_direction
    if direction > 0 and curvature != 0.0:
        pieces.append((abs(curvature) / sigma, curvature, 0.0, 1))
    return pieces


def end_pose(pieces: list[Piece]) -> tuple[float, float, float]:
    """Where the manoeuvre ends, from (0, 0, 0)."""
    segments = chain("turn", 0, (0.0, 0.0, 0.0), pieces, 1.0)
    return segments[-1].end() if segments else (0.0, 0.0, 0.0)


def k_turn_pieces(d: float, limits: TurnLimits) -> tuple[list[Piece], str]:
    """The K-turn onto a line ``d`` [m] to the left (module docstring) and its type: "k_turn"
    (or the forward turn's type where the shortest Reeds-Shepp path never reverses)."""
    pieces, kind = _k_turn_pieces(d, limits)
    return list(pieces), kind


@functools.lru_cache(maxsize=256)
def _k_turn_pieces(d: float, limits: TurnLimits) -> tuple[tuple[Piece, ...], str]:
    from scipy.optimize import least_squares

    if d <= 0.0:
        raise ValueError("k_turn_pieces: d must be > 0")
    word = reeds_shepp_word(d, limits)
    if all(direction > 0 for _, direction, _ in word):
        return _turn_pieces(d, limits)

    def miss(lengths):  # noqa: ANN001, ANN202 - scipy's callback
        x, y, yaw = end_pose(_smoothed(word, list(lengths), limits))
        return [x, y - d, math.remainder(yaw - math.pi, math.tau)]

    start = [length for _, _, length in word]
    fit = least_squares(miss, start, bounds=(0.0, math.inf), xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=2000)
    if max(abs(v) for v in miss(fit.x)) > K_TURN_TOLERANCE:
        raise ValueError(f"k_turn_pieces: no curvature-continuous K-turn reaches a line {d:g} m away "
                         f"(Reeds-Shepp word {word})")
    return tuple(p for p in _smoothed(word, [float(v) for v in fit.x], limits) if p[0] > 1e-9), "k_turn"


def build(kind: str, index: int, start: tuple[float, float, float], pieces: list[Piece], speed: float) -> list[Segment]:
    """The segments of ``pieces`` from ``start`` (x, y, yaw) in the odom frame."""
    return chain(kind, index, start, pieces, speed)


def extent(pieces: list[Piece]) -> float:
    """How far the manoeuvre's path reaches ahead of its start, along the start heading [m]."""
    return _extent(tuple(tuple(piece) for piece in pieces))


@functools.lru_cache(maxsize=1024)  # asked of the same few shapes on every line and every headland width
def _extent(pieces: tuple[Piece, ...]) -> float:
    pose = (0.0, 0.0, 0.0)
    reach = 0.0
    for piece in pieces:
        length, k0, k1 = piece[:3]
        if length <= 0.0:
            continue
        segment = Segment("turn", 0, *pose, length, k0, k1, 1.0, int(piece[3]) if len(piece) > 3 else 1)
        reach = max(reach, float(segment.sample(0.05)[:, 0].max()))
        pose = segment.end()
    return reach
