"""The hero's behaviours that captions tell of, as patterns: the episode statistics count them
(``trainer.envs.stats``) and the scripted label source pays them (``trainer.labels``), so a
learning bench reads exactly what was rewarded. Light on purpose: the backend imports the label
sources' names through ``trainer.methods``."""

KILL = r"\bYou (?:kill|destroy)\b"
# Autopickup's inventory line, the way gold reaches the purse (the ``gold`` statistic). The pet's
# "The kitten picks up a gold piece." does not, and is not this.
GOLD_PICKUP = r"\$ - \d+ gold pieces?\."
LEVEL_UP = r"\bWelcome to experience level\b"
