"""The documented gain rule: one search, one objective, one budget for every controller."""

from cobot_uk.tuning.objective import Objective
from cobot_uk.tuning.search import SearchResult, tune
from cobot_uk.tuning.space import SPACES, Parameter, space_for

__all__ = ["SPACES", "Objective", "Parameter", "SearchResult", "space_for", "tune"]
