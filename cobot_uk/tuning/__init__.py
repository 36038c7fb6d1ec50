"""The documented gain rule: one search, one objective, one budget for every controller."""

from cobot_uk.tuning.objective import Objective
from cobot_uk.tuning.search import SearchResult, tune
from cobot_uk.tuning.space import Parameter, space_for, spaces

__all__ = ["Objective", "Parameter", "SearchResult", "space_for", "spaces", "tune"]
