"""Tests of the metrics (docs/interfaces.md) on hand-made traces with known answers."""

import numpy as np
import pytest

from tractor_sil.analyse.metrics import Trace, compute_metrics, distance_to_polyline


def make_trace(t, x, y, ref_x, ref_y, path):
    t = np.asarray(t, dtype=float)
    empty = np.zeros(0)
    return Trace(t=t, x=np.asarray(x, float), y=np.asarray(y, float), yaw=np.zeros_like(t), ref_t=t.copy(),
                 ref_x=np.asarray(ref_x, float), ref_y=np.asarray(ref_y, float), path=np.asarray(path, float),
                 steer_angle_t=empty, steer_angle=empty, steer_cmd=empty)


def test_distance_to_polyline():
    polyline = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0]])
    points = np.array([[5.0, 2.0], [12.0, 5.0], [-3.0, -4.0], [10.0, 10.0], [11.0, -1.0]])
    assert distance_to_polyline(points, polyline) == pytest.approx([2.0, 2.0, 5.0, 0.0, np.sqrt(2.0)])


def test_path_and_time_error_with_the_first_10_s_left_out():
    t = np.arange(0.0, 20.0, 0.5)
    x = t.copy()
    y = np.where(t < 10.0, 3.0, 0.5)  # 3 m off the path for 10 s, then 0.5 m
    trace = make_trace(t, x, y, ref_x=x + 1.0, ref_y=np.zeros_like(t), path=[[0.0, 0.0], [100.0, 0.0]])
    metrics = compute_metrics(trace, goal=(100.0, 0.0))
    assert metrics["path_error"]["max"] == pytest.approx(3.0)
    assert metrics["path_error"]["max_after_10s"] == pytest.approx(0.5)
    assert metrics["path_error"]["rms_after_10s"] == pytest.approx(0.5)
    assert metrics["time_error"]["max"] == pytest.approx(np.hypot(1.0, 3.0))
    assert metrics["time_error"]["max_after_10s"] == pytest.approx(np.hypot(1.0, 0.5))
    assert metrics["max_abs_x_error"] == pytest.approx(1.0) and metrics["max_abs_y_error"] == pytest.approx(3.0)
    assert metrics["reached_goal"] is False and metrics["time_to_goal_s"] is None


def test_goal_reached_and_time_to_goal():
    t = np.arange(0.0, 10.0, 1.0)
    x = np.minimum(t, 5.0)
    trace = make_trace(t, x, np.zeros_like(t), x, np.zeros_like(t), [[0.0, 0.0], [5.0, 0.0]])
    metrics = compute_metrics(trace)
    assert metrics["reached_goal"] is True
    assert metrics["time_to_goal_s"] == pytest.approx(5.0)  # first sample within 0.5 m: x = 5 at t = 5


def brute_force_distance(points, polyline):
    """The reference: every point against every segment (O(points x segments))."""
    start, delta = polyline[:-1], np.diff(polyline, axis=0)
    length2 = np.maximum(np.einsum("ij,ij->i", delta, delta), 1e-300)
    rel = points[:, None, :] - start[None, :, :]
    u = np.clip(np.einsum("mnk,nk->mn", rel, delta) / length2, 0.0, 1.0)
    nearest = start[None, :, :] + u[:, :, None] * delta[None, :, :]
    return np.sqrt(((points[:, None, :] - nearest) ** 2).sum(-1)).min(1)


@pytest.mark.parametrize("seed", range(8))
def test_distance_to_polyline_matches_the_brute_force_on_random_paths(seed):
    rng = np.random.default_rng(seed)
    polyline = np.cumsum(rng.normal(0.0, 5.0, size=(rng.integers(2, 300), 2)), axis=0)
    polyline[rng.integers(0, len(polyline))] = polyline[0]  # a repeated vertex, a closed loop
    points = rng.uniform(polyline.min() - 10.0, polyline.max() + 10.0, size=(500, 2))
    assert distance_to_polyline(points, polyline) == pytest.approx(brute_force_distance(points, polyline), abs=1e-9)


def test_distance_to_polyline_keeps_non_finite_points_as_nan():
    got = distance_to_polyline(np.array([[np.nan, 0.0], [1.0, 1.0]]), np.array([[0.0, 0.0], [2.0, 0.0]]))
    assert np.isnan(got[0]) and got[1] == pytest.approx(1.0)
