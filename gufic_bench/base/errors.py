"""The benchmark's own errors. Each maps to an exit code of the CLI (docs/design.md, "Exit codes")."""

from __future__ import annotations

import errno


class BenchError(Exception):
    """Base class: an error the benchmark explains to its user (exit code 2)."""

    exit_code = 2


class ScenarioError(BenchError):
    """A scenario (or robot, or sweep) file is wrong: names the file, the key and what was expected."""

    def __init__(self, file: str, key: str, expected: str, got: object = None) -> None:
        self.file, self.key, self.expected, self.got = str(file), key, expected, got
        msg = f"{self.file}: key '{key}': expected {expected}"
        if got is not None:
            msg += f", got {got!r}"
        super().__init__(msg)


class UnknownEntry(BenchError):
    """A name no installed package registers (engine, controller, surface kind, ...)."""


class EntryUnavailable(BenchError):
    """A registered plug-in whose code cannot be imported: a Python package it needs is missing."""


class DuplicateEntry(BenchError):
    """Two installed distributions register the same name in one registry."""


#: The name earlier versions used for an engine that is unknown or not installed.
BackendUnavailable = EntryUnavailable


class EngineFailure(Exception):
    """The engine could not take a step (e.g. its contact solver did not converge): the run
    stops there and is a failed result, like a run that diverged; not an error of the user's."""


class StorageFull(BenchError):
    """The disk (or a file-size limit, or a quota) refused a write of the result directory:
    the command stops and keeps what was finished. Its message says which of the three
    (:func:`storage_full`); it crosses process boundaries whole."""

    def __init__(self, message: str, code: int = errno.ENOSPC) -> None:
        super().__init__(message, code)
        self.errno = code

    def __str__(self) -> str:
        return str(self.args[0])


#: errno values that mean "no room to write": ENOSPC, EFBIG (file-size limit), EDQUOT.
FULL_ERRNOS = frozenset({errno.ENOSPC, errno.EFBIG, errno.EDQUOT})


def is_storage_full(exc: BaseException) -> bool:
    """Whether ``exc`` is an OSError that means the storage has no room (FULL_ERRNOS)."""
    return isinstance(exc, OSError) and exc.errno in FULL_ERRNOS


#: What each of FULL_ERRNOS means, as a message says it.
FULL_WHAT = {
    errno.ENOSPC: "the disk is full",
    errno.EFBIG: "a file reached the file-size limit (ulimit -f)",
    errno.EDQUOT: "the disk quota is exceeded",
}


def storage_full(exc: OSError, where: str = "the result directory") -> StorageFull:
    """The :class:`StorageFull` of an OSError of FULL_ERRNOS: what ran out, and which file
    could not be written (``where`` when the error names none, as pyarrow's do not)."""
    code = exc.errno if exc.errno in FULL_WHAT else errno.ENOSPC
    name = exc.filename or where
    detail = exc.strerror or str(exc)
    return StorageFull(f"{FULL_WHAT[code]} (no room to write {name}: {detail})", code)
