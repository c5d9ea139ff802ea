"""The head cameras' depth sensor model: a range, quadratic noise and missing returns at edges.

A structured-light sensor (the PrimeSense Xtion the paper's Naos wore) returns nothing outside
its working range, loses returns along depth discontinuities, and its random error grows with the
square of the distance (see ``envs.fault_sets.REALISTIC_NOISE`` for the sources). The env and the
benchmarks that add depth noise to rendered frames share this one model.
"""

from __future__ import annotations

import numpy as np

NO_RETURN = 0.0
"""The depth a pixel without a return reads [m]."""


def depth_edges(depth: np.ndarray, jump: float) -> np.ndarray:
    """Pixels at a depth discontinuity: a 4-neighbour's depth differs by more than ``jump`` x own.

    Args:
        depth: planar depth (H, W) [m].
        jump: the relative step that makes an edge [-].

    Returns:
        (H, W) bool, both sides of every jump marked.
    """
    edges = np.zeros(depth.shape, dtype=bool)
    for axis in (0, 1):
        step = np.abs(np.diff(depth, axis=axis))
        head = [slice(None)] * 2
        tail = [slice(None)] * 2
        head[axis], tail[axis] = slice(0, -1), slice(1, None)
        edges[tuple(head)] |= step > jump * depth[tuple(head)]
        edges[tuple(tail)] |= step > jump * depth[tuple(tail)]
    return edges


def observed_depth(
    depth: np.ndarray,
    depth_range: tuple[float, float],
    unit_noise: np.ndarray | None = None,
    dropout: np.ndarray | None = None,
    edge_jump: float = 0.04,
) -> np.ndarray:
    """What the sensor reads of a rendered depth image.

    Noise applies to returns only: a surface beyond the range reads no return whatever the noise
    would make of it (the renderer's far plane lies hundreds of metres away, where the quadratic
    noise has a standard deviation of hundreds of metres).

    Args:
        depth: rendered planar depth (H, W) [m].
        depth_range: ``(min, max)`` valid depth [m].
        unit_noise: (H, W) noise at 1 m [m], scaled by the depth squared; None: exact depth.
        dropout: (H, W) bool, pixels that lose their return if they lie at a depth edge; None:
            no dropout.
        edge_jump: the relative step of a depth edge (:func:`depth_edges`) [-].

    Returns:
        (H, W) float32 depth [m], ``NO_RETURN`` where the sensor has none.
    """
    lo, hi = depth_range
    returned = (depth >= lo) & (depth <= hi)  # NaN: False
    if dropout is not None:
        returned &= ~(dropout & depth_edges(depth, edge_jump))
    out = np.asarray(depth, dtype=np.float32)
    if unit_noise is not None:
        out = out + unit_noise * out**2
        returned &= (out >= lo) & (out <= hi)
    return np.where(returned, out, np.float32(NO_RETURN)).astype(np.float32)
