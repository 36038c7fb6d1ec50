#!/usr/bin/env python
"""Every end-effector task against every kind of controller, as one table."""

from _entry import launch

if __name__ == "__main__":
    launch("task_space")
