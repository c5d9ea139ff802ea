"""The paper's published figures that the benchmarks compare with (Rioux et al., IJHR 2017)."""

from __future__ import annotations

TABLE4 = {
    "reflection": {"x": (5.14e-2, 6.51e-2), "y": (-2.44e-2, 3.21e-2), "yaw": (4.10e-4, 3.43e-2)},
    "reflection+visual": {"x": (7.34e-3, 1.21e-2), "y": (-1.14e-3, 1.09e-2), "yaw": (3.81e-4, 2.03e-3)},
}
"""Table 4: the synchronisation error against motion capture, ``(mean, std)`` [m, m, rad] per axis."""
