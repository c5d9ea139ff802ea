"""Small exact statistics for the benchmarks' success rates: Wilson intervals and paired McNemar tests.

Pure Python (``math``, ``fractions``, ``statistics``): the formulas are closed-form, so the figures the
README quotes do not depend on a numerical library's version.
"""

from __future__ import annotations

import math
import operator
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from fractions import Fraction
from statistics import NormalDist
from typing import NamedTuple


class Interval(NamedTuple):
    """A closed interval of proportions.

    Attributes:
        low: The lower bound, in [0, 1] (a fraction, not a percentage).
        high: The upper bound, in [low, 1].
    """

    low: float
    high: float


def _count(value: object, name: str) -> int:
    """The value as a non-negative integer count; a bool, a float or a negative number raises."""
    if isinstance(value, bool):
        raise ValueError(f"{name} must be an integer count, not a bool ({value!r})")
    try:
        count = operator.index(value)  # type: ignore[arg-type]
    except TypeError:
        raise ValueError(f"{name} must be an integer count, got {value!r}") from None
    if count < 0:
        raise ValueError(f"{name} must be >= 0, got {count}")
    return count


def normal_quantile_two_sided(confidence: float) -> float:
    """The standard normal quantile z with P(-z <= Z <= z) = confidence.

    Args:
        confidence: The two-sided coverage, strictly between 0 and 1 (e.g. 0.95 gives z = 1.95996).

    Returns:
        z, dimensionless (in standard deviations).

    Raises:
        ValueError: If confidence is not strictly between 0 and 1.
    """
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be strictly between 0 and 1, got {confidence!r}")
    return NormalDist().inv_cdf(0.5 + confidence / 2.0)


def wilson_interval(successes: int, n: int, confidence: float = 0.95) -> Interval:
    """The Wilson score interval of a binomial proportion.

    With p = successes / n and z the two-sided normal quantile of ``confidence``, the interval is
    ``(p + z²/2n ± z·sqrt(p(1-p)/n + z²/4n²)) / (1 + z²/n)``; it stays inside [0, 1] and, unlike the
    Wald interval, does not collapse to a point at 0 or n successes.

    Args:
        successes: The number of successes, 0 <= successes <= n.
        n: The number of trials (episodes), >= 0; 0 trials give the uninformative interval (0, 1).
        confidence: The two-sided coverage, strictly between 0 and 1.

    Returns:
        The interval, as fractions in [0, 1].

    Raises:
        ValueError: If a count is not a non-negative integer, successes exceeds n, or confidence is
            not strictly between 0 and 1.
    """
    k = _count(successes, "successes")
    n = _count(n, "n")
    if k > n:
        raise ValueError(f"successes ({k}) exceeds n ({n})")
    z = normal_quantile_two_sided(confidence)
    if n == 0:
        return Interval(0.0, 1.0)
    p = k / n
    z2 = z * z
    denominator = 1.0 + z2 / n
    centre = (p + z2 / (2.0 * n)) / denominator
    half = z * math.sqrt(p * (1.0 - p) / n + z2 / (4.0 * n * n)) / denominator
    # The exact bounds at k = 0 and k = n are 0 and 1; rounding may leave them a few ulps off.
    low = 0.0 if k == 0 else max(0.0, centre - half)
    high = 1.0 if k == n else min(1.0, centre + half)
    return Interval(low, high)


def mcnemar_exact(b: int, c: int) -> float:
    """The exact two-sided McNemar p-value of a paired comparison.

    Under the null hypothesis (both variants succeed equally often) each of the b + c discordant
    pairs is equally likely to favour either, so min(b, c) ~ Binomial(b + c, 1/2); the two-sided
    p-value is ``min(1, 2 · P(X <= min(b, c)))``, computed with exact rational arithmetic.

    Args:
        b: Pairs where the base succeeded and the variant failed, >= 0.
        c: Pairs where the base failed and the variant succeeded, >= 0.

    Returns:
        The p-value, in (0, 1]; 1.0 when there is no discordant pair.

    Raises:
        ValueError: If b or c is not a non-negative integer.
    """
    b = _count(b, "b")
    c = _count(c, "c")
    n = b + c
    if n == 0:
        return 1.0
    tail = sum(math.comb(n, i) for i in range(min(b, c) + 1))
    return float(min(Fraction(1), Fraction(2 * tail, 2**n)))


@dataclass(frozen=True)
class PairedTable:
    """The 2x2 table of a paired comparison (same maps, seeds and faults) and its McNemar p-value.

    Attributes:
        both_success: Pairs where both the base and the variant succeeded.
        base_only: Pairs where only the base succeeded (McNemar's b).
        variant_only: Pairs where only the variant succeeded (McNemar's c).
        both_fail: Pairs where both failed.
        p_value: The exact two-sided McNemar p-value of ``base_only`` vs ``variant_only``.
    """

    both_success: int
    base_only: int
    variant_only: int
    both_fail: int
    p_value: float

    @property
    def pairs(self) -> int:
        """The number of pairs, all four cells together."""
        return self.both_success + self.base_only + self.variant_only + self.both_fail


def paired_table(base: Sequence[bool], variant: Sequence[bool]) -> PairedTable:
    """Tabulates paired outcomes: element i of both sequences is the same episode (map, seed, faults).

    Args:
        base: The base variant's successes, one per episode.
        variant: The other variant's successes, in the same episode order.

    Returns:
        The 2x2 table with its exact McNemar p-value.

    Raises:
        ValueError: If the sequences differ in length.
    """
    if len(base) != len(variant):
        raise ValueError(f"paired outcomes differ in length: {len(base)} base vs {len(variant)} variant")
    cells = [0, 0, 0, 0]  # both, base only, variant only, neither
    for a, v in zip(base, variant, strict=True):
        cells[2 * (not a) + (not v)] += 1
    both, base_only, variant_only, neither = cells
    return PairedTable(both, base_only, variant_only, neither, mcnemar_exact(base_only, variant_only))


def _finite(values: Iterable[float | None]) -> list[float]:
    """The values that are numbers and not NaN (None and NaN mark a missing measurement)."""
    return sorted(float(v) for v in values if v is not None and not math.isnan(float(v)))


def quantile(values: Iterable[float | None], q: float) -> float | None:
    """The q-quantile of the values by linear interpolation between order statistics, ignoring NaN.

    The sample quantile at rank ``q·(m-1)`` of the m sorted values (the "linear" rule, NumPy's default).

    Args:
        values: The measurements, in any unit (the result has the same unit); None and NaN are skipped.
        q: The quantile, in [0, 1] (0.5 is the median, 0.9 the 90th percentile).

    Returns:
        The quantile, or None when no value is left.

    Raises:
        ValueError: If q is outside [0, 1].
    """
    if not 0.0 <= q <= 1.0:
        raise ValueError(f"quantile q must be in [0, 1], got {q!r}")
    data = _finite(values)
    if not data:
        return None
    rank = q * (len(data) - 1)
    below = math.floor(rank)
    above = min(below + 1, len(data) - 1)
    return data[below] + (rank - below) * (data[above] - data[below])


class PooledMoments(NamedTuple):
    """The mean and standard deviation of samples pooled over groups of equal weight.

    Attributes:
        mean: The mean of the groups' means.
        std: The standard deviation of the pooled distribution (within and between groups).
        groups: How many groups entered.
    """

    mean: float
    std: float
    groups: int


def pooled_moments(groups: Iterable[tuple[float | None, float | None]]) -> PooledMoments | None:
    """Pools per-group ``(mean, std)`` pairs, each group weighted equally (an episode each).

    The pooled variance is the mean of ``std_i^2 + mean_i^2`` less the squared pooled mean: the
    spread within the groups and between their means.

    Args:
        groups: ``(mean, std)`` per group; a pair with a None or non-finite member is left out.

    Returns:
        The pooled moments, or None without a usable group.
    """
    pairs = [(float(m), float(s)) for m, s in groups
             if m is not None and s is not None and math.isfinite(m) and math.isfinite(s)]  # fmt: skip
    if not pairs:
        return None
    mean = sum(m for m, _ in pairs) / len(pairs)
    second = sum(s * s + m * m for m, s in pairs) / len(pairs)
    return PooledMoments(mean, math.sqrt(max(second - mean * mean, 0.0)), len(pairs))
