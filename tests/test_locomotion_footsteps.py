import numpy as np
import pytest

from baseline.errors import OptionsError, TrajectoryError
from baseline.locomotion.footsteps import (
    LEFT,
    RIGHT,
    FootstepOptions,
    FootstepPlanner,
)
from baseline.locomotion.gait import GaitOptions, GaitTimeline
from envs.se2 import wrap_angle


def _line(goal, duration=6.0):
    times = np.array([0.0, duration])
    return times, np.array([[0.0, 0.0, 0.0], goal])


def _relative(stance, swing):
    c, s = np.cos(stance.yaw), np.sin(stance.yaw)
    dx, dy = swing.x - stance.x, swing.y - stance.y
    return c * dx + s * dy, -s * dx + c * dy, float(wrap_angle(swing.yaw - stance.yaw))


@pytest.mark.parametrize("goal", [(1.0, 0.0, 0.0), (-0.5, 0.0, 0.0), (0.0, 0.3, 0.0), (0.0, 0.0, np.pi / 2)])
def test_plan_alternates_respects_limits_and_reaches_goal(goal):
    o = FootstepOptions()
    planner = FootstepPlanner(o)
    plan = planner.plan(*_line(goal))
    fps = plan.footprints
    for prev, cur in zip(fps[2:], fps[3:], strict=False):
        assert prev.side != cur.side
    for i, cur in enumerate(plan.steps):
        stance = plan.last_of(RIGHT if cur.side == LEFT else LEFT, i + 2)
        fwd, lat, dyaw = _relative(stance, cur)
        sign = 1.0 if cur.side == LEFT else -1.0
        assert -o.max_backward - 1e-9 <= fwd <= o.max_forward + 1e-9
        assert o.min_spacing - 1e-9 <= sign * lat <= o.foot_spacing + o.max_lateral + 1e-9
        assert -o.max_turn_inward - 1e-9 <= sign * dyaw <= o.max_turn + 1e-9
    end = np.asarray(goal)
    for side in (LEFT, RIGHT):
        last = plan.last_of(side, len(fps))
        assert np.allclose(last.pose, planner.foot_under_pelvis(end, side), atol=1e-6)
    times = [fp.time for fp in plan.steps]
    assert np.allclose(np.diff(times), o.step_time)


def test_replan_keeps_next_two_footprints():
    planner = FootstepPlanner()
    plan = planner.plan(*_line((1.0, 0.0, 0.0)))
    now = plan.start_time + 3.2 * plan.step_time
    deformed_times = np.array([0.0, 3.0, 8.0])
    deformed = np.array([[0.0, 0.0, 0.0], [0.25, 0.0, 0.0], [0.8, 0.4, 0.5]])
    new = planner.replan(plan, deformed_times, deformed, now)
    kept = 2 + plan.step_index(now) + 1 + 2
    assert new.footprints[:kept] == plan.footprints[:kept]
    assert new.footprints[kept] != plan.footprints[kept]
    assert np.allclose(new.last_of(LEFT, len(new.footprints)).pose[2], 0.5)


def test_gait_timeline_phases_and_swing():
    plan = FootstepPlanner().plan(*_line((0.2, 0.0, 0.0), duration=2.0))
    timeline = GaitTimeline(plan, GaitOptions(step_height=0.02))
    t_step = plan.start_time
    ds = plan.double_support_ratio * plan.step_time
    assert timeline.state(t_step - 0.1).support == "double"
    assert timeline.state(t_step + 0.5 * ds).support == "double"
    mid = timeline.state(t_step + ds + 0.5 * (plan.step_time - ds))
    swing = plan.steps[0].side
    assert mid.support == (LEFT if swing == RIGHT else RIGHT)
    foot = mid.left if swing == LEFT else mid.right
    assert np.isclose(foot[2], 0.02)
    end = timeline.state(timeline.end_time + 0.1)
    assert end.support == "double"
    assert np.allclose(end.zmp, 0.5 * (end.left[:2] + end.right[:2]) + [0.02, 0.0])


def test_errors_name_the_problem():
    with pytest.raises(OptionsError, match="step_time"):
        FootstepOptions(step_time=0.05)
    with pytest.raises(TrajectoryError, match="strictly increasing"):
        FootstepPlanner().plan(np.array([0.0, 0.0]), np.zeros((2, 3)))


def test_lead_foot_can_be_chosen():
    planner = FootstepPlanner()
    auto = planner.plan(*_line((1.0, 0.0, 0.0)))
    assert auto.footprints[2].side == RIGHT  # straight ahead: the right foot by default
    for lead in (LEFT, RIGHT):
        plan = planner.plan(*_line((1.0, 0.0, 0.0)), lead=lead)
        assert plan.footprints[2].side == lead
        assert np.allclose(
            plan.last_of(LEFT, len(plan.footprints)).pose[:2],
            auto.last_of(LEFT, len(auto.footprints)).pose[:2],
        )
    with pytest.raises(TrajectoryError, match="lead"):
        planner.plan(*_line((1.0, 0.0, 0.0)), lead="middle")


@pytest.mark.parametrize("goal", [(0.6, 0.1, 0.3), (0.0, 0.0, 0.0)])
def test_zmp_reference_is_the_states_zmp_exactly(goal):
    plan = FootstepPlanner().plan(*_line(goal, duration=8.0))
    timeline = GaitTimeline(plan)
    dt, t0 = 0.01, -0.3
    count = int((timeline.end_time + 0.5 - t0) / dt)
    ref = timeline.zmp_reference(t0, count, dt)
    states = np.array([timeline.state(t0 + i * dt).zmp for i in range(count)])
    np.testing.assert_array_equal(ref, states)  # bit for bit: the controllers' outcomes depend on it
    # Independently of the code: in single support the ZMP sits on the stance sole, zmp_forward
    # ahead of its frame and zmp_inset towards the other foot.
    o = timeline.options
    for i in range(count):
        g = timeline.state(t0 + i * dt)
        if g.support in (LEFT, RIGHT):
            sole = g.left if g.support == LEFT else g.right
            inward = -1.0 if g.support == LEFT else 1.0
            c, s = np.cos(sole[3]), np.sin(sole[3])
            local = np.array([o.zmp_forward, inward * o.zmp_inset])
            expected = sole[:2] + np.array([c * local[0] - s * local[1], s * local[0] + c * local[1]])
            np.testing.assert_allclose(ref[i], expected, atol=1e-12)
