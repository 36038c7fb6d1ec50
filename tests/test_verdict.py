"""Verdicts: a difference inside the margin or the seed spread is "not distinguishable"."""

import math

import pytest

from cobot_uk.paper.verdict import (
    DEPENDS,
    FLOORS,
    NO,
    TIE,
    YES,
    all_of,
    at_levels,
    decide_pair,
    greater,
    less,
)


def test_a_clear_difference_on_every_seed_decides():
    assert less("a < b", [1.0, 1.1, 0.9], [2.0, 2.2, 1.9], "deg").verdict == YES
    assert less("a < b", [2.0, 2.2, 1.9], [1.0, 1.1, 0.9], "deg").verdict == NO
    assert greater("a > b", [2.0, 2.2], [1.0, 1.1], "deg").verdict == YES


def test_a_difference_inside_the_relative_margin_is_not_distinguishable():
    # 5 % apart: inside the 10 % margin, however consistent over seeds
    assert less("a < b", [1.0, 1.0, 1.0], [1.05, 1.05, 1.05], "deg").verdict == TIE
    # 12 % apart on every seed: outside it
    assert less("a < b", [1.0, 1.0, 1.0], [1.12, 1.12, 1.12], "deg").verdict == YES


def test_seeds_that_disagree_make_it_not_distinguishable():
    """The effect is smaller than the seed-to-seed spread: one seed each way."""
    c = less("a < b", [1.0, 2.0], [2.0, 1.0], "deg")
    assert c.verdict == TIE
    assert c.x == (1.0, 2.0) and c.y == (2.0, 1.0)


def test_the_floor_is_the_resolution_of_the_measure():
    tiny = FLOORS["deg"]
    assert decide_pair(0.0, 0.5 * tiny, "deg") == TIE  # below the resolution: the same number
    assert decide_pair(0.0, 2.0 * tiny, "deg") == YES
    assert decide_pair(0.0, 0.09, "pct") == TIE and decide_pair(0.0, 0.2, "pct") == YES


def test_threshold_claims_use_the_same_rule():
    assert less("e < 0.2", [0.05, 0.1], 0.2, "deg").verdict == YES
    assert less("e < 0.2", [0.19, 0.1], 0.2, "deg").verdict == TIE  # within 10 % of the bound
    assert less("e < 0.2", [0.5, 0.6], 0.2, "deg").verdict == NO


def test_missing_and_infinite_measures():
    assert decide_pair(math.nan, 1.0, "s") == TIE  # a measure the run did not have
    assert decide_pair(1.0, math.inf, "s") == YES  # the other never settles
    assert decide_pair(math.inf, math.inf, "s") == TIE


def test_parts_combine():
    assert all_of([YES, YES]) == YES
    assert all_of([YES, TIE]) == TIE
    assert all_of([TIE, NO, YES]) == NO
    assert all_of([YES, DEPENDS, TIE]) == DEPENDS and all_of([DEPENDS, NO]) == NO


def test_levels_that_disagree_are_a_finding_not_noise():
    assert at_levels([YES, YES]) == YES and at_levels([NO, NO]) == NO
    assert at_levels([YES, NO]) == DEPENDS
    assert at_levels([YES, TIE]) == TIE
    with pytest.raises(ValueError):
        all_of([])
    with pytest.raises(ValueError, match="as many values"):
        less("x", [1.0, 2.0], [1.0, 2.0, 3.0], "deg")
