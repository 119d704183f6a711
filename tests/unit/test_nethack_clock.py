"""NetHack's clock (trainer/envs/clock.py): each fixed day is the game's, whatever the host's
date, so a seed is the same game on every day."""

import os
import subprocess
import sys
from pathlib import Path

import nle.nethack.nethack as nle_nethack
import pytest

import trainer.envs.clock as clock_module
from oni_core.clocks import CLOCK_DATES, CLOCKS, DEFAULT_CLOCK, HOST
from trainer.envs import decode_caption, make_env
from trainer.envs.clock import ClockError, use_clock
from trainer.methods import TASK_OPTIONS

# The last page of the opening, which NLE's reset ends on: NetHack adds a line after the welcome
# on each of these days.
OPENING_LAST_PAGE = {
    "plain": "Hello Agent, welcome to NetHack!  You are a",
    "full_moon": "You are lucky!  Full moon tonight.",
    "new_moon": "Be careful!  New moon tonight.",
    "friday_13th": "Watch out!  Bad things can happen on Friday the 13th.",
}


@pytest.fixture(autouse=True)
def default_clock_after() -> object:
    yield
    use_clock(DEFAULT_CLOCK)  # the clock is the process's: leave it as other tests expect


def opening(clock: str, seed: int = 1) -> tuple[str, dict]:
    env = make_env("score", seed=seed, clock=clock)
    try:
        obs, _ = env.reset()
        return decode_caption(obs["message"]), obs
    finally:
        env.close()


@pytest.mark.parametrize("clock", list(CLOCK_DATES))
def test_each_fixed_day_is_the_games(clock: str) -> None:
    # A full and a new moon cannot both be the host's date: the game reads the day set here.
    caption, _ = opening(clock)
    assert caption.startswith(OPENING_LAST_PAGE[clock]), caption


def test_a_seed_is_the_same_game_under_the_fixed_clock_and_another_under_another() -> None:
    _, first = opening("plain", seed=5)
    _, again = opening("plain", seed=5)
    _, lucky = opening("full_moon", seed=5)
    assert (first["tty_chars"] == again["tty_chars"]).all()
    # The map is the seed's on any day; the opening line and the hero's Luck are the day's.
    assert (first["glyphs"] == lucky["glyphs"]).all()
    assert (first["tty_chars"] != lucky["tty_chars"]).any()


def test_host_leaves_nles_own_library() -> None:
    nles_own = str(clock_module._ORIGINAL)
    use_clock("plain")
    assert nles_own != nle_nethack.DLPATH
    use_clock(HOST)
    assert nles_own == nle_nethack.DLPATH


def test_the_trainer_runs_on_the_plain_day_by_default() -> None:
    (option,) = (o for o in TASK_OPTIONS if o.name == "nethack_clock")
    assert option.default == DEFAULT_CLOCK == "plain"
    assert option.choices == CLOCKS


def test_unknown_clock_is_refused() -> None:
    with pytest.raises(ValueError, match="unknown NetHack clock 'tomorrow'"):
        use_clock("tomorrow")


def test_concurrent_first_builds_agree(tmp_path: Path) -> None:
    # Rollout workers start at once on a new machine: each may build, one directory wins.
    build = "import trainer.envs.clock as c; print(c._build())"
    env = {**os.environ, "XDG_CACHE_HOME": str(tmp_path)}
    workers = [
        subprocess.Popen([sys.executable, "-c", build], env=env, stdout=subprocess.PIPE, text=True)
        for _ in range(3)
    ]
    built = {Path(worker.communicate(timeout=120)[0].strip()) for worker in workers}
    assert [worker.returncode for worker in workers] == [0, 0, 0]
    (directory,) = built
    assert sorted(p.name for p in directory.iterdir() if p.suffix == ".so") == [
        "libnethack.so", "libonitime.so",
    ]  # fmt: skip
    assert list(directory.parent.iterdir()) == [directory]  # no half-built one left behind


def test_no_compiler_is_a_clear_error(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    monkeypatch.setattr(clock_module, "_built", None)
    monkeypatch.setattr(clock_module.shutil, "which", lambda name: None)
    with pytest.raises(ClockError, match="needs a C compiler.*--nethack-clock host"):
        use_clock("plain")
    assert not list((tmp_path / "oni-lab" / "nethack-clock").iterdir())
