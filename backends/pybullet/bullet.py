"""PyBullet, imported and connected without the lines its C library prints.

``import pybullet`` prints "pybullet build time: ..." and a DIRECT connection "argv[0]=" from C,
past Python's streams; both go to the user's terminal in the middle of a table. Every module of
the adapter imports PyBullet from here, with file descriptors 1 and 2 silenced for the moment.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Iterator
from contextlib import contextmanager


@contextmanager
def quiet() -> Iterator[None]:
    """Silence file descriptors 1 and 2 (C-level prints) for the duration; no-op if that fails."""
    try:
        sys.stdout.flush()
        sys.stderr.flush()
        saved = (os.dup(1), os.dup(2))
        devnull = os.open(os.devnull, os.O_WRONLY)
    except (OSError, ValueError):
        yield
        return
    try:
        os.dup2(devnull, 1)
        os.dup2(devnull, 2)
        yield
    finally:
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        os.close(saved[0])
        os.close(saved[1])
        os.close(devnull)


with quiet():
    import pybullet
    from pybullet_utils.bullet_client import BulletClient


def connect() -> BulletClient:
    """A private DIRECT physics client."""
    with quiet():
        return BulletClient(connection_mode=pybullet.DIRECT)


__all__ = ["BulletClient", "connect", "pybullet", "quiet"]
