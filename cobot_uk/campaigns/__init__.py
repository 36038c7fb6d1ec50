"""Robustness campaigns: many uncertain plants, every controller on each, resumable.

``spec`` reads a campaign (the distributions are data), ``sampling`` draws the plants,
``store`` keeps the finished runs (appended as they finish, keyed by what they ran),
``run`` runs what is missing on local processes or Ray, ``report`` summarises and plots.
"""

from cobot_uk.campaigns.sampling import PlantSample, sample_plants
from cobot_uk.campaigns.spec import CampaignSpec, Distribution, load_campaign

__all__ = ["CampaignSpec", "Distribution", "PlantSample", "load_campaign", "sample_plants"]
