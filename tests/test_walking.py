"""Walking regression: the single-Nao must-show walks in full-dynamics MuJoCo through cotransport_v1."""

import math

import pytest

from benchmarks.walking import SINGLE_WALKS, walk_single


@pytest.mark.slow
@pytest.mark.parametrize("name", list(SINGLE_WALKS))
def test_single_nao_walks_to_goal(name):
    goal = SINGLE_WALKS[name]
    result = walk_single(goal, name=name)
    assert not result.fallen, f"{name}: fell at t = {result.time:.2f} s"
    assert result.qp_fallbacks == 0
    assert result.position_error < 0.03, f"{name}: final position error {result.position_error:.3f} m"
    assert result.yaw_error < math.radians(5.0), f"{name}: final yaw error {result.yaw_error:.3f} rad"


def test_replanning_mid_walk_keeps_walking_to_the_new_goal():
    import numpy as np

    from baseline.locomotion.walking import WalkingController
    from benchmarks.walking import EnvRobots, straight_trajectory

    sim = EnvRobots(1)
    obs = sim.reset()
    ctrl = WalkingController()
    ctrl.reset(obs["r1"])
    ctrl.set_trajectory(*straight_trajectory((0.6, 0.0, 0.0)))
    kept = None
    while ctrl.time < 20.0:
        if kept is None and ctrl.time >= 3.0:
            old = ctrl.plan
            here = ctrl.commanded_torso()
            goal = np.array([0.5, 0.15, 0.3])
            ctrl.set_trajectory(np.array([0.0, 6.0]), np.vstack([here, goal]))
            index = 2 + old.step_index(ctrl.time) + 1 + 2
            kept = (old.footprints[:index], ctrl.plan.footprints[:index])
        out = ctrl.step(obs["r1"])
        obs = sim.step({"r1": out.action})
        assert not sim.fallen(0), f"fell at t = {ctrl.time:.2f} s"
        if kept is not None and ctrl.done:
            break
    assert kept[0] == kept[1]  # the step in progress and the next two footprints are unchanged
    est = out.estimate.torso_planar
    assert np.hypot(est[0] - 0.5, est[1] - 0.15) < 0.03
    assert abs(est[2] - 0.3) < math.radians(5)


def test_hand_task_cuts_hand_sway():
    from baseline.locomotion.walking import WalkingOptions
    from benchmarks.hands import peak_to_peak, record

    free = peak_to_peak(record(WalkingOptions(hand_task=False), distance=0.4))
    held = peak_to_peak(record(WalkingOptions(hand_task=True, hand_feedback=1.0), distance=0.4))
    assert held < 0.2 * free


def _hands_and_torso(options, distance=0.3):
    """World x/y of the hands' midpoint and of the torso every tick of a straight walk (steady part)."""
    from benchmarks.hands import record

    run = record(options, distance=distance)
    assert not run["fallen"]
    t = run["t"]
    steady = (t >= run["walk_start"] + 1.0) & (t <= run["walk_end"] - 1.0)
    return run["hands"][steady].mean(axis=1)[:, :2], run["torso"][steady][:, :2]


def test_hands_following_the_pelvis_keep_the_sideways_stabilisation():
    import numpy as np

    from baseline.locomotion.walking import WalkingOptions

    free_h, free_t = _hands_and_torso(WalkingOptions(hand_task=False))
    held_h, held_t = _hands_and_torso(WalkingOptions(hand_task=True))
    follow_h, follow_t = _hands_and_torso(WalkingOptions(hand_task=True, hands_follow_pelvis=True))
    # Sideways (y): the sway stays out of the hands, as with the plain hand task.
    assert np.ptp(follow_h[:, 1]) < 0.5 * np.ptp(free_h[:, 1])
    # Forward (x): the hands keep their place relative to the torso better than when they are held
    # in the feet's walking frame (which stands still through each double support).
    assert np.ptp(follow_h[:, 0] - follow_t[:, 0]) < np.ptp(held_h[:, 0] - held_t[:, 0])
