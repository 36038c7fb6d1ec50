"""cobot_uk: joint-module cobots under Udwadia-Kalaba adaptive robust control."""

from cobot_uk import kernel_cache as _kernel_cache

__version__ = "0.1.0"

_kernel_cache.check()  # compiled kernels never outlive the source they were compiled from
