"""Pareto fronts: non-dominated points and the best value at a matched level."""

import math

import numpy as np

from cobot_uk.analysis.pareto import best_at, non_dominated


def test_non_dominated_keeps_exactly_the_front():
    pts = np.array([[1.0, 5.0], [2.0, 2.0], [3.0, 3.0], [5.0, 1.0], [2.0, 2.0], [np.nan, 0.0]])
    idx = non_dominated(pts)
    assert sorted(idx.tolist()) == [0, 1, 3]  # (3, 3) dominated by (2, 2); duplicate and nan out
    rng = np.random.default_rng(0)
    cloud = rng.uniform(size=(200, 3))
    front = cloud[non_dominated(cloud)]
    for p in cloud:  # every point is on the front or dominated by a front point
        on = np.any(np.all(front == p, axis=1))
        dominated = np.any(np.all(front <= p, axis=1) & np.any(front < p, axis=1))
        assert on or dominated
    for p in front:  # no front point dominates another
        assert not np.any(np.all(front <= p, axis=1) & np.any(front < p, axis=1))


def test_best_at_a_matched_level():
    front = np.array([[1.0, 100.0], [2.0, 10.0], [4.0, 1.0]])  # (error, TV)
    assert best_at(front, 10.0) == 2.0  # least error with TV <= 10
    assert best_at(front, 9.9) == 4.0
    assert math.isnan(best_at(front, 0.5))  # nothing that smooth
    assert best_at(front, 2.0, given=0, best=1) == 10.0  # least TV with error <= 2
