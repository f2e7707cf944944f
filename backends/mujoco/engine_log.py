"""MuJoCo's warnings, kept for the run's record instead of printed (the serial and the lockstep
adapter both read them)."""

from __future__ import annotations

import mujoco

#: MuJoCo's warnings in this process not yet taken by an adapter. MuJoCo's own handler would
#: print them and append them to MUJOCO_LOG.TXT in the working directory; this one keeps them
#: for the run's record, so that nothing is written outside the result directory.
WARNINGS: list[str] = []
#: The warning after which MuJoCo resets the simulation to the model's defaults.
RESET_WARNING = "Nan, Inf or huge value in QACC"


def _collect(text: str) -> None:
    WARNINGS.append(" ".join(str(text).split()))


mujoco.set_mju_user_warning(_collect)


def take_warnings() -> list[str]:
    """The warnings MuJoCo gave since the last call (and forget them)."""
    out = WARNINGS[:]
    WARNINGS.clear()
    return out
