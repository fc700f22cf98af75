"""Fuzzy gain tuner of the self-tuning fuzzy PID (paper Figs. 5-7, Table 1).

Inputs: the error e and its rate e', each normalised to [-3, 3] and fuzzified into seven
triangular sets NB, NM, NS, ZE, PS, PM, PB centred at -3 .. 3 (Fig. 6; the outer two are
shoulders, so an input beyond the universe is fully NB or PB). Outputs: the gain corrections
dKp, dKi, dKd on [-1, 1] with the three triangular sets N, Z, P centred at -1, 0, 1 (Fig. 7).
Inference is Mamdani (AND = min, rule aggregation = max, implication = clipping); the crisp
output is the centroid of the aggregated set, computed exactly (the aggregate is piecewise
linear, so integrating it between its breakpoints needs no sampling).
"""

from __future__ import annotations

from typing import NamedTuple

INPUT_SETS = ("NB", "NM", "NS", "ZE", "PS", "PM", "PB")
OUTPUT_SETS = ("N", "Z", "P")
OUTPUTS = ("kp", "ki", "kd")
INPUT_LIMIT = 3.0  # normalised input universe [-3, 3]

# Table 1 exactly as printed: one block per e' (rows), each with the Kp, Ki and Kd lines over
# e = NB .. PB (columns).
TABLE_1 = """
NB  kp: P Z N N N Z P   ki: N P P N P P N   kd: P Z N N N Z P
NM  kp: P P Z Z Z P P   ki: N Z P P P Z N   kd: P Z Z N Z Z P
NS  kp: P P Z N Z P P   ki: N N Z P Z N N   kd: P P Z N Z P P
ZE  kp: N N N Z N N N   ki: P P P Z P P P   kd: P P Z N Z P P
PS  kp: N N Z P Z N N   ki: P P Z N Z P P   kd: P P Z N Z P P
PM  kp: N Z P P P Z N   ki: P Z Z N Z Z P   kd: P Z N N P Z P
PB  kp: N P P P N P N   ki: P Z N N P Z P   kd: P Z N N P Z P
"""


def parse_rule_table(text: str) -> dict[str, tuple[tuple[int, ...], ...]]:
    """Table 1 as ``{output: rules[e_dot_index][e_index] -> output set index}``."""
    tables: dict[str, list[tuple[int, ...]]] = {name: [] for name in OUTPUTS}
    rows = [line.split() for line in text.strip().splitlines()]
    if [row[0] for row in rows] != list(INPUT_SETS):
        raise ValueError("rule table: expected one row per e' set NB .. PB, in order")
    for row in rows:
        tokens = row[1:]
        for block in range(3):
            label, *cells = tokens[block * 8 : block * 8 + 8]
            name = label.rstrip(":")
            if name not in tables or len(cells) != 7 or any(c not in OUTPUT_SETS for c in cells):
                raise ValueError(f"rule table row {row[0]}: bad block {label} {cells}")
            tables[name].append(tuple(OUTPUT_SETS.index(c) for c in cells))
    return {name: tuple(rules) for name, rules in tables.items()}


RULES = parse_rule_table(TABLE_1)
_RULE_TABLES = tuple(RULES[name] for name in OUTPUTS)


def fuzzify(value: float) -> tuple[tuple[int, float], ...]:
    """Memberships of a normalised input in NB .. PB (Fig. 6), as (set index, degree) pairs.

    The triangles overlap pairwise, so at most two sets are active and their degrees sum to 1.
    """
    x = value + INPUT_LIMIT  # 0 .. 6 inside the universe: the centre of set i is i
    if x <= 0.0:
        return ((0, 1.0),)
    if x >= 6.0:
        return ((6, 1.0),)
    low = int(x)  # floor, x > 0
    upper = x - low
    if upper <= 0.0:
        return ((low, 1.0),)
    if upper >= 1.0:
        return ((low + 1, 1.0),)
    return ((low, 1.0 - upper), (low + 1, upper))


def input_membership(set_index: int, value: float) -> float:
    """Degree of membership of a normalised input in one input set (Fig. 6)."""
    x = min(max(value, -INPUT_LIMIT), INPUT_LIMIT)
    return max(0.0, 1.0 - abs(x - (set_index - INPUT_LIMIT)))


def output_membership(set_index: int, z: float) -> float:
    """Degree of membership of z in N, Z or P (Fig. 7), triangles centred at -1, 0, 1 on [-1, 1]."""
    if z < -1.0 or z > 1.0:
        return 0.0
    return max(0.0, 1.0 - abs(z - (set_index - 1)))


def _half_moments(clip_center: float, clip_outer: float) -> tuple[float, float]:
    """Area and first moment over [0, 1] of max(min(a_c, 1 - z), min(a_o, z)).

    That is the right half of the aggregate (Z's falling edge and P); the left half is its
    mirror with N as the outer set. With max(f, g) = f + g - min(f, g), each of the three
    pieces is a clipped triangle with a closed-form area and moment:
    min(a_c, 1 - z): area a_c - a_c^2 / 2, moment (1 - (1 - a_c)^3) / 6;
    min(a_o, z): area a_o - a_o^2 / 2, moment a_o / 2 - a_o^3 / 6;
    their minimum, min(k, z, 1 - z) with k = min(a_c, a_o, 1/2): area k (1 - k), symmetric
    about z = 1/2 (moment area / 2).
    """
    rest = 1.0 - clip_center
    k = clip_center if clip_center < clip_outer else clip_outer
    if k > 0.5:
        k = 0.5
    overlap = k * (1.0 - k)
    area = clip_center - 0.5 * clip_center * clip_center + clip_outer - 0.5 * clip_outer * clip_outer - overlap
    moment = (1.0 - rest * rest * rest) / 6.0 + 0.5 * clip_outer - clip_outer * clip_outer * clip_outer / 6.0 - 0.5 * overlap
    return area, moment


def centroid(clip_n: float, clip_z: float, clip_p: float) -> float:
    """Exact centroid of max(min(a_N, N), min(a_Z, Z), min(a_P, P)) over [-1, 1].

    N and P never overlap, so the aggregate splits at z = 0 into two halves of the same form.
    """
    area_right, moment_right = _half_moments(clip_z, clip_p)
    area_left, moment_left = _half_moments(clip_z, clip_n)  # mirrored: z -> -z
    area = area_right + area_left
    return (moment_right - moment_left) / area if area > 0.0 else 0.0


class GainCorrection(NamedTuple):
    """Crisp outputs of the tuner: dKp, dKi, dKd, each in [-1, 1]."""

    kp: float
    ki: float
    kd: float


def infer(e: float, e_dot: float, outputs: tuple[bool, bool, bool] = (True, True, True)) -> GainCorrection:
    """Mamdani inference of Table 1 for normalised inputs, centroid defuzzification.

    ``outputs`` selects which of dKp, dKi, dKd to defuzzify (the others are 0): a loop whose
    fuzzy range for a gain is zero need not pay for it.
    """
    active_e, active_de = fuzzify(e), fuzzify(e_dot)
    crisp = [0.0, 0.0, 0.0]
    for out, rules in enumerate(_RULE_TABLES):
        if not outputs[out]:
            continue
        clips = [0.0, 0.0, 0.0]  # N, Z, P
        for j, mu_de in active_de:
            row = rules[j]  # rows by e', columns by e
            for i, mu_e in active_e:
                strength = mu_e if mu_e < mu_de else mu_de  # AND = min
                k = row[i]
                if strength > clips[k]:
                    clips[k] = strength  # aggregation = max
        crisp[out] = centroid(clips[0], clips[1], clips[2])
    return GainCorrection(crisp[0], crisp[1], crisp[2])
