"""The command's own output: stdout for what it reports, stderr for progress, notices and
errors, neither of which may lose a finished run.

* A stream closed before the command starts (``2>&-``, ``>&-``) is opened on the null device
  (:func:`ensure_standard`): nothing the command says can crash it, and no file it opens takes
  the stream's number (a C library writing to "stderr" would write into a result file).
* A reader that goes away (``... | head -2``: a broken pipe) is an interruption: a progress
  line that cannot be written raises :class:`OutputClosed`, a KeyboardInterrupt, so the command
  stops and keeps its finished runs as after Ctrl-C. A report line (:func:`out`) or a notice
  or error line (:func:`say`) that cannot be written is dropped instead, so the command still
  reaches its exit code (``check | head -1`` exits 1 over a breach); the command line then
  turns an exit code of 0 into 2 (:func:`cut`), since what it had to say was cut.
"""

from __future__ import annotations

import errno
import os
import sys
from typing import TextIO


class OutputClosed(KeyboardInterrupt):
    """The reader of the command's output went away (a broken pipe): an interruption."""


class _State:
    cut = False


#: errno values of a write whose reader is gone.
GONE = frozenset({errno.EPIPE, errno.ECONNRESET, errno.EIO})


def ensure_standard() -> None:
    """Open the null device on file descriptors 0, 1 and 2 where they are closed, and give
    ``sys.stdout`` / ``sys.stderr`` a stream where Python found none."""
    for fd in (0, 1, 2):
        try:
            os.fstat(fd)
        except OSError:
            null = os.open(os.devnull, os.O_RDWR)
            if null != fd:
                os.dup2(null, fd)
                os.close(null)
    if sys.stdout is None:
        sys.stdout = open(os.devnull, "w")
    if sys.stderr is None:
        sys.stderr = open(os.devnull, "w")


def reset() -> None:
    """A new command: nothing was cut yet."""
    _State.cut = False


def cut() -> bool:
    """Whether a write of this command found its reader gone."""
    return _State.cut


def is_gone(exc: BaseException) -> bool:
    """Whether ``exc`` is a write whose reader went away (a broken pipe)."""
    return isinstance(exc, BrokenPipeError) or (
        isinstance(exc, OSError) and exc.errno in GONE
    )


def lost(stream: TextIO | None) -> None:
    """``stream``'s reader is gone: remember it, and point its descriptor at the null device
    so that nothing written later (the interpreter's last flush included) fails again."""
    _State.cut = True
    try:
        fd = stream.fileno() if stream is not None else -1
    except (AttributeError, OSError, ValueError):  # a test's capture: no descriptor
        return
    if fd < 0:
        return
    try:
        null = os.open(os.devnull, os.O_WRONLY)
        os.dup2(null, fd)
        os.close(null)
    except OSError:
        pass


def write(text: str, stream: TextIO | None, end: str = "\n") -> bool:
    """``text`` on ``stream``; False (the stream marked lost, if its reader is gone) when it
    cannot be written. Never raises an OSError."""
    if stream is None:
        return False
    try:
        print(text, end=end, file=stream, flush=True)
        return True
    except (OSError, ValueError) as exc:  # ValueError: a closed file object
        if isinstance(exc, ValueError) or is_gone(exc):
            lost(stream)
        return False


def out(text: str = "") -> bool:
    """A line of the command's report on stdout (dropped if it cannot be written)."""
    return write(text, sys.stdout)


def say(text: str) -> bool:
    """A line on stderr: an error, a notice, a failed run (dropped if it cannot be written)."""
    return write(text, sys.stderr)


def progress(text: str, stream: TextIO | None, end: str = "\n") -> None:
    """A progress line on ``stream``: if its reader is gone, the command is interrupted
    (:class:`OutputClosed`); any other failure to write it is ignored."""
    if stream is None:
        return
    try:
        print(text, end=end, file=stream, flush=True)
    except (OSError, ValueError) as exc:
        if isinstance(exc, ValueError) or is_gone(exc):
            lost(stream)
            raise OutputClosed("the output was closed (a broken pipe)") from None
