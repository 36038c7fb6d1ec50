"""Metrics and plots of runs."""

from cobot_uk.analysis.metrics import (
    StepMetrics,
    TrackingMetrics,
    metrics_document,
    step_metrics,
    tracking_metrics,
)

PLOT_FILES = (
    "tracking.png",
    "error.png",
    "current.png",
)  # what plots.plot_all writes (after prefix)

__all__ = [
    "PLOT_FILES",
    "StepMetrics",
    "TrackingMetrics",
    "metrics_document",
    "step_metrics",
    "tracking_metrics",
]
