"""Where a run's results go: a folder written beside its target and renamed into place."""

from cobot_uk.outputs.folder import (
    INCOMPLETE_FILE,
    FolderLock,
    OutputFolder,
    check_file_target,
    check_target,
    resolved,
    why_stopped,
    write_text_atomic,
)

__all__ = [
    "INCOMPLETE_FILE",
    "FolderLock",
    "OutputFolder",
    "check_file_target",
    "check_target",
    "resolved",
    "why_stopped",
    "write_text_atomic",
]
