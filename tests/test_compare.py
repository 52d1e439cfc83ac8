"""The one paired comparison (pumactl/analysis/compare.py) and the typed verdicts that the
reproduction's claims and the tune held-out check render from it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pumactl.analysis.compare import ROUNDING, Verdict, paired


def test_pairs_with_a_nan_are_left_out_and_counted():
    a, b = np.array([1.0, 2.0, 3.0, np.nan]), np.array([2.0, 2.5, 5.0, 1.0])
    c = paired(a, b)
    assert (c.n, c.wins, c.left_out) == (3, 3, 1)
    d = np.array([-1.0, -0.5, -2.0])
    assert c.difference == pytest.approx(d.mean())
    assert c.standard_error == pytest.approx(d.std(ddof=1) / math.sqrt(3))
    assert (c.mean_a, c.mean_b) == pytest.approx((2.0, 9.5 / 3))
    assert c.verdict is Verdict.BETTER


@pytest.mark.parametrize("a, b, verdict", [
    ([1.0, 2.0, 3.0], [2.0, 3.1, 3.9], Verdict.BETTER),
    ([2.0, 3.1, 3.9], [1.0, 2.0, 3.0], Verdict.WORSE),
    ([1.0, 2.0, 3.0], [1.5, 1.5, 3.3], Verdict.UNDECIDED),          # within 2 SE
    ([1.0, 2.0, 3.0], [1.0 + 1e-15, 2.0, 3.0 - 4e-16], Verdict.SAME),  # rounding
    ([1.0], [2.0], Verdict.UNDECIDED),                               # one pair
    ([np.nan, np.inf], [1.0, 2.0], Verdict.UNDECIDED),               # no pair
])
def test_the_four_verdicts(a, b, verdict):
    assert paired(np.array(a), np.array(b)).verdict is verdict


def test_a_tiny_difference_with_a_tinier_error_is_the_same_not_better():
    # the same gains through a search's unit box: every pair differs by one rounding, so
    # the standard error is ~0 and two standard errors would call it "better"
    base = np.array([1.0, 2.0, 3.0])
    c = paired(base * (1 - 1e-15), base)
    assert c.wins == 3 and c.difference < -2 * c.standard_error
    assert abs(c.difference) <= ROUNDING * 3 and c.verdict is Verdict.SAME


def test_too_few_pairs_is_undecided_and_says_so():
    c = paired(np.array([1.0, np.nan]), np.array([2.0, 1.0]))
    assert c.n == 1 and c.too_few and math.isnan(c.standard_error)
    assert c.verdict is Verdict.UNDECIDED
    empty = paired(np.array([]), np.array([]))
    assert empty.n == 0 and empty.verdict is Verdict.UNDECIDED


def test_sides_of_different_lengths_are_refused():
    with pytest.raises(ValueError, match="differ in shape"):
        paired(np.ones(3), np.ones(4))


def test_reproduce_and_tune_render_the_same_verdict_object():
    from pumactl.analysis.claims import Claim
    from pumactl.app import reproduce_report, tune_report

    better = paired(np.array([1.0, 2.0, 3.0]), np.array([2.0, 3.1, 3.9]))
    claim = Claim("fuzzy_smc", better, 1.0, 2.0)
    assert claim.verdict.startswith("holds")
    assert tune_report.verdict_text(better).startswith("better")
    worse = paired(np.array([2.0, 3.1, 3.9]), np.array([1.0, 2.0, 3.0]))
    assert Claim("x", worse, 1.0, 2.0).verdict.startswith("does not hold")
    same = paired(np.array([1.0, 2.0]), np.array([1.0, 2.0]))
    assert tune_report.verdict_text(same).startswith("the same")
    assert "the same error" in Claim("x", same, 1.0, 1.0).verdict
    lines = reproduce_report.claim_lines([claim])
    assert lines[0].startswith("- **fuzzy_smc** against boundary-layer SMC, paired over 3")
