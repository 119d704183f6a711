"""Episode traces: the recorder keeps every frame of the episodes it is told to, tags each step
for the learner, prunes to its bound; the learner's rewards join their steps; game over names
NetHack's own death reason."""

from pathlib import Path

import numpy as np
import pytest
from nle import nethack

from backend.cli import build_parser
from trainer.envs.base import KeyNLE
from trainer.envs.factory import make_env
from trainer.traces.recorder import NO_TAG, EpisodeRecorder
from trainer.traces.store import append_tagged_rewards, list_episodes, read_episode, read_frames


def _play(env: EpisodeRecorder, episodes: int, seed: int = 0) -> list[list[np.ndarray]]:
    """Random play; each episode's trace tags, the reset's first."""
    rng = np.random.default_rng(seed)
    tags = []
    for _ in range(episodes):
        obs, info = env.reset()
        episode = [info["trace_tag"]]
        done = False
        while not done:
            obs, _, terminated, truncated, info = env.step(int(rng.integers(env.action_space.n)))
            episode.append(info["trace_tag"])
            done = terminated or truncated
        tags.append(episode)
    return tags


def test_recorder_keeps_every_frame_of_its_episodes_and_prunes_to_its_bound(
    tmp_path: Path,
) -> None:
    env = EpisodeRecorder(
        make_env("score", seed=3, max_episode_steps=12), tmp_path, "w005", every=2, keep=2,
        tag_worker=5,
    )  # fmt: skip
    tags = _play(env, episodes=5)
    env.close()
    # Episodes 1, 3, 5 recorded; the bound keeps the newest two.
    assert sorted(m["id"] for m in list_episodes(tmp_path)) == ["w005-000003", "w005-000005"]
    assert not list(tmp_path.glob("w005-000001*"))

    for episode, trace in ((3, "w005-000003"), (5, "w005-000005")):
        steps = tags[episode - 1][1:]
        assert [t.tolist() for t in steps] == [[5, episode, s] for s in range(1, len(steps) + 1)]
        data = read_episode(tmp_path, trace)
        assert data["steps"] == len(steps) and data["frames"] == len(steps) + 1
        assert len(data["captions"]) == data["frames"] and data["actions"][0] is None
        assert data["end"] in ("death", "truncated") and data["source"] == "train"
        assert data["stats"]["episode_length"] == len(steps)
        frames = read_frames(tmp_path, trace, 0, 500)
        assert frames["total"] == data["frames"] and len(frames["frames"]) == data["frames"]
        assert all(len(f["rows"]) == 24 and len(f["rows"][0]) == 80 for f in frames["frames"])
        # The bottom line is NetHack's status line, as the agent saw it.
        assert "Dlvl:" in frames["frames"][-1]["rows"][23]
    # Untraced episodes' steps carry no tag; the reset after a traced episode names its last step.
    assert all((t == NO_TAG).all() for t in tags[1][1:])
    assert tags[1][0].tolist() == [5, 1, len(tags[0]) - 1]
    assert (tags[0][0] == NO_TAG).all()

    # A resumed trainer numbers on after the traces it finds, never into an old one's rewards.
    (tmp_path / "w005-000006.rewards.jsonl").write_text("")  # an episode cut by the stop
    resumed = EpisodeRecorder(
        make_env("score", seed=4, max_episode_steps=5), tmp_path, "w005", every=1, keep=5,
        tag_worker=5,
    )  # fmt: skip
    assert _play(resumed, episodes=1)[0][1].tolist() == [5, 7, 1]
    resumed.close()
    assert (tmp_path / "w005-000007.json").exists()


def test_learner_rewards_join_the_steps_their_tags_name(tmp_path: Path) -> None:
    env = EpisodeRecorder(
        make_env("score", seed=1, max_episode_steps=6), tmp_path, "w000", every=1, keep=5,
        tag_worker=0,
    )  # fmt: skip
    _play(env, episodes=1)
    env.close()
    # A batch of 2 rollouts x 3 steps: two steps of the trace, one of an episode never written,
    # the rest untraced.
    tags = np.full((2, 3, 3), -1.0, dtype=np.float32)
    tags[0, 1] = (0, 1, 2)
    tags[1, 2] = (0, 1, 5)
    tags[1, 0] = (0, 9, 1)
    r_int = np.arange(6, dtype=np.float32).reshape(2, 3)
    total = r_int * 10
    assert append_tagged_rewards(tmp_path, tags, r_int, total) == 3
    data = read_episode(tmp_path, "w000-000001")
    assert data["r_int"][2] == 1.0 and data["total"][2] == 10.0
    assert data["r_int"][5] == 5.0 and data["total"][5] == 50.0
    assert [data["r_int"][i] for i in (0, 1, 3, 4, 6)] == [None] * 5
    assert append_tagged_rewards(tmp_path, np.full((4, 3), -1.0), np.zeros(4), np.zeros(4)) == 0


def test_game_over_reports_the_reason_nethack_logged(tmp_path: Path) -> None:
    env = KeyNLE(seed=1)
    env.reset()
    _, _, done, _, info = env.step(int(nethack.Command.QUIT))
    assert not done and "death_reason" not in info
    _, _, done, _, info = env.step(ord("y"))  # "Really quit?"
    assert done and info["death_reason"] == "quit"
    env.close()
    # With a savedir (ttyrecs, as `oni eval --ttyrec` writes them) NetHack logs beside them.
    env = KeyNLE(seed=1, savedir=str(tmp_path), save_ttyrec_every=1)
    env.reset()
    env.step(int(nethack.Command.QUIT))
    assert env.step(ord("y"))[4]["death_reason"] == "quit"
    env.close()
    assert list(tmp_path.glob("*.ttyrec*"))


def test_oni_eval_refuses_what_it_cannot_play(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    def refused(*argv: str) -> str:
        args = build_parser().parse_args(["eval", *argv])
        assert args.func(args) == 2
        return capsys.readouterr().err

    assert "holds no trained run" in refused("--run", str(tmp_path))
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "config.json").write_text("{}")
    assert "has no checkpoint yet" in refused("--run", str(tmp_path))
    assert "--episodes must be at least 1" in refused("--run", str(tmp_path), "--episodes", "0")
    assert "--checkpoint: no such file" in refused(
        "--run", str(tmp_path), "--checkpoint", str(tmp_path / "x.pth")
    )
    assert "--task: unknown task 'chess'" in refused("--run", str(tmp_path), "--task", "chess")
    assert not (tmp_path / "traces").exists()
