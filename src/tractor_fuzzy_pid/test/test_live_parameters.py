"""Live parameter changes and engage / disengage of the controller logic, without ROS."""

import math

import pytest

from tractor_common.errors import ConfigError
from tractor_common.params import defaults
from tractor_common.samples import OdometrySample, ReferenceSample
from tractor_fuzzy_pid.controller_logic import PARAMETERS, ControllerConfig, ControllerLogic
from tractor_fuzzy_pid.live_parameters import change_parameters, check_change, is_live

MS = 1_000_000


def make_logic(**overrides):
    values = defaults(PARAMETERS) | overrides
    return ControllerLogic(ControllerConfig.from_parameters(values), values=values)


def feed(logic, step):
    """One odometry + reference pair of a tractor that lags a reference on a curve (so that
    integrals, filters and the observer all carry state); returns the command record."""
    t = step * 20
    s = 0.02 * step
    logic.on_reference(ReferenceSample(t * MS, 5.0 * math.sin(s), 5.0 - 5.0 * math.cos(s), s, 1.0, 0.2), t * MS)
    odom = OdometrySample(t * MS, 5.0 * math.sin(s) - 0.3, 5.0 - 5.0 * math.cos(s) + 0.1, s - 0.05, 0.9, 0.18)
    return logic.answer_odometry(odom, t * MS)


def commands(logic, steps, at=None, change=None):
    out = []
    for step in range(steps):
        if step == at:
            change(logic, step)
        out.append(feed(logic, step).command)
    return out


@pytest.mark.parametrize("controller", ["paper", "improved", "stanley"])
def test_a_change_to_the_same_values_carries_the_tracker_on_exactly(controller):
    """Bumpless: integrals, derivative filters, the observer and the Smith predictor's memory
    (improved, with an actuation delay) go on as if nothing had happened."""
    options = dict(controller=controller, improved_actuation_delay=0.1, lateral_ki0=0.5, distance_ki0=0.2)
    untouched = make_logic(**options)
    if controller == "stanley":
        untouched.on_planned_path([(0.0, 0.0), (1.0, 0.5), (3.0, 2.0), (6.0, 5.0)])
    reference = commands(untouched, 120)

    def same(logic, step):
        original = logic.values["distance_kp0"]
        change_parameters(logic, {"distance_kp0": original + 1.0}, step * 20 * MS, "test")
        change_parameters(logic, {"distance_kp0": original}, step * 20 * MS, "test")

    changed = make_logic(**options)
    if controller == "stanley":
        changed.on_planned_path([(0.0, 0.0), (1.0, 0.5), (3.0, 2.0), (6.0, 5.0)])
    assert commands(changed, 120, at=60, change=same) == reference
    assert changed.parameters_revision == 2


def test_a_gain_change_takes_effect_at_the_next_step_and_only_then():
    before = commands(make_logic(), 80)
    logic = make_logic()
    after = commands(logic, 80, at=40, change=lambda lg, step: change_parameters(lg, {"distance_kp0": 1.5}, 0, "test"))
    assert after[:40] == before[:40]
    assert after[40].drive != before[40].drive  # the very next step uses the new gain
    assert logic.tracker.distance_pid.params.kp0 == 1.5 and logic.config.distance_loop.kp0 == 1.5
    record = feed(logic, 80)
    assert record.parameters_revision == 1
    assert logic.status(0).values["parameters_revision"] == 1


def test_a_change_returns_the_revision_the_bag_records():
    logic = make_logic()
    extras = change_parameters(logic, {"heading_kp0": 5, "odom_timeout": 0.5}, 123, "test")
    assert extras == {"parameters_revision": 1, "changed": {"heading_kp0": 5.0, "odom_timeout": 0.5}, "effective_ns": 123}
    assert isinstance(logic.values["heading_kp0"], float)  # an integer, converted as from the file
    assert logic._odom_timeout_ns == 500 * MS  # the watchdog uses the new timeout


@pytest.mark.parametrize(("changes", "message"), [
    ({"controller": "improved"}, "parameter 'controller' cannot change while the controller runs: the controller mode is chosen at start-up"),
    ({"wheelbase": 2.5}, "parameter 'wheelbase' cannot change while the controller runs: it is the tractor's, shared with dynamics_node and planner_node"),
    ({"control_rate": 25.0}, "parameter 'control_rate' cannot change while the controller runs: the watchdog timer's rate is set at start-up"),
    ({"engage_on_start": False}, "engage or disengage with the /tractor/controller/engage service"),
    ({"distance_kp0": -1.0}, r"parameter 'distance_kp0': expected a number in [0, 1e+06] 1/s, got -1.0"),
    ({"heading_error_range": 0.0}, r"parameter 'heading_error_range': expected a number in (0, 1e+06] rad, got 0.0"),
    ({"use_fuzzy": "yes"}, "parameter 'use_fuzzy': expected a boolean, got 'yes'"),
    ({"distance_kp": 1.0}, "unknown parameter 'distance_kp'; did you mean 'distance_kp0'?"),
])
def test_a_refused_change_says_why_and_changes_nothing(changes, message):
    logic = make_logic()
    tracker, values = logic.tracker, dict(logic.values)
    with pytest.raises(ConfigError) as refused:
        change_parameters(logic, changes, 0, "node 'controller_node'")
    assert str(refused.value).startswith("node 'controller_node': ")
    assert message in str(refused.value)
    assert logic.tracker is tracker and logic.values == values and logic.parameters_revision == 0


def test_gains_limits_and_timeouts_are_live_the_mode_and_geometry_are_not():
    assert all(is_live(name) for name in ("distance_kp0", "lateral_ki0", "improved_actuation_delay", "baseline_stanley_gain",
                                          "use_fuzzy", "near_radius", "odom_timeout", "reference_timeout"))
    assert not any(is_live(name) for name in ("controller", "control_rate", "status_rate", "wheelbase", "max_steer_angle",
                                              "max_steer_rate", "engage_on_start", "no_such_parameter"))
    assert check_change(defaults(PARAMETERS), {}, "x") == defaults(PARAMETERS)


def test_disengaged_the_controller_sends_zero_commands_and_says_so_until_engaged():
    logic = make_logic(engage_on_start=False)
    assert logic.status(0).values["mode"] == "disengaged" and logic.status(0).level == "ok"
    records = [feed(logic, step) for step in range(10)]
    assert all(r.command == (0.0, 0.0) and not r.engaged for r in records)
    assert "disengaged" in logic.status(0).message
    assert logic.engage(True) and not logic.engage(True)  # a second call changes nothing
    tracking = [feed(logic, step) for step in range(10, 20)]
    assert all(r.engaged for r in tracking) and tracking[0].command.drive != 0.0
    assert logic.mode == "tracking"
    assert logic.engage(False)
    stopped = feed(logic, 20)
    assert stopped.command == (0.0, 0.0) and not stopped.engaged
    assert logic.status(0).values["mode"] == "disengaged" and logic.stale_events == 0


def test_an_engagement_starts_the_tracker_afresh():
    """Engaged at step 10 after a disengaged start: the commands are those of a controller that
    saw its first inputs at step 10 (nothing wound up while disengaged)."""
    late = make_logic(engage_on_start=False)
    for step in range(10):
        feed(late, step)
    late.engage(True)
    fresh = make_logic()
    assert [feed(late, s).command for s in range(10, 30)] == [feed(fresh, s).command for s in range(10, 30)]


def _attributes(obj, prefix=""):
    """Every attribute of a tracker and of its parts with parameters (PID loops, observer)."""
    for name, value in vars(obj).items():
        if hasattr(value, "reset") and hasattr(value, "params"):
            yield from _attributes(value, f"{prefix}{name}.")
        else:
            yield f"{prefix}{name}", value


def _other_value(spec):
    if isinstance(spec.default, bool):
        return not spec.default
    return min(spec.default * 1.5 + 0.1, spec.max_value)


@pytest.mark.parametrize("controller", ["paper", "improved", "pure_pursuit", "stanley"])
def test_a_retuned_tracker_has_every_parameter_of_the_new_values(controller):
    """Whatever a tracker derives from its parameters (an attribute that differs between a
    tracker of the old and one of the new values) is the new tracker's after a live change:
    a new parameter-derived attribute the state carry-over would keep stale fails here."""
    from tractor_fuzzy_pid.controller_logic import build_tracker

    logic = make_logic(controller=controller)
    for step in range(20):
        feed(logic, step)
    changes = {spec.name: _other_value(spec) for spec in PARAMETERS if is_live(spec.name)}
    old = dict(_attributes(build_tracker(logic.config)))
    change_parameters(logic, changes, 0, "test")
    new = dict(_attributes(build_tracker(logic.config)))
    derived = [name for name in new if old.get(name) != new[name]]
    assert derived  # the change did reach the tracker's parameters
    retuned = dict(_attributes(logic.tracker))
    for name in derived:
        assert retuned[name] == new[name], name


def test_setting_a_parameter_to_the_value_it_has_changes_nothing_even_one_that_is_not_live():
    """``ros2 param load`` of a dump sets every parameter: the unchanged ones pass."""
    logic = make_logic()
    tracker = logic.tracker
    assert change_parameters(logic, {"controller": "paper", "wheelbase": 2, "distance_kp0": 0.6}, 0, "test") is None
    assert logic.tracker is tracker and logic.parameters_revision == 0
    extras = change_parameters(logic, {"controller": "paper", "distance_kp0": 0.7}, 5, "test")
    assert extras == {"parameters_revision": 1, "changed": {"distance_kp0": 0.7}, "effective_ns": 5}
