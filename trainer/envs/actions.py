"""The paper's extended action set (28 actions), as raw NetHack key codes."""

from __future__ import annotations

from nle import nethack
from nle.env.tasks import TASK_ACTIONS

# NLE's 23 task actions (MORE, 8 compass, 8 long compass, UP, DOWN, WAIT, KICK, EAT, SEARCH)
# followed by the five the paper adds. Index = policy action; order is part of the policy's
# output layout, so only ever append.
EXTENDED_ACTIONS: tuple[int, ...] = tuple(int(a) for a in TASK_ACTIONS) + (
    int(nethack.Command.CAST),
    int(nethack.Command.QUAFF),
    int(nethack.Command.PRAY),
    int(nethack.Command.PICKUP),
    int(nethack.Command.PAY),
)

ACTION_NAMES: tuple[str, ...] = tuple(nethack.action_id_to_type(a) for a in EXTENDED_ACTIONS)
