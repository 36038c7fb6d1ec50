"""MuJoCo, imported with Ctrl-C held back (:func:`~cobot_uk.interrupts.sigint_masked`).

Importing ``mujoco`` imports ``glfw`` (for MuJoCo's OpenGL contexts, which cobot_uk does not
use), and ``glfw`` probes each libglfw it finds by running a child Python (``python -c``, in
``glfw/library.py``, ``_glfw_get_version``). A Ctrl-C to the process group (a terminal's) while
that child runs would make it print a ``KeyboardInterrupt`` traceback of its own (``File
"<string>", line 3 ... ctypes ... struct``) beside the command's one line "interrupted". Held
back during the import, the child inherits the mask and never sees it; the command sees it
once the import is done. Every module of the package imports MuJoCo from here.
"""

from __future__ import annotations

from cobot_uk.interrupts import sigint_masked

with sigint_masked():
    import mujoco

__all__ = ["mujoco"]
