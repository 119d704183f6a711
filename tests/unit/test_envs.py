"""trainer.envs on real NetHack games (nle 1.0.0), plus the pure reward and caption helpers."""

from __future__ import annotations

import os
from collections.abc import Iterable, Iterator

import gymnasium as gym
import numpy as np
import pytest
from nle import nethack
from nle.env.base import NLE

from oni_core.tasks import TASKS, get_task
from trainer.envs import (
    EXTENDED_ACTIONS,
    ORACLE_GLYPH,
    POLICY_KEYS,
    STAT_FIELDS,
    EpisodeCaptionCounter,
    EpisodeStats,
    KeyNLE,
    MacroWrapper,
    answer_prompt,
    count_gold_pickups,
    count_kills,
    decode_caption,
    make_env,
    messages_before_prompt,
    oracle_adjacent,
    staircase_success,
)
from trainer.envs.base import SPACE
from trainer.envs.macros import LEFT_TO_AGENT, item_prompt_key
from trainer.envs.tasks import descended_stairs, score_reward

os.environ.setdefault("USER", "oni")  # NetHack's wizard mode asks for it

Command = nethack.Command
ACTION = {key: index for index, key in enumerate(EXTENDED_ACTIONS)}
EAT, PRAY, CAST = ACTION[Command.EAT], ACTION[Command.PRAY], ACTION[Command.CAST]
PICKUP, SEARCH = ACTION[Command.PICKUP], ACTION[Command.SEARCH]
UP, DOWN = ACTION[nethack.MiscDirection.UP], ACTION[nethack.MiscDirection.DOWN]
MOVES = [ACTION[d] for d in nethack.CompassDirection] + [SEARCH]
YES, NO = ACTION[ord("y")], ACTION[ord("n")]  # compass NW and SE answer yes/no questions


@pytest.fixture
def envs() -> Iterator[list[gym.Env]]:
    """Collects envs made by a test and closes them (each holds a NetHack process image)."""
    made: list[gym.Env] = []
    yield made
    for env in made:
        env.close()


def new_env(envs: list[gym.Env], task: str = "score", seed: int = 1, **kwargs: object) -> gym.Env:
    env = make_env(task, seed=seed, **kwargs)
    envs.append(env)
    return env


def raw_keys(env: gym.Env, keys: Iterable[int | str]) -> dict[str, np.ndarray]:
    """Types keys straight into the game (bypassing the macros), clicking through pages."""
    base = env.unwrapped
    obs: dict[str, np.ndarray] = {}
    for key in keys:
        obs, *_ = base.step(ord(key) if isinstance(key, str) else key)
        while obs["misc"][2]:
            obs, *_ = base.step(ord(" "))
    return obs


# Captions ---------------------------------------------------------------------------------------


def test_decode_caption_rules() -> None:
    buf = np.zeros(256, dtype=np.uint8)
    text = b"You see here a caf\xe9 sign. [yn] (n)   "
    buf[: len(text)] = np.frombuffer(text, dtype=np.uint8)
    assert decode_caption(buf) == "You see here a café sign. [yn] (n)"
    buf[100:105] = np.frombuffer(b"stale", dtype=np.uint8)  # bytes after the NUL are ignored
    assert decode_caption(buf) == "You see here a café sign. [yn] (n)"
    assert decode_caption(np.zeros(256, dtype=np.uint8)) == ""
    assert decode_caption(b"  Two  spaces inside.  ") == "  Two  spaces inside."


def test_messages_before_prompt() -> None:
    line = "Beware, there will be no return!  Still climb? [yn] (n)"
    assert messages_before_prompt(line) == "Beware, there will be no return!"
    assert messages_before_prompt("What do you want to eat? [fg or ?*]") == ""


def test_reset_caption_is_the_welcome_message(envs: list[gym.Env]) -> None:
    env = new_env(envs)
    obs, info = env.reset()
    assert set(obs) == set(POLICY_KEYS)
    assert obs["message"].shape == (256,) and obs["message"].dtype == np.uint8
    assert obs in env.observation_space
    assert env.action_space.n == 28
    caption = decode_caption(obs["message"])
    # NLE's reset pages through the opening to its last page, the welcome on the default clock's
    # plain day (tests/unit/test_nethack_clock.py: the other days).
    assert caption.startswith("Hello Agent, welcome to NetHack!"), caption
    assert info["captions"] == [caption]
    assert info["caption"] == caption and info["caption_count"] == 1


def test_more_chain_gives_one_caption_per_page(envs: list[gym.Env]) -> None:
    # Praying on turn 1 angers the god: "You begin praying ... You finish your prayer.--More--"
    # then the god's answer on further pages, all within one agent step (the "yes"). How many
    # depends on Luck, which is 0 on the default clock's plain day (a full moon's +1 shortens it).
    env = new_env(envs)
    _, reset_info = env.reset()
    env.step(PRAY)
    obs, _, terminated, _, info = env.step(YES)
    captions = info["captions"]
    assert not terminated
    assert len(captions) >= 3, captions
    assert captions[0].startswith("You begin praying to")
    assert captions[-1] == decode_caption(obs["message"]) != ""
    assert not any("--More--" in c or "Are you sure you want to pray?" in c for c in captions)
    assert info["caption_counts"] == [1] * len(captions)

    # Plain NLE on the same game keeps only the last page: the earlier ones are what we add.
    plain = NLE(actions=(int(Command.PRAY), ord("y")), observation_keys=("message",))
    envs.append(plain)
    plain.seed(*reset_info["nethack_seeds"], reseed=False)
    plain.reset()
    plain.step(0)  # NLE leaves the "Are you sure you want to pray?" question to the agent
    plain_obs, *_ = plain.step(1)
    assert decode_caption(plain_obs["message"]) == captions[-1]


def test_death_pages_are_kept(envs: list[gym.Env]) -> None:
    # After game over NLE clicks through the pages itself; KeyNLE still returns their text.
    env = new_env(envs, seed=2)
    env.reset()
    for _ in range(30):
        env.step(PRAY)
        _, _, terminated, _, info = env.step(YES)
        if terminated:
            break
    assert terminated, "repeated prayer on turn 1 gets the hero killed"
    assert info["captions"][-1] == ""
    death_pages = info["captions"][:-1]
    assert any("You die" in c or "You fry to a crisp" in c for c in death_pages), death_pages


def test_caption_counts_accumulate_and_reset(envs: list[gym.Env]) -> None:
    env = new_env(envs)
    env.reset()
    seen = []
    for _ in range(3):
        _, _, _, _, info = env.step(PICKUP)  # hero starts on the up stairs: same answer
        seen.append((info["caption"], info["caption_count"]))
    assert seen[0][0] and len({c for c, _ in seen}) == 1
    assert [n for _, n in seen] == [1, 2, 3]
    _, info = env.reset()
    assert info["caption_count"] == 1
    _, _, _, _, info = env.step(PICKUP)
    assert info["caption"] == seen[0][0] and info["caption_count"] == 1


def test_episode_caption_counter() -> None:
    counter = EpisodeCaptionCounter()
    assert [counter.add(c) for c in ["a", "b", "a", "a"]] == [1, 1, 2, 3]
    assert counter.count("a") == 3 and counter.count("zzz") == 0 and len(counter) == 2
    counter.reset()
    assert counter.count("a") == 0 and len(counter) == 0


# Macros -----------------------------------------------------------------------------------------


ESC = nethack.C("[")


def test_item_prompts_are_the_agents_and_its_y_picks_the_first_letter() -> None:
    # Reference notes §3.3 (a): y -> the first offered letter, any other key -> SPACE (cancel).
    yes, west = ord("y"), ord("h")
    assert answer_prompt("What do you want to eat? [fghi or ?*]") is None
    assert item_prompt_key("What do you want to eat? [fghi or ?*]", yes) == ord("f")
    assert item_prompt_key("What do you want to drink? [a-ce or ?*]", yes) == ord("a")
    assert item_prompt_key("What do you want to eat? [fghi or ?*]", west) == SPACE
    assert item_prompt_key("What do you want to eat? [*]", yes) == SPACE
    # Any other question passes the agent's key through.
    assert item_prompt_key("Really attack the newt? [yn] (n)", yes) == yes
    assert item_prompt_key("In what direction?", west) == west


def test_answer_prompt_follows_the_authors_yes_no_rule() -> None:
    # Reference notes §3.3 (d): NLE's SKIP_EXCEPTIONS plus "drink" stay with the agent.
    assert LEFT_TO_AGENT == ("eat", "attack", "direction?", "pray", "drink")
    left_to_agent = [
        "Really attack the newt? [yn] (n)",
        "Really attack the watchman? [yn] (n)",
        "Are you sure you want to pray? [yn] (n)",
        "There is a newt corpse here; eat it? [ynq] (n)",
        "There are 2 lichen corpses here; eat one? [ynq] (n)",
        "Continue eating? [yn] (n)",
        "You're having a hard time getting all of it down.  Continue eating? [yn] (n)",
        "In what direction?",
        "Do you want to drink from the sink? [yn] (n)",  # any lowercase "drink" would do
    ]
    for prompt in left_to_agent:
        assert answer_prompt(prompt) is None, prompt
    declined = [
        "Beware, there will be no return!  Still climb? [yn] (n)",
        "Do you want your possessions identified? [ynq] (y)",
        "Really quit? [yn] (n)",
        "Itemized billing? [ynq] (q)",
        "There is an open door here.  Really save? [yn] (n)",
        # NLE matches case-sensitively: NetHack's fountain and sink questions say "Drink".
        "Drink from the fountain? [yn] (n)",
        "Drink from the sink? [yn] (n)",
        "In what direction do you want to dig? [hjkl or .]",  # not "direction?"
    ]
    for prompt in declined:
        assert answer_prompt(prompt) == ESC, prompt


def test_eat_prompt_waits_for_the_agents_yes(envs: list[gym.Env]) -> None:
    env = new_env(envs)
    obs, _ = env.reset()
    turn = obs["blstats"][nethack.NLE_BL_TIME]
    _, _, _, _, info = env.step(EAT)
    assert info["caption"].startswith("What do you want to eat?"), info["captions"]
    obs, _, _, _, info = env.step(ACTION[ord("h")])  # not y: cancelled, no time passes
    assert obs["blstats"][nethack.NLE_BL_TIME] == turn
    assert "What do you want to eat?" not in info["caption"], info["captions"]
    env.step(EAT)
    obs, _, _, _, _ = env.step(YES)
    assert obs["blstats"][nethack.NLE_BL_TIME] > turn  # the first food item was eaten


def test_pray_question_is_left_to_the_agent(envs: list[gym.Env]) -> None:
    question = "Are you sure you want to pray? [yn] (n)"
    env = new_env(envs)
    env.reset()
    _, _, _, _, info = env.step(PRAY)
    assert info["macro_keys"] == 1 and info["captions"] == [question]
    _, _, _, _, info = env.step(ACTION[ord("h")])  # answers nothing: still at the question
    assert info["captions"] == [question]
    _, _, _, _, info = env.step(NO)
    assert info["captions"] == [question + " n"]
    env.step(PRAY)
    _, _, _, _, info = env.step(YES)
    assert info["captions"][0].startswith("You begin praying")


def test_other_yes_no_questions_are_declined(envs: list[gym.Env]) -> None:
    # Climbing out of the dungeon from level 1 would end the game: ESC declines it.
    env = new_env(envs)
    env.reset()
    _, _, terminated, _, info = env.step(UP)
    assert not terminated
    assert info["captions"][0] == "Beware, there will be no return!"
    assert info["caption"].endswith("Still climb? [yn] (n) n")


def test_fountain_question_is_declined_and_a_potion_drunk(envs: list[gym.Env]) -> None:
    env = new_env(envs, wizard=True)
    env.reset()
    raw_keys(env, ["l", nethack.C("w"), *"fountain\r"])  # wizard wish: a fountain underfoot
    _, _, _, _, info = env.step(ACTION[Command.QUAFF])
    # q, ESC at "Drink from the fountain? [yn] (n)"; then the agent's y picks the first potion.
    assert info["macro_keys"] == 2
    assert info["caption"].startswith("What do you want to drink?"), info["captions"]
    _, _, _, _, info = env.step(YES)
    assert info["captions"] == ["You feel better."]  # the monk's potion of healing


def test_cast_macro_picks_the_first_spell(envs: list[gym.Env]) -> None:
    env = new_env(envs)
    env.reset()
    _, _, _, _, info = env.step(CAST)
    assert info["macro_keys"] == 2  # Z, then "a" in the spell menu
    assert info["caption"] and "Choose which spell" not in info["caption"]


def test_pickup_macro_takes_the_first_item_of_a_pile(envs: list[gym.Env]) -> None:
    env = new_env(envs)
    env.reset()
    raw_keys(env, ["l", "d", "f", "d", "g"])  # off the stairs, drop two stacks
    _, _, _, _, info = env.step(PICKUP)
    assert info["macro_keys"] == 3  # ",", "a", Enter
    assert info["caption"].startswith("g - "), info["captions"]  # the first menu entry


def test_enhance_macro_closes_the_skill_list(envs: list[gym.Env]) -> None:
    macro = MacroWrapper(KeyNLE(seed=1))
    envs.append(macro)
    macro.reset()
    macro._begin_step()
    macro._enhance()  # nothing to advance at turn 1: #enhance only lists skills
    assert macro._keys == 2  # M-e, then ESC
    assert not macro._obs["misc"].any()  # back at the command prompt


def test_seeded_resets_are_reproducible(envs: list[gym.Env]) -> None:
    def rollout(env: gym.Env, **reset_kwargs: int) -> list[str]:
        obs, info = env.reset(**reset_kwargs)
        captions = [*info["captions"], str(obs["glyphs"].sum())]
        for action in [SEARCH, EAT, UP, PRAY]:
            obs, _, _, _, info = env.step(action)
            captions += [*info["captions"], str(obs["glyphs"].sum())]
        return captions

    a, b = new_env(envs, seed=5), new_env(envs, seed=5)
    first = rollout(a)
    assert rollout(b) == first
    assert rollout(a) != first  # the next episode is a new game
    assert rollout(a, seed=5) == first  # reset(seed=...) restarts the sequence


# Tasks ------------------------------------------------------------------------------------------


def test_task_registry() -> None:
    assert set(TASKS) == {"score", "oracle", "staircase_lvl3", "staircase_lvl4"}
    assert TASKS["score"].ext_coeff == 0.1
    assert {TASKS[t].ext_coeff for t in ("oracle", "staircase_lvl3", "staircase_lvl4")} == {10.0}
    assert (TASKS["staircase_lvl3"].target_depth, TASKS["staircase_lvl4"].target_depth) == (3, 4)
    reward_free = get_task("score", ext_coeff=0.0)
    assert reward_free.ext_coeff == 0.0 and TASKS["score"].ext_coeff == 0.1
    with pytest.raises(ValueError, match="unknown task"):
        get_task("staircase_lvl9")


def test_score_reward_is_the_score_delta(envs: list[gym.Env]) -> None:
    assert score_reward(5.0, 10, 11, -0.01) == 5.0
    assert score_reward(0.0, 10, 10, -0.01) == -0.01

    env = new_env(envs, seed=3)
    rng = np.random.default_rng(0)
    obs, _ = env.reset()
    changes = 0
    for _ in range(2000):
        prev = obs["blstats"].copy()
        obs, reward, terminated, truncated, _ = env.step(int(rng.choice(MOVES)))
        if terminated or truncated:
            obs, _ = env.reset()
            continue
        delta = obs["blstats"][nethack.NLE_BL_SCORE] - prev[nethack.NLE_BL_SCORE]
        frozen = obs["blstats"][nethack.NLE_BL_TIME] == prev[nethack.NLE_BL_TIME]
        assert reward == pytest.approx(delta - 0.01 * frozen)
        changes += delta != 0
        if changes >= 2:
            break
    assert changes >= 2, "a random walk picks up gold or kills something"


def test_staircase_success_rule() -> None:
    assert staircase_success(2, 3, 3, by_stairs=True)
    assert not staircase_success(2, 3, 3, by_stairs=False)  # trap door, hole, level teleport
    assert not staircase_success(1, 2, 3, by_stairs=True)
    assert not staircase_success(3, 4, 3, by_stairs=True)  # already past the target
    assert not staircase_success(4, 3, 3, by_stairs=True)  # coming back up
    assert descended_stairs(["You swap places with your kitten.", "You descend the stairs."])
    assert not descended_stairs(["A trap door opens up under you!", ""])


def test_staircase_task_on_a_real_game(envs: list[gym.Env]) -> None:
    env = new_env(envs, task="staircase_lvl3", seed=1, wizard=True)
    env.reset()
    raw_keys(env, [nethack.C("v"), *"3\r"])  # wizard level teleport: not by the stairs
    _, reward, terminated, _, info = env.step(SEARCH)
    assert (reward, terminated, info["success"]) == (0.0, False, False)

    env.reset()
    raw_keys(env, [nethack.C("v"), *"2\r", nethack.C("f")])  # to level 2, map it
    env.step(SEARCH)
    raw_keys(env, "_>.")  # travel to the down stairs
    obs, reward, terminated, _, info = env.step(DOWN)
    assert obs["blstats"][nethack.NLE_BL_DEPTH] == 3
    assert "You descend the stairs." in info["captions"]
    assert (reward, terminated, info["success"]) == (50.0, True, True)


def test_oracle_adjacency_rule() -> None:
    glyphs = np.full((21, 79), nethack.GLYPH_CMAP_OFF, dtype=np.int16)
    x, y = 40, 10
    for dx in (-1, 0, 1):
        for dy in (-1, 0, 1):
            if dx or dy:
                g = glyphs.copy()
                g[y + dy, x + dx] = ORACLE_GLYPH
                assert oracle_adjacent(g, x, y)
    far = glyphs.copy()
    far[y + 2, x] = ORACLE_GLYPH
    assert not oracle_adjacent(far, x, y)
    pet_oracle = glyphs.copy()
    pet_oracle[y, x + 1] = nethack.GLYPH_PET_OFF + ORACLE_GLYPH - nethack.GLYPH_MON_OFF
    assert not oracle_adjacent(pet_oracle, x, y)
    corner = glyphs.copy()
    corner[1, 1] = ORACLE_GLYPH
    assert oracle_adjacent(corner, 0, 0)  # NLE's own slice is empty at the map edge


def test_oracle_task_on_a_real_game(envs: list[gym.Env]) -> None:
    env = new_env(envs, task="oracle", seed=3, wizard=True)
    env.reset()
    _, reward, terminated, _, _ = env.step(SEARCH)
    assert (reward, terminated) == (0.0, False)
    raw_keys(env, [nethack.C("g"), *"Oracle\r", "y"])  # wizard genesis next to the hero
    _, reward, terminated, _, info = env.step(SEARCH)
    assert (reward, terminated, info["success"]) == (50.0, True, True)
    assert info["episode_stats"]["success"] == 1.0


# Episode stats ----------------------------------------------------------------------------------


def test_count_kills() -> None:
    captions = ["You kill the newt!", "You destroy the kobold zombie!  You kill it!"]
    assert count_kills([*captions, "Your kitten kills the jackal.", "You miss the newt."]) == 3


def test_count_gold_pickups() -> None:
    captions = ["$ - 6 gold pieces.", "You swap places with your kitten.  $ - 1 gold piece."]
    others = ["The kitten picks up a gold piece.", "You see here 5 gold pieces."]
    assert count_gold_pickups([*captions, *others]) == 2


def monster_glyph(name: str) -> int:
    for glyph in range(nethack.GLYPH_MON_OFF, nethack.GLYPH_PET_OFF):
        if nethack.permonst(nethack.glyph_to_mon(glyph)).mname == name:
            return glyph
    raise LookupError(name)


COMPASS = {
    (0, -1): "k", (0, 1): "j", (1, 0): "l", (-1, 0): "h",
    (1, -1): "u", (-1, -1): "y", (1, 1): "n", (-1, 1): "b",
}  # fmt: skip


def test_kills_reach_the_episode_stats(envs: list[gym.Env]) -> None:
    env = new_env(envs, seed=1, wizard=True, max_episode_steps=25)
    env.reset()
    obs = raw_keys(env, [nethack.C("g"), *"newt\r"])  # wizard genesis next to the hero
    newt = monster_glyph("newt")
    info: dict = {}
    for _ in range(25):
        x, y = obs["blstats"][nethack.NLE_BL_X], obs["blstats"][nethack.NLE_BL_Y]
        ys, xs = np.nonzero(obs["glyphs"] == newt)
        near = [(int(a - x), int(b - y)) for a, b in zip(xs, ys, strict=True)]
        step = next((d for d in near if d in COMPASS), (0, 0))
        action = ACTION[ord(COMPASS[step])] if step != (0, 0) else SEARCH
        obs, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            break
    assert info["episode_stats"]["kills"] >= 1


def test_episode_stats_after_a_short_random_episode(envs: list[gym.Env]) -> None:
    env = new_env(envs, seed=4, max_episode_steps=150)
    rng = np.random.default_rng(1)
    env.reset()
    steps, info = 0, {}
    terminated = truncated = False
    while not (terminated or truncated):
        _, _, terminated, truncated, info = env.step(int(rng.choice(MOVES)))
        steps += 1
        assert ("episode_stats" in info) == (terminated or truncated)
    stats = info["episode_stats"]
    assert tuple(stats) == STAT_FIELDS
    assert stats["episode_length"] == steps <= 150
    assert stats["death"] == float(terminated) and stats["success"] == 0.0
    assert stats["experience_level"] >= 1 and stats["dungeon_level"] >= 1
    assert stats["max_dungeon_level"] >= stats["dungeon_level"]
    assert 5 <= stats["squares_visited"] <= steps + 1  # it moved, at most one new square a step
    # Squares seen: at least those stood on, at most the whole map of each level visited.
    assert stats["squares_visited"] <= stats["scout"] <= 21 * 79 * stats["max_dungeon_level"]
    assert stats["gold"] >= 0 and stats["kills"] >= 0 and stats["score"] >= 0
    assert stats["gold_pickups"] >= 0


def level_blstats(dnum: int, dlevel: int, x: int = 1, y: int = 1) -> np.ndarray:
    blstats = np.zeros(nethack.BLSTATS_SHAPE, dtype=np.int64)
    blstats[nethack.NLE_BL_DNUM], blstats[nethack.NLE_BL_DLEVEL] = dnum, dlevel
    blstats[nethack.NLE_BL_DEPTH] = dlevel
    blstats[nethack.NLE_BL_X], blstats[nethack.NLE_BL_Y] = x, y
    return blstats


def seen_map(squares: int) -> np.ndarray:
    """A glyphs map with ``squares`` squares that are not blank stone."""
    glyphs = np.full(nethack.OBSERVATION_DESC["glyphs"]["shape"], nethack.GLYPH_CMAP_OFF, np.int16)
    glyphs.flat[:squares] = nethack.GLYPH_CMAP_OFF + 19  # any other glyph (a room floor)
    return glyphs


def test_scout_counts_the_squares_seen_on_each_level() -> None:
    stats = EpisodeStats()
    level1, level2, mines2 = level_blstats(0, 1), level_blstats(0, 2), level_blstats(2, 2)
    for blstats, seen in [(level1, 10), (level1, 30), (level2, 5), (mines2, 7), (level1, 25)]:
        stats.observe(blstats, seen_map(seen), [], in_game=True)
    stats.observe(level_blstats(0, 0), seen_map(500), [], in_game=False)  # game over: ignored
    summary = stats.summary(success=False, death=True)
    # The last map of each level counts (level 1: 25, not its maximum 30), summed over levels;
    # the Mines' level 2 is not the main dungeon's level 2.
    assert summary["scout"] == 25 + 5 + 7
    assert summary["squares_visited"] == 3  # (1, 1) on each of the three levels
    stats.reset()
    assert stats.summary(success=False, death=False)["scout"] == 0


def test_scout_on_a_real_game_is_the_map_seen(envs: list[gym.Env]) -> None:
    env = new_env(envs, max_episode_steps=1)
    env.reset()
    obs, _, _, truncated, info = env.step(SEARCH)
    seen = np.count_nonzero(obs["glyphs"] != nethack.GLYPH_CMAP_OFF)
    assert truncated and seen > 9  # the first room, not just the hero's neighbourhood
    assert info["episode_stats"]["scout"] == seen
    assert info["episode_stats"]["squares_visited"] == 1
