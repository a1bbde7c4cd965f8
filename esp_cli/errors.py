"""Errors that reach the user as a message and exit code 2, never as a traceback."""

from __future__ import annotations

from pathlib import Path


class InputError(Exception):
    """Bad input: names the file, the field path (if any) and the reason."""

    def __init__(self, path: Path | str | None, field: str | None, reason: str) -> None:
        self.path = None if path is None else str(path)
        self.field = field
        self.reason = reason
        super().__init__(self.message)

    def __reduce__(self):  # rebuilt from its three parts in the parent of a worker process
        return (type(self), (self.path, self.field, self.reason))

    @property
    def message(self) -> str:
        where = self.path or "<input>"
        if self.field:
            where += f": {self.field}"
        return f"{where}: {self.reason}"
