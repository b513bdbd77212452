"""Why a run ended: the :class:`Termination` reasons of a run, its records and metrics files.

A plain enum without MuJoCo, so that code that only reads results (the experiment engine's
tables and summaries) can tell a normal end from an early stop without importing the simulator.
"""

from __future__ import annotations

import enum


class Termination(enum.Enum):
    """Why a run ended. ``COMPLETED`` and ``TOUCHED_DOWN`` (a landing the scenario asked for) are
    the normal ends; every other one is an early stop."""

    COMPLETED = "completed"
    NON_FINITE = "non_finite"
    FLY_AWAY = "fly_away"
    GROUND_CONTACT = "ground_contact"
    BARRIER_CROSSED = "barrier_crossed"
    TOUCHED_DOWN = "touched_down"  # the floor, with termination.touchdown: a landing, a normal end

    @property
    def early(self) -> bool:
        return self is not Termination.COMPLETED and self is not Termination.TOUCHED_DOWN


NORMAL_ENDS = frozenset(t.value for t in Termination if not t.early)
"""The ``termination`` values of records and metrics files that are not early stops."""
