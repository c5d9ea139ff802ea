"""Whole-body control: Eq. 16 tasks, Eq. 17 bounds, the strict two-level cascade, hands, PID.

Stages:
    * ``cascade.TwoLevelQP.solve``: the strict two-level cascade (level 2 keeps level 1's task
      velocities as equalities): each level's exact closed form when no bound binds, otherwise two
      persistent proxsuite QPs, warm started, status checked, with explicit fallbacks.
    * ``limits.VelocityDamper.bounds``: Eq. 17 velocity / joint-limit damper.
    * ``tasks``: CoM, frame (sole, hand, torso, chest) and coupling tasks on Pinocchio.
    * ``wbc.WholeBodyController.step``: the Nao's Eq. 16 stack for one 10 ms tick.
    * ``hands.HandStabilizer``: hand targets fixed in the planned walking frame (Sec. 4.1).
    * ``feedforward.ComplianceCompensation``: servo-sag compensation from inverse dynamics.
    * ``pid.JointPid``: the joint PID of Sec. 6.1.
    * ``_kernels``: the numba kernels of the tick (rows, Eq. 17, closed-form levels).
"""
