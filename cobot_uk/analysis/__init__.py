"""Metrics and plots of runs."""

from cobot_uk.analysis.metrics import (
    StepMetrics,
    TrackingMetrics,
    metrics_document,
    step_metrics,
    tracking_metrics,
)

# what plots.plot_all writes (after its prefix): here, so that a run asks without matplotlib
PLOT_FILES = ("tracking.png", "error.png", "current.png")

__all__ = [
    "PLOT_FILES",
    "StepMetrics",
    "TrackingMetrics",
    "metrics_document",
    "step_metrics",
    "tracking_metrics",
]
