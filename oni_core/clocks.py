"""The dates NetHack's clock may show in a run (``--nethack-clock``), by name. Light, so the
trainer's option table and the backend can name them; trainer/envs/clock.py sets the game's
clock to one, and docs/trainer.md ("NetHack's clock") says why a run's clock is fixed.

NetHack reads the date for the phase of the moon (full: Luck +1; new: a cockatrice's hissing
stones more readily), Friday the 13th (Luck -1) and the hour (night, midnight)."""

import datetime
from collections.abc import Mapping

HOST = "host"  # the host's clock and time zone, as the authors ran: the date of the day
# Noon UTC (neither night nor midnight) of a day with each of NetHack's date conditions, by its
# phase_of_the_moon() and friday_13th(); tests/unit/test_nethack_clock.py checks each by the
# game's opening message.
CLOCK_DATES: dict[str, datetime.date] = {
    "plain": datetime.date(2026, 12, 16),  # phase 2 of 0-7, a Wednesday
    "full_moon": datetime.date(2026, 12, 25),
    "new_moon": datetime.date(2026, 12, 11),
    "friday_13th": datetime.date(2026, 11, 13),  # phase 1
}
CLOCKS = (*CLOCK_DATES, HOST)
DEFAULT_CLOCK = "plain"


def clock_of_run(config: Mapping[str, object]) -> str:
    """The clock a run's Sample Factory config (config.json) played on: a run made before
    ``--nethack-clock`` existed read the host's."""
    return str(config.get("oni_nethack_clock", HOST))


def clock_epoch(clock: str) -> int | None:
    """Seconds since 1970 that NetHack's clock shows under ``clock``; None: the host's clock."""
    if clock == HOST:
        return None
    if clock not in CLOCK_DATES:
        raise ValueError(f"unknown NetHack clock {clock!r}: one of {', '.join(CLOCKS)}")
    noon = datetime.datetime.combine(CLOCK_DATES[clock], datetime.time(12), datetime.UTC)
    return int(noon.timestamp())
