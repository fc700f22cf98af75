"""Curved swaths: the smoothed reference within the tractor's limits, exact offsets, the turns
between curved swaths, and a small curved field planned inside its boundary."""

import math

import numpy as np
import pytest
from shapely.geometry import LineString, Polygon

from tractor_path_planner.curved_plan import plan_curved, turn_between, working_limits
from tractor_path_planner.curved_swaths import boundary_edges, lateral, offset_pieces, reference_edge, smooth_reference
from tractor_path_planner.field_file import Field, FieldError
from tractor_path_planner.field_plan import PlanOptions, outside
from tractor_path_planner.segments import chain
from tractor_path_planner.timed_path import TimedPath
from tractor_path_planner.turns import TurnLimits, end_pose

LIMITS = TurnLimits.for_tractor(2.0, math.radians(35.0), 1.0, 1.0)
WORK = working_limits(LIMITS, 2.0)


def arc_field(radius: float = 80.0, half_chord: float = 30.0, depth: float = 25.0, vertices: int = 12) -> Field:
    """A field whose north edge is an arc of ``radius`` sampled at ``vertices`` points."""
    cy = -math.sqrt(radius * radius - half_chord * half_chord)
    a0 = math.atan2(-cy, half_chord)
    arc = [(half_chord + radius * math.cos(a0 + (math.pi - 2 * a0) * k / (vertices - 1)),
            cy + radius * math.sin(a0 + (math.pi - 2 * a0) * k / (vertices - 1))) for k in range(vertices)]
    points = [(0.0, -depth), (2 * half_chord, -depth)] + [(2 * half_chord, 0.0)] + arc[1:-1] + [(0.0, 0.0)]
    return Field("arc", Polygon(points), (), None, "<arc field>")


def test_the_longest_curved_edge_is_the_arc_and_edges_are_numbered():
    field = arc_field()
    edges = boundary_edges(field)
    assert [len(e.coords) for e in edges].count(12) == 1 and len(edges) == 4
    edge, name = reference_edge(field, "longest-curved")
    assert len(edge.coords) == 12 and "12 vertices" in name
    assert reference_edge(field, "edge:0")[0].equals(edges[0])
    with pytest.raises(FieldError, match="edge:N with N in 0..3"):
        reference_edge(field, "edge:9")


def test_smoothing_recovers_the_arc_within_the_limits_at_working_speed():
    field = arc_field()
    edge, _ = reference_edge(field, "longest-curved")
    smooth = smooth_reference(edge, WORK.kappa_max, WORK.sharpness, 50.0)
    kappa = np.asarray(smooth.kappa)
    rate = np.abs(np.diff(kappa)) / np.diff(smooth.knots)
    assert np.abs(kappa).max() <= WORK.kappa_max and rate.max() <= WORK.sharpness * (1 + 1e-9)
    # along the arc's middle the curvature is the arc's: the triangles sum to a constant
    middle = smooth.kappa_at(np.array([0.5 * smooth.length]))[0]
    assert abs(middle) == pytest.approx(1.0 / 80.0, rel=0.02)
    # continuous heading: the chain's segments join (TimedPath checks it) and it stays near the edge
    TimedPath(smooth.segments(), 0.5)
    assert np.abs(lateral(smooth, np.asarray(edge.coords))).max() < 0.1


def test_a_polyline_corner_is_spread_until_its_curvature_rate_fits():
    corner = LineString([(0.0, 0.0), (50.0, 0.0), (50.0 + 50.0 * math.cos(0.4), 50.0 * math.sin(0.4))])
    smooth = smooth_reference(corner, WORK.kappa_max, WORK.sharpness, 20.0)
    rate = np.abs(np.diff(smooth.kappa)) / np.diff(smooth.knots)
    assert rate.max() <= WORK.sharpness * (1 + 1e-9)
    assert smooth.segments()[-1].end()[2] == pytest.approx(0.4, abs=1e-9)  # it turns by the corner's deflection


@pytest.mark.parametrize("offset", [3.0, 20.0, 45.0, -10.0])
def test_swaths_are_exact_offsets_of_the_smoothed_reference(offset):
    edge, _ = reference_edge(arc_field(radius=80.0, vertices=10), "longest-curved")
    smooth = smooth_reference(edge, WORK.kappa_max, WORK.sharpness, 40.0)
    s0, s1 = 10.0, smooth.length - 10.0
    start, pieces = offset_pieces(smooth, offset, s0, s1)
    segments = chain("swath", 0, start, pieces, 2.0)
    points = np.concatenate([s.sample(0.5)[:, :2] for s in segments])
    # lateral() measures against the reference's 0.5 m chords: within 0.4 mm of the curve here
    assert np.abs(lateral(smooth, points) - offset).max() < 1e-3
    end = smooth.stations(np.array([s1]))[0]
    assert segments[-1].end()[2] == pytest.approx(end[2], abs=1e-9)  # the heading never drifts


@pytest.mark.parametrize("end", [(3.0, 5.9, math.pi + 0.05), (-2.0, -5.9, math.pi - 0.08), (0.5, 12.0, math.pi)])
def test_a_turn_between_skewed_swath_ends_lands_exactly(end):
    pieces, kind = turn_between((0.0, 0.0, 0.0), end, LIMITS)
    x, y, yaw = end_pose(pieces)
    assert (x, y) == pytest.approx(end[:2], abs=1e-8)
    assert math.remainder(yaw - end[2], math.tau) == pytest.approx(0.0, abs=1e-8)
    segments = chain("turn", 0, (0.0, 0.0, 0.0), pieces, 1.0)
    for a, b in zip(segments, segments[1:]):
        assert a.k1 == pytest.approx(b.k0, abs=1e-12)  # continuous curvature
    assert max(max(abs(s.k0), abs(s.k1)) for s in segments) <= LIMITS.kappa_max + 1e-12
    assert max(abs(s.sharpness) for s in segments) <= LIMITS.sharpness * (1 + 1e-9)


def test_a_small_curved_field_plans_inside_with_parallel_swaths():
    field = arc_field(depth=40.0)
    edge, name = reference_edge(field, "longest-curved")
    plan = plan_curved(field, PlanOptions(), LIMITS, edge, name)
    assert len(plan.swaths) >= 5 and plan.n_turns == len(plan.swaths) - 1
    assert not outside(field, plan.manoeuvres, PlanOptions().clearance_m)
    swath = [s for s in plan.segments if s.kind == "swath"]
    assert max(max(abs(s.k0), abs(s.k1)) for s in swath) <= WORK.kappa_max
    assert max(abs(s.sharpness) for s in swath) <= WORK.sharpness * (1 + 1e-6)
    offsets = [plan.curved.offsets[k] for k in range(len(plan.curved.offsets)) if plan.curved.pieces[k]]
    assert np.diff(offsets) == pytest.approx(PlanOptions().spacing, abs=1e-9)
    assert plan.path.duration > 0.0  # one timed path: every segment joins the next


def test_curved_swaths_refuse_what_they_do_not_plan():
    field = arc_field()
    edge, _ = reference_edge(field, "longest-curved")
    pond = Field("pond", field.boundary, (Polygon([(25, -10), (35, -10), (35, -5), (25, -5)]),), None, "<pond>")
    with pytest.raises(FieldError, match="obstacles are not planned with curved swaths"):
        plan_curved(pond, PlanOptions(), LIMITS, edge)
    with pytest.raises(FieldError, match="forward only"):
        plan_curved(field, PlanOptions(allow_reverse=True), LIMITS, edge)
