"""Names from YAML made safe to show, and files written without following links.

Every name the report shows (maneuver, vehicle, suite, variant, tags, status, labels) comes from a
file a user wrote, so it is untrusted text:

* :func:`clean` removes the characters that change how the text around them is shown instead of
  showing themselves: C0 controls but tab and newline (NUL included), DEL and the C1 controls
  (U+0080–U+009F), and the bidirectional marks, embeddings, overrides and isolates (U+061C,
  U+200E, U+200F, U+202A–U+202E, U+2066–U+2069; Unicode UAX #9, the "Trojan Source" characters of
  CVE-2021-42574). It is the one function the HTML (:func:`html.escape` after it), the figures
  (:func:`plain`) and the interactive view use.
* :func:`plain` is :func:`clean` with every ``$`` escaped as ``\\$``: matplotlib then never parses
  mathtext (``matplotlib.cbook.is_math_text`` counts unescaped dollars only, and ``Text`` turns
  each ``\\$`` back into ``$`` when it draws), so a name like ``a $\\frac{x`` is drawn as written.
* :func:`open_for_writing` / :func:`write_text` never write through a symbolic link: the file is
  opened with ``O_NOFOLLOW``, so a link at the final path fails (``ELOOP``) instead of being
  followed, and the failure is an :class:`~esp_cli.errors.InputError` naming the path. The report
  checks its folders and fixed file names for links before it writes anything
  (:func:`links_among`), so a refused report has changed nothing; ``O_NOFOLLOW`` closes the window
  between that check and the write.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path
from typing import Any, BinaryIO

from ..errors import InputError

# Characters removed from every shown name (module docstring): code point -> None for str.translate.
_BIDI = (0x061C, 0x200E, 0x200F, *range(0x202A, 0x202F), *range(0x2066, 0x206A))
_CONTROLS = (*(c for c in range(0x20) if chr(c) not in "\t\n"), *range(0x7F, 0xA0))
_REMOVED: dict[int, None] = dict.fromkeys((*_CONTROLS, *_BIDI))

LINK_REASON = "is a symbolic link; the report never writes through links (remove the link or choose another --out)"


def clean(text: Any) -> str:
    """``str(text)`` without control characters (tab and newline kept) and bidirectional marks."""
    return str(text).translate(_REMOVED)


def plain(text: Any) -> str:
    """``text`` cleaned and with ``$`` escaped, so matplotlib renders it literally (no mathtext)."""
    return clean(text).replace("$", r"\$")


def links_among(paths: Iterable[Path]) -> list[Path]:
    """The paths that are symbolic links (dangling ones included), in the given order."""
    return [p for p in paths if os.path.islink(p)]


def open_for_writing(path: Path | str) -> BinaryIO:
    """``path`` opened for writing in binary (created or truncated), never through a symbolic link.

    Raises InputError naming ``path`` when it is a link; other OS errors propagate (with the file
    name) for the command to report."""
    if os.path.islink(path):  # the clear message at once; O_NOFOLLOW guards the rest (and a race)
        raise InputError(path, None, LINK_REASON)
    flags = os.O_WRONLY | os.O_CREAT | os.O_TRUNC | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_CLOEXEC", 0)
    try:
        fd = os.open(path, flags, 0o644)
    except OSError:
        if os.path.islink(path):  # ELOOP on Linux, EMLINK on some BSDs: ask the path itself
            raise InputError(path, None, LINK_REASON) from None
        raise
    return os.fdopen(fd, "wb")


def write_text(path: Path | str, text: str, encoding: str = "utf-8") -> None:
    """Write ``text`` to ``path`` like :meth:`Path.write_text`, never through a symbolic link; encoded
    first, so that text that does not encode leaves an earlier file whole, not emptied."""
    data = text.encode(encoding)
    with open_for_writing(path) as fh:
        fh.write(data)
