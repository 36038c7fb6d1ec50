"""Campaigns: many closed-loop runs, in parallel."""

from cobot_uk.experiments.campaign import ENGINES, Job, JobResult, run_campaign, run_job

__all__ = ["ENGINES", "Job", "JobResult", "run_campaign", "run_job"]
