import numpy as np
import pytest

from baseline.errors import OptionsError, TrajectoryError
from baseline.locomotion.footsteps import FootstepPlanner
from baseline.locomotion.gait import GaitTimeline
from baseline.locomotion.preview import CartTable, PreviewOptions, ZmpPreviewController


def _gait_reference(dt: float) -> np.ndarray:
    """ZMP reference of a planned 1 m walk (20 % double support), with 1.5 s of standing first."""
    times = np.array([0.0, 1.5, 9.5])
    poses = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    timeline = GaitTimeline(FootstepPlanner().plan(times, poses))
    count = int(round((timeline.end_time + 2.0) / dt))
    return timeline.zmp_reference(0.0, count, dt)


def test_preview_tracks_gait_zmp_within_5mm():
    options = PreviewOptions()
    ctrl = ZmpPreviewController(options)
    ref = _gait_reference(options.dt)
    out = ctrl.run(ref)
    # The cart-table ZMP after tick k is compared with the reference of tick k + 1.
    zmp = out[:, 0] - options.com_height / options.gravity * out[:, 2]
    err = np.abs(zmp[:-1] - ref[1:])
    assert err.max() < 5e-3
    # The CoM ends at rest above the final ZMP.
    assert np.allclose(out[-1, 0], ref[-1], atol=1e-3)


def test_cart_table_matches_closed_form():
    dt, zc = 0.01, 0.26
    model = CartTable.build(dt, zc)
    x = np.array([[0.1], [0.2], [0.3]])
    jerk = 1.5
    nxt = model.A @ x + model.B * jerk
    exact_acc = 0.3 + jerk * dt
    exact_vel = 0.2 + 0.3 * dt + jerk * dt**2 / 2
    exact_pos = 0.1 + 0.2 * dt + 0.3 * dt**2 / 2 + jerk * dt**3 / 6
    assert np.allclose(nxt[:, 0], [exact_pos, exact_vel, exact_acc], atol=1e-15)
    assert np.isclose((model.C @ x)[0, 0], 0.1 - zc / 9.81 * 0.3)


def test_preview_gains_decay_within_horizon():
    ctrl = ZmpPreviewController(PreviewOptions(horizon_steps=4))
    gains = np.abs(ctrl.gain_preview)
    assert gains[int(1.0 / 0.01)] < 0.02 * gains[0]
    assert ZmpPreviewController(PreviewOptions()).options.horizon == 100


def test_preview_rejects_bad_input():
    with pytest.raises(OptionsError, match="com_height"):
        PreviewOptions(com_height=-0.2)
    ctrl = ZmpPreviewController()
    ctrl.reset(np.zeros(2))
    with pytest.raises(TrajectoryError, match=r"\(N, 2\)"):
        ctrl.step(np.zeros((10, 3)))
