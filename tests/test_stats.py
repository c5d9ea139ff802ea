"""benchmarks.stats: Wilson intervals and exact McNemar tests against first-principles derivations."""

import math
import statistics
from fractions import Fraction
from statistics import NormalDist

import pytest

from benchmarks.stats import Interval, PairedTable, mcnemar_exact, paired_table, quantile, wilson_interval


def _z(confidence):
    return NormalDist().inv_cdf(0.5 + confidence / 2)


def _wilson_by_quadratic(k, n, confidence):
    # The Wilson interval is the set of proportions pi not rejected by the score test,
    # (k/n - pi)^2 <= z^2 pi (1 - pi) / n; its bounds are the roots of
    # (n + z^2) pi^2 - (2k + z^2) pi + k^2 / n = 0.
    z2 = _z(confidence) ** 2
    a, b, c = n + z2, -(2 * k + z2), k * k / n
    root = math.sqrt(b * b - 4 * a * c)
    return (-b - root) / (2 * a), (-b + root) / (2 * a)


@pytest.mark.parametrize("k, n", [(0, 10), (10, 10), (5, 10), (1, 3), (81, 263), (37, 50)])
@pytest.mark.parametrize("confidence", [0.95, 0.9, 0.99])
def test_wilson_bounds_are_the_roots_of_the_score_test_quadratic(k, n, confidence):
    low, high = wilson_interval(k, n, confidence)
    expected_low, expected_high = _wilson_by_quadratic(k, n, confidence)
    assert low == pytest.approx(expected_low, abs=1e-12)
    assert high == pytest.approx(expected_high, abs=1e-12)


def test_wilson_at_no_success_and_all_successes_has_closed_form_bounds():
    n, z2 = 10, _z(0.95) ** 2
    # With k = 0 the quadratic's roots are 0 and z^2 / (n + z^2); with k = n, n / (n + z^2) and 1.
    assert wilson_interval(0, n) == (0.0, pytest.approx(z2 / (n + z2), abs=1e-12))
    assert wilson_interval(n, n) == (pytest.approx(n / (n + z2), abs=1e-12), 1.0)


def test_wilson_of_half_successes_is_centred_on_one_half():
    low, high = wilson_interval(5, 10)
    assert (low + high) / 2 == pytest.approx(0.5, abs=1e-12)
    assert 0 < low < 0.5 < high < 1


def test_wilson_textbook_example_81_of_263():
    low, high = wilson_interval(81, 263)
    assert low == pytest.approx(0.2553, abs=5e-4)
    assert high == pytest.approx(0.3662, abs=5e-4)


@pytest.mark.parametrize("n", [1, 7, 10, 263])
def test_wilson_is_symmetric_and_contains_the_point_estimate(n):
    for k in range(n + 1):
        low, high = wilson_interval(k, n)
        mirror_low, mirror_high = wilson_interval(n - k, n)
        assert low == pytest.approx(1 - mirror_high, abs=1e-12)
        assert high == pytest.approx(1 - mirror_low, abs=1e-12)
        assert 0.0 <= low <= k / n <= high <= 1.0


def test_wilson_widens_with_the_confidence_and_narrows_with_the_episodes():
    narrow, wide = wilson_interval(7, 10, 0.8), wilson_interval(7, 10, 0.99)
    assert wide.low < narrow.low and narrow.high < wide.high
    more = wilson_interval(70, 100)
    assert more.high - more.low < wilson_interval(7, 10).high - wilson_interval(7, 10).low


def test_wilson_of_no_episodes_is_uninformative():
    assert wilson_interval(0, 0) == Interval(0.0, 1.0)
    assert isinstance(wilson_interval(3, 4), Interval)


@pytest.mark.parametrize(
    "args, words",
    [
        ((11, 10), "exceeds"),
        ((-1, 10), "successes"),
        ((1, -2), "n must"),
        ((1.0, 10), "successes"),
        ((True, 10), "bool"),
        ((1, 10, 0.0), "confidence"),
        ((1, 10, 1.0), "confidence"),
        ((1, 10, 1.5), "confidence"),
        ((0, 0, 2.0), "confidence"),
    ],
)
def test_wilson_rejects_invalid_input_naming_the_problem(args, words):
    with pytest.raises(ValueError, match=words):
        wilson_interval(*args)


def _binomial_two_sided(b, c):
    # Sums the probabilities of every outcome at least as far from n/2 as the observed one.
    n = b + c
    distance = abs(b - n / 2)
    extreme = sum(math.comb(n, i) for i in range(n + 1) if abs(i - n / 2) >= distance)
    return min(Fraction(1), Fraction(extreme, 2**n))


@pytest.mark.parametrize("b, c", [(0, 1), (0, 6), (1, 5), (2, 9), (3, 4), (10, 25), (7, 0), (40, 61)])
def test_mcnemar_exact_matches_the_binomial_sums(b, c):
    n, k = b + c, min(b, c)
    lower_tail = Fraction(sum(math.comb(n, i) for i in range(k + 1)), 2**n)
    assert mcnemar_exact(b, c) == pytest.approx(float(min(1, 2 * lower_tail)), rel=1e-15)
    assert mcnemar_exact(b, c) == pytest.approx(float(_binomial_two_sided(b, c)), rel=1e-15)
    assert mcnemar_exact(b, c) == mcnemar_exact(c, b)


def test_mcnemar_exact_special_cases():
    assert mcnemar_exact(0, 6) == 2 / 64
    assert mcnemar_exact(0, 0) == 1.0
    for b in range(1, 12):
        assert mcnemar_exact(b, b) == 1.0
    # More one-sided discordance is more significant.
    p = [mcnemar_exact(k, 20 - k) for k in range(11)]
    assert p == sorted(p) and 0 < p[0] < p[-1] == 1.0


@pytest.mark.parametrize("b, c", [(-1, 3), (3, -1), (1.5, 2), (1, None)])
def test_mcnemar_exact_rejects_invalid_counts(b, c):
    with pytest.raises(ValueError, match="[bc] must"):
        mcnemar_exact(b, c)


def test_paired_table_counts_the_four_cells():
    base = [True, True, True, False, False, True, False]
    variant = [True, False, True, True, False, False, False]
    table = paired_table(base, variant)
    both = sum(a and v for a, v in zip(base, variant, strict=True))
    base_only = sum(a and not v for a, v in zip(base, variant, strict=True))
    variant_only = sum(v and not a for a, v in zip(base, variant, strict=True))
    neither = sum(not a and not v for a, v in zip(base, variant, strict=True))
    assert table == PairedTable(
        both, base_only, variant_only, neither, mcnemar_exact(base_only, variant_only)
    )
    assert table.pairs == len(base)


def test_paired_table_of_no_pairs_and_of_unequal_lengths():
    assert paired_table([], []) == PairedTable(0, 0, 0, 0, 1.0)
    with pytest.raises(ValueError, match="length"):
        paired_table([True, False], [True])


def test_quantile_interpolates_between_order_statistics_and_skips_missing_values():
    values = [4.0, float("nan"), 1.0, None, 3.0, 2.0]
    assert quantile(values, 0.5) == pytest.approx(2.5)
    assert quantile(values, 0.0) == 1.0 and quantile(values, 1.0) == 4.0
    # Rank 0.9 * 3 = 2.7 lies 70 % of the way from the third value (3) to the fourth (4).
    assert quantile(values, 0.9) == pytest.approx(3.7)
    assert quantile([5.0, 1.0, 3.0], 0.5) == 3.0
    assert quantile([7.5], 0.9) == 7.5


def test_quantile_of_nothing_is_none_and_q_must_be_a_fraction():
    assert quantile([], 0.5) is None
    assert quantile([float("nan"), None], 0.5) is None
    with pytest.raises(ValueError, match="q must"):
        quantile([1.0], 1.5)


def test_pooled_moments_equal_the_moments_of_the_pooled_samples():
    from benchmarks.stats import pooled_moments

    groups = [[1.0, 2.0, 3.0, 4.0], [10.0, 12.0, 14.0, 16.0], [-3.0, -1.0, -2.0, 0.0]]
    pairs = [(statistics.fmean(g), statistics.pstdev(g)) for g in groups]
    pooled = pooled_moments([*pairs, (None, 1.0), (float("nan"), 0.0)])
    every = [v for g in groups for v in g]
    assert pooled.groups == 3
    assert pooled.mean == pytest.approx(statistics.fmean(every))
    assert pooled.std == pytest.approx(statistics.pstdev(every))
    assert pooled_moments([(None, None)]) is None
