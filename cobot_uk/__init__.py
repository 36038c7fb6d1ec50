"""cobot_uk: joint-module cobots under Udwadia-Kalaba adaptive robust control."""

__version__ = "0.1.0"
