"""The pair's perception stage: visual odometry and fusion per robot, visual feedback, the map.

Each head frame feeds the robot's visual odometry (the partner and the table masked out) and its
odometry fusion (Eqs. 6-7), robot 1's visual feedback of robot 2 (Sec. 4.3), and the one occupancy
grid of both cameras (Sec. 3.1) at the pair's estimated poses. Between frames the fusion runs on
the encoders alone.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from baseline.kinematics import chest_in_world
from baseline.perception.fusion import OdometryFusion
from baseline.perception.mapping import median_depth, pair_footprints, pair_pixel_mask
from baseline.perception.visual_odometry import VisualOdometry
from baseline.policy.options import ScriptedPolicyOptions
from baseline.policy.pair_estimate import PairEstimate
from baseline.policy.pair_map import PairMap
from baseline.policy.status import AGENTS, PolicyStatus
from envs.se2 import compose, inverse


class PairPerception:
    """Both robots' perception, fused into the pair's pose estimate and map.

    Args:
        options: the pipeline's options (stages ``visual_odometry``, ``fusion``, ``mapping``).
        K: the head cameras' intrinsics (3 x 3) [px].
        start: per robot, its start pose in the map frame [m, m, rad].
        map_centre: the grid's centre in the map frame [m].
        resolution: the planner's cell size [m].
    """

    def __init__(
        self,
        options: ScriptedPolicyOptions,
        K: np.ndarray,
        start: dict[str, np.ndarray],
        map_centre: np.ndarray,
        resolution: float,
    ) -> None:
        o = options
        self.options = o
        self.K = K
        self.vo = {a: VisualOdometry(K, o.stage("visual_odometry")) for a in AGENTS}
        fusion = o.stage("fusion")
        self.fusion = {a: OdometryFusion(start[a], fusion) for a in AGENTS}
        self.pair_map = PairMap(
            map_centre, o.map_size, o.stage("mapping"), resolution, o.self_margin, o.stage("inflation")
        )
        self.pair = PairEstimate(start["r2"], o.pair_estimate, o.robot2_yaw, o.vf_window)
        self.visual_feedback: Any = None

    def calibrate(self, observation: dict[str, Any], mask: np.ndarray, camera: np.ndarray) -> None:
        """Robot 1's visual feedback from its first head image (Sec. 4.3, the reference image).

        Args:
            observation: robot 1's first observation.
            mask: robot 2 in that image (the one-off background cut-out, Sec. 6.2).
            camera: robot 1's camera pose in its chest frame (4 x 4).
        """
        from baseline.perception.transforms import transform_from_pose2d
        from baseline.sync.mask import MaskBuilder
        from baseline.sync.visual_feedback import ReferencePlane, VisualFeedback

        ref = MaskBuilder().build(observation["rgb"], np.asarray(mask, dtype=bool).astype(np.int32), [1])
        depth = self.depth(observation)
        plane = ReferencePlane.fronto_parallel(float(np.median(depth[ref.mask & (depth > 0)])))
        nominal = transform_from_pose2d(self.pair.start_r2)
        opts = self.options.stage("visual_feedback")
        vf = VisualFeedback(ref, self.K, plane, camera, nominal, opts, depth)
        vf.calibrate(observation["rgb"])
        self.visual_feedback = vf

    def depth(self, obs: dict[str, Any]) -> np.ndarray:
        """The camera's depth image as the policy uses it (``depth_median_px``) [m]."""
        size = self.options.depth_median_px
        return median_depth(obs["depth"], size) if size else obs["depth"]

    def update(
        self,
        observations: dict[str, Any],
        chest: dict[str, Any],
        images: bool,
        scanning: bool,
        time: float,
        encoder_poses: dict[str, np.ndarray],
        status: PolicyStatus,
        planned_relative_yaw: Callable[[], float],
    ) -> None:
        """One tick: the fusion from the encoders, and on a fresh frame the cameras' share.

        While the heads turn (``scanning``), the frames feed the map only: the odometry rests on
        the encoders of the standing robots, and the visual odometry and feedback take up again
        from their last frames when the heads are back (their views unchanged).

        Args:
            observations: both robots' observations.
            chest: per robot, its chest kinematics from this tick's encoders.
            images: a fresh head frame arrived this tick.
            scanning: the heads are turning through a scan.
            time: the policy's time [s].
            encoder_poses: per robot, its proprioceptive odometry (x, y, yaw) [m, m, rad].
            status: updated in place (visual validity, fused poses).
            planned_relative_yaw: for :meth:`PairEstimate.poses`.
        """
        depth = {a: self.depth(observations[a]) for a in AGENTS} if images else {}
        if images:
            # The partner where the pair is now (robot 2 from the visual feedback's recent measure),
            # not only at the synchronised position: turning and bending, the partner leaves its
            # nominal place, and features on it would pull the visual odometry towards standing still.
            r1, r2 = self.pair.poses(planned_relative_yaw)
            r2_in_r1 = compose(inverse(r1), r2)
            partners = {"r1": r2_in_r1, "r2": inverse(r2_in_r1)}
        for a in AGENTS:
            visual = None
            if images and not scanning:
                margin = self.options.vo_mask_margin
                cam, height = chest[a].camera, chest[a].height
                vo_mask = pair_pixel_mask(depth[a], self.K, cam, height, partners[a], margin)
                visual = self.vo[a].update(observations[a]["rgb"], depth[a], vo_mask)
                status.visual_valid[a] = bool(visual.valid)
            fused = self.fusion[a].update(encoder_poses[a], visual, chest[a].camera)
            self.pair.fused[a] = np.array(fused.pose, dtype=float)
        if images and not scanning and self.visual_feedback is not None:
            result = self.visual_feedback.update(observations["r1"]["rgb"], chest["r1"].camera)
            self.pair.add_visual_feedback(time, result)
            status.vf_valid = bool(result.valid)
        status.fused_poses = {a: p.copy() for a, p in self.pair.fused.items()}
        if images:
            poses = dict(zip(AGENTS, self.pair.poses(planned_relative_yaw), strict=True))
            self._map(observations, chest, depth, poses)

    def _map(self, observations: dict, chest: dict, depth: dict, poses: dict) -> None:
        """Both depth images into the grid at the pair's poses, the pair itself excluded."""
        exclude = pair_footprints(poses["r1"], poses["r2"], margin=self.options.self_margin)
        for a in AGENTS:
            roll, pitch = (float(v) for v in observations[a]["torso_rp"])
            cam = chest_in_world(poses[a], roll, pitch, chest[a].height) @ chest[a].camera
            self.pair_map.mapper.update(depth[a], self.K, cam, exclude)
