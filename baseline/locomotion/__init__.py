"""Walking: footsteps, ZMP preview control, swing feet, base estimation, the walking controller.

Stages (each an options dataclass and one obvious method):
    * ``footsteps.FootstepPlanner.plan / replan``: timed pelvis trajectory -> alternating
      footprints within the step limits; re-planning keeps the next two (Sec. 5.2).
    * ``gait.GaitTimeline.state``: support phases, quintic swing feet, ZMP reference at a time.
    * ``preview.ZmpPreviewController.step``: Kajita's cart-table preview servo (DARE gains).
    * ``estimation.BaseEstimator.update``: floating base from encoders, IMU and FSRs.
    * ``walking.WalkingController.step``: one robot's observation (+ chest sync velocities) ->
      its 25 joint targets; ``set_trajectory`` takes a pelvis trajectory in its odometry frame.
    * ``trajectories``: straight/turn primitives and the pair's per-robot pelvis paths.
"""
