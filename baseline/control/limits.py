"""Joint velocity bounds with the joint-limit damper of Eq. 17 (Faverjon and Tournassoud, 1987).

Within the interference distance ``rho_i`` of a joint limit the admissible velocity towards it
shrinks linearly and reaches zero ``rho_s`` away from the limit, so that an integrated trajectory
stays in ``[q^- + rho_s, q^+ - rho_s]``. When a joint is already closer than ``rho_s`` the bound
becomes a velocity away from the limit (the damper pushes it back out).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from baseline.errors import OptionsError


class VelocityBounds(NamedTuple):
    """Box ``lower <= qdot <= upper`` on the joint velocities [rad/s]."""

    lower: np.ndarray
    upper: np.ndarray


@dataclass(frozen=True)
class DamperOptions:
    """Options of :class:`VelocityDamper`.

    Attributes:
        rho_i: interference distance [rad].
        rho_s: safety margin kept from every limit [rad]; ``0 <= rho_s < rho_i``.
    """

    rho_i: float = 0.15
    rho_s: float = 0.03

    def __post_init__(self) -> None:
        if not 0.0 <= self.rho_s < self.rho_i:
            raise OptionsError(
                f"DamperOptions needs 0 <= rho_s < rho_i, got rho_s={self.rho_s}, rho_i={self.rho_i}"
            )


class VelocityDamper:
    """Eq. 17: velocity bounds that also keep the joints ``rho_s`` away from their limits.

    Args:
        q_min: lower joint limits (n,) [rad].
        q_max: upper joint limits (n,) [rad].
        qdot_max: velocity limits (n,) [rad/s], positive; the lower velocity limit is ``-qdot_max``.
        options: damper options; defaults to :class:`DamperOptions`.
    """

    def __init__(
        self,
        q_min: np.ndarray,
        q_max: np.ndarray,
        qdot_max: np.ndarray,
        options: DamperOptions | None = None,
    ) -> None:
        self.options = options if options is not None else DamperOptions()
        self.q_min = np.asarray(q_min, dtype=float)
        self.q_max = np.asarray(q_max, dtype=float)
        self.qdot_max = np.asarray(qdot_max, dtype=float)
        if not (self.q_min.shape == self.q_max.shape == self.qdot_max.shape and self.q_min.ndim == 1):
            raise OptionsError("q_min, q_max and qdot_max must be 1-D arrays of one length")
        if np.any(self.qdot_max <= 0.0):
            raise OptionsError("every velocity limit qdot_max must be > 0")
        too_narrow = self.q_max - self.q_min <= 2.0 * self.options.rho_s
        if np.any(too_narrow):
            raise OptionsError(
                f"joint ranges of indices {np.flatnonzero(too_narrow).tolist()} are narrower than "
                f"2 rho_s = {2 * self.options.rho_s}"
            )

    def bounds(self, q: np.ndarray) -> VelocityBounds:
        """Eq. 17 at the joint configuration ``q`` (n,) [rad]."""
        o = self.options
        q = np.asarray(q, dtype=float)
        upper = self.qdot_max.copy()
        lower = -self.qdot_max.copy()
        scale = 1.0 / (o.rho_i - o.rho_s)
        d_up = self.q_max - q
        d_lo = q - self.q_min
        near_up = d_up <= o.rho_i
        near_lo = d_lo <= o.rho_i
        upper[near_up] = self.qdot_max[near_up] * (d_up[near_up] - o.rho_s) * scale
        lower[near_lo] = -self.qdot_max[near_lo] * (d_lo[near_lo] - o.rho_s) * scale
        # Both bounds may cross only when a joint sits outside its margin on one side: keep a box.
        lower = np.minimum(lower, upper)
        return VelocityBounds(lower, upper)

    def discrete_bounds(self, q: np.ndarray, dt: float) -> VelocityBounds:
        """Eq. 17 tightened so that one explicit Euler step of ``dt`` [s] cannot overshoot.

        The continuous damper converges exponentially towards ``rho_s``; a step ``q + dt qdot``
        keeps that guarantee only if ``dt qdot`` does not jump past the margin, which this bound
        enforces.
        """
        o = self.options
        q = np.asarray(q, dtype=float)
        room_up = self.q_max - q - o.rho_s
        room_lo = q - self.q_min - o.rho_s
        scale = self.qdot_max / (o.rho_i - o.rho_s)
        # Eq. 17: the full velocity limit far from a limit, a linear ramp within rho_i of it.
        upper = np.minimum(self.qdot_max, scale * room_up)
        lower = -np.minimum(self.qdot_max, scale * room_lo)
        # One Euler step must not jump past the margin.
        upper = np.minimum(upper, np.maximum(room_up / dt, 0.0))
        lower = np.maximum(lower, np.minimum(-room_lo / dt, 0.0))
        return VelocityBounds(lower, np.maximum(upper, lower))
