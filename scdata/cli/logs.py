"""Messages of the command line through :mod:`logging`: ``-q`` / ``-v`` set the level, every
line goes through ``tqdm.write`` (never glued onto a progress bar), and Python warnings become
one ``warning: ...`` line each (no source file, no code line).

Levels: default INFO (what each step did: objects rendered, samples scored, files written),
``-q`` WARNING (and no progress bars), ``-v`` DEBUG. Library functions take a ``log`` callback;
the verbs pass :func:`info` (the ``scdata`` logger's ``info``)."""

from __future__ import annotations

import argparse
import logging
import sys
import warnings
from typing import Any

LOGGER = logging.getLogger("scdata")


class TqdmHandler(logging.Handler):
    """Writes records to stderr with ``tqdm.write``, above any running progress bar."""

    def emit(self, record: logging.LogRecord) -> None:
        try:
            from tqdm import tqdm

            tqdm.write(self.format(record), file=sys.stderr)
        except Exception:  # never let a message break the command
            self.handleError(record)


class _Format(logging.Formatter):
    def format(self, record: logging.LogRecord) -> str:
        msg = record.getMessage()
        if record.levelno >= logging.ERROR:
            return f"error: {msg}"
        if record.levelno >= logging.WARNING:
            return msg if msg.startswith("warning:") else f"warning: {msg}"
        return msg


def _format_warning(message: Any, category: Any, filename: str, lineno: int,
                    line: Any = None) -> str:  # fmt: skip
    """Python's warning printer calls this for the text it writes: the warning goes out as one
    log line (above any progress bar) and the printer gets nothing more to write. (Replacing
    ``formatwarning`` rather than ``showwarning`` keeps ``warnings.catch_warnings(record=True)``
    and ``pytest.warns`` working.)"""
    LOGGER.warning("%s", message)
    return ""


def setup(quiet: int = 0, verbose: int = 0) -> int:
    """Configure the ``scdata`` logger for a command; returns the level set."""
    level = logging.WARNING if quiet else logging.DEBUG if verbose else logging.INFO
    for h in list(LOGGER.handlers):
        if isinstance(h, TqdmHandler):
            LOGGER.removeHandler(h)
    h = TqdmHandler()
    h.setFormatter(_Format())
    LOGGER.addHandler(h)
    LOGGER.setLevel(level)
    LOGGER.propagate = False
    warnings.formatwarning = _format_warning
    return level


def from_args(args: argparse.Namespace) -> int:
    """:func:`setup` from ``-q`` / ``-v`` given before or after the verb; ``-q`` also turns
    the verb's progress bars off (its ``--no-progress``)."""
    q = int(getattr(args, "quiet", 0) or 0) + int(getattr(args, "quiet_verb", 0) or 0)
    v = int(getattr(args, "verbose", 0) or 0) + int(getattr(args, "verbose_verb", 0) or 0)
    if q and v:
        raise SystemExit("scdata: error: -q and -v exclude each other")
    if q:
        if hasattr(args, "no_progress"):
            args.no_progress = True
        if hasattr(args, "progress"):
            args.progress = False
    return setup(q, v)


def info(message: str) -> None:
    """The verbs' ``log`` callback."""
    LOGGER.info("%s", message)
