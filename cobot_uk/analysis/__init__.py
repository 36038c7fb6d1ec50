"""Metrics and plots of runs."""

from cobot_uk.analysis.metrics import (
    StepMetrics,
    TrackingMetrics,
    metrics_document,
    step_metrics,
    tracking_metrics,
)

__all__ = ["StepMetrics", "TrackingMetrics", "metrics_document", "step_metrics", "tracking_metrics"]
