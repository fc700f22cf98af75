"""Fuzzy gain tuner of the self-tuning fuzzy PID (paper Figs. 5-7, Table 1).

Inputs: the error e and its rate e', each normalised to [-3, 3] and fuzzified into seven
triangular sets NB, NM, NS, ZE, PS, PM, PB centred at -3 .. 3 (Fig. 6; the outer two are
shoulders, so an input beyond the universe is fully NB or PB). Outputs: the gain corrections
dKp, dKi, dKd on [-1, 1] with the three triangular sets N, Z, P centred at -1, 0, 1 (Fig. 7).
Inference is Mamdani (AND = min, rule aggregation = max, implication = clipping); the crisp
output is the centroid of the aggregated set, computed exactly: the aggregate is made of clipped
triangles, whose areas and moments have closed forms (:func:`centroid`), so nothing is sampled.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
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


def _neighbours(value: float) -> tuple[int, float, float]:
    """The two adjacent input sets a normalised input falls between (Fig. 6): the index
    ``low`` of the lower one and the degrees of ``low`` and ``low + 1`` (they sum to 1)."""
    x = value + INPUT_LIMIT  # 0 .. 6 inside the universe: the centre of set i is i
    if x <= 0.0:
        return 0, 1.0, 0.0
    if x >= 6.0:
        return 5, 0.0, 1.0
    low = int(x)  # floor, x > 0
    if low > 5:
        low = 5
    upper = x - low
    return low, 1.0 - upper, upper


def fuzzify(value: float) -> tuple[tuple[int, float], ...]:
    """Memberships of a normalised input in NB .. PB (Fig. 6), as (set index, degree) pairs.

    The triangles overlap pairwise, so at most two sets are active and their degrees sum to 1.
    """
    low, mu_low, mu_high = _neighbours(value)
    return tuple((index, mu) for index, mu in ((low, mu_low), (low + 1, mu_high)) if mu > 0.0)


def input_membership(set_index: int, value: float) -> float:
    """Degree of membership of a normalised input in one input set (Fig. 6)."""
    x = min(max(value, -INPUT_LIMIT), INPUT_LIMIT)
    return max(0.0, 1.0 - abs(x - (set_index - INPUT_LIMIT)))


def output_membership(set_index: int, z: float) -> float:
    """Degree of membership of z in N, Z or P (Fig. 7), triangles centred at -1, 0, 1 on [-1, 1]."""
    if z < -1.0 or z > 1.0:
        return 0.0
    return max(0.0, 1.0 - abs(z - (set_index - 1)))


def centroid(clip_n: float, clip_z: float, clip_p: float) -> float:
    """Exact centroid of max(min(a_N, N), min(a_Z, Z), min(a_P, P)) over [-1, 1].

    N and P never overlap, so each half of [-1, 1] holds Z's edge and one outer set, and
    max(f, g) = f + g - min(f, g) splits it into clipped triangles with closed-form integrals:
    Z's edge min(a_Z, 1 - |z|): area a_Z - a_Z^2 / 2 on each side (its moments cancel);
    the outer set min(a, |z|): area a - a^2 / 2, moment +-(a / 2 - a^3 / 6);
    their overlap min(k, |z|, 1 - |z|) with k = min(a_Z, a, 1/2): area k (1 - k), symmetric
    about |z| = 1/2 (moment +-area / 2).
    """
    k_p = clip_z if clip_z < clip_p else clip_p
    if k_p > 0.5:
        k_p = 0.5
    k_n = clip_z if clip_z < clip_n else clip_n
    if k_n > 0.5:
        k_n = 0.5
    overlap_p, overlap_n = k_p * (1.0 - k_p), k_n * (1.0 - k_n)
    area = (2.0 * clip_z - clip_z * clip_z + clip_p - 0.5 * clip_p * clip_p + clip_n - 0.5 * clip_n * clip_n
            - overlap_p - overlap_n)
    moment = (0.5 * clip_p - clip_p * clip_p * clip_p / 6.0) - (0.5 * clip_n - clip_n * clip_n * clip_n / 6.0) \
        - 0.5 * (overlap_p - overlap_n)
    return moment / area if area > 0.0 else 0.0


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
    return GainCorrection(*gain_tuner(outputs)(e, e_dot))


@functools.lru_cache(maxsize=8)
def gain_tuner(outputs: tuple[bool, bool, bool] = (True, True, True)) -> Callable[[float, float], list[float]]:
    """:func:`infer` for one selection of outputs, as ``tune(e, e_dot) -> [dKp, dKi, dKd]``
    (each PID loop holds one: it runs at every control step)."""
    # Table 1's cells as the tuner reads them: for e' in set j and e in set i, the output sets
    # of the four rules that can fire, (j, i), (j, i + 1), (j + 1, i), (j + 1, i + 1), for each
    # selected output (looked up once per step instead of four times per output).
    tables = tuple(_RULE_TABLES[out] for out in range(3) if outputs[out])
    selected = tuple(out for out in range(3) if outputs[out])
    cells = tuple(
        tuple(
            tuple((out, rules[j][i], rules[j][i + 1], rules[j + 1][i], rules[j + 1][i + 1])
                  for out, rules in zip(selected, tables))
            for i in range(6)
        )
        for j in range(6)
    )

    def tune(e: float, e_dot: float) -> list[float]:
        # The four rules that can fire: e in sets i, i + 1 and e' in sets j, j + 1 (a rule
        # whose strength is 0 changes no clip).
        i, e_low, e_high = _neighbours(e)
        j, de_low, de_high = _neighbours(e_dot)
        s00 = e_low if e_low < de_low else de_low  # AND = min
        s10 = e_high if e_high < de_low else de_low
        s01 = e_low if e_low < de_high else de_high
        s11 = e_high if e_high < de_high else de_high
        crisp = [0.0, 0.0, 0.0]
        for out, k00, k10, k01, k11 in cells[j][i]:
            clips = [0.0, 0.0, 0.0]  # N, Z, P; aggregation = max
            clips[k00] = s00  # the first rule: every clip is still 0, s00 >= 0
            if s10 > clips[k10]:
                clips[k10] = s10
            if s01 > clips[k01]:
                clips[k01] = s01
            if s11 > clips[k11]:
                clips[k11] = s11
            crisp[out] = centroid(clips[0], clips[1], clips[2])
        return crisp

    return tune
