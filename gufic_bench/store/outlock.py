"""One command per result directory: an OS lock (``flock``) on ``.<name>.lock`` beside it.

The lock is held while a command writes the directory and dies with the process (the kernel
drops it when the last descriptor closes, a SIGKILL included), so a lock file left behind
never blocks anyone. A second command on the same directory is refused at once (exit 2),
naming the process that holds it. The lock file is removed when the command ends.
"""

from __future__ import annotations

import os
from pathlib import Path

from gufic_bench.base.errors import BenchError

try:
    import fcntl
except ImportError:  # not POSIX: no lock (the documented platforms are Linux and macOS)
    fcntl = None  # type: ignore[assignment]


def lock_path(target: Path) -> Path:
    """The lock file of result directory ``target``."""
    return target.parent / f".{target.name}.lock"


class DirLock:
    """The lock of one result directory, held from :meth:`acquire` to :meth:`release`."""

    def __init__(self, target: Path, option: str = "--out") -> None:
        self.target, self.option = target, option
        self.path = lock_path(target)
        self.fd: int | None = None

    def acquire(self) -> DirLock:
        """Take the lock or raise :class:`BenchError` (another command holds it, or the
        directory's parent cannot be written)."""
        if fcntl is None:
            return self
        for _ in range(5):  # the holder may unlink the file between our open and our flock
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            except OSError as exc:
                raise BenchError(f"{self.option} {self.target}: cannot write a result directory "
                                 f"there: {exc.strerror}: {self.path}") from None  # fmt: skip
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = _read(fd)
                os.close(fd)
                raise BenchError(
                    f"{self.option} {self.target}: another gufic_bench command{holder} is writing "
                    "this directory; wait until it ends or choose another directory"
                ) from None
            try:
                same = os.fstat(fd).st_ino == os.stat(self.path).st_ino
            except FileNotFoundError:
                same = False
            if same:
                os.ftruncate(fd, 0)
                os.write(fd, f"{os.getpid()}\n".encode())
                self.fd = fd
                return self
            os.close(fd)
        raise BenchError(f"{self.option} {self.target}: cannot take the lock {self.path}")

    def release(self) -> None:
        """Remove the lock file and drop the lock (idempotent)."""
        if self.fd is None:
            return
        try:
            os.unlink(self.path)
        except OSError:
            pass
        os.close(self.fd)
        self.fd = None


def _read(fd: int) -> str:
    """`` (pid N)`` of the holder, as it wrote itself into the lock file, or nothing."""
    try:
        text = os.pread(fd, 32, 0).decode().strip()
    except (OSError, UnicodeDecodeError):
        return ""
    return f" (pid {text})" if text.isdigit() else ""


def lock_new(target: Path, what: str) -> DirLock:
    """Create ``target``'s parent if need be (one line naming ``what`` could not be written
    there if not) and take ``target``'s lock."""
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise BenchError(f"--out {target}: cannot write {what} there: {exc}") from exc
    return DirLock(target).acquire()
