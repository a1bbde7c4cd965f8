"""Errors that reach the user as a message and exit code 2, never as a traceback."""

from __future__ import annotations

from pathlib import Path


class InputError(Exception):
    """Bad input: names the file, the field path (if any) and the reason."""

    def __init__(
        self, path: Path | str | None, field: str | None, reason: str, more: tuple[tuple[str | None, str], ...] = ()
    ) -> None:
        self.path = None if path is None else str(path)
        self.field = field
        self.reason = reason
        self.more = tuple(more)  # further (field, reason) pairs of the same file, one line each
        super().__init__(self.message)

    def __reduce__(self):  # rebuilt from its parts in the parent of a worker process
        return (type(self), (self.path, self.field, self.reason, self.more))

    @property
    def message(self) -> str:
        where = self.path or "<input>"
        lines = []
        for field, reason in ((self.field, self.reason), *self.more):
            lines.append(f"{where}: {field}: {reason}" if field else f"{where}: {reason}")
        return "\n".join(lines)


def printable(path: Path | str) -> str:
    """``path`` as text every stream can write: a byte of a name that is not UTF-8 (which Python keeps
    as a surrogate escape) shown as ``\\xNN``."""
    text = str(path)
    try:
        return text.encode("utf-8", "surrogateescape").decode("utf-8", "backslashreplace")
    except UnicodeEncodeError:  # a surrogate that is no escaped byte
        return text.encode("utf-8", "backslashreplace").decode("utf-8")


def require_text_path(path: Path | str, field: str | None = None) -> None:
    """Refuse a path that is not UTF-8 text (a Linux name may be any bytes): pyarrow cannot open it
    and the store's text columns cannot hold it, so it would fail at a run's first write."""
    try:
        str(path).encode("utf-8")
    except UnicodeEncodeError:
        raise InputError(
            printable(path),
            field,
            "is not UTF-8 text (a file or folder name in another encoding?): pyarrow and the results store "
            "take UTF-8 names only; rename it",
        ) from None
