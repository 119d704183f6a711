"""How many rewarded captions only appear on a ``--More--`` page (docs/trainer.md, departures).

    OMP_NUM_THREADS=1 .venv/bin/python bench/more_pages.py --steps 30000

The authors' env let NLE dismiss ``--More--`` pages, so the reward only ever saw each step's
last message. Ours keeps every page as a caption (``info["captions"]``). A uniformly random agent
plays the Score task; for each pattern the table counts the steps whose captions match it, and
how many of those match only on an earlier caption of the step (a page, or a message shown with an
auto-answered question), i.e. the ones the authors' reward would never have seen.
"""

import argparse
import re

import numpy as np

from trainer.envs.factory import make_env

PATTERNS = ("You kill", "gold pieces", "Welcome to experience level")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=30_000)
    parser.add_argument("--seed", type=int, default=7)
    args = parser.parse_args()

    env = make_env("score", seed=args.seed, max_episode_steps=5_000)
    rng = np.random.default_rng(args.seed)
    env.reset()
    matched = dict.fromkeys(PATTERNS, 0)
    hidden = dict.fromkeys(PATTERNS, 0)
    earlier_captions = 0
    for step in range(1, args.steps + 1):
        _, _, terminated, truncated, info = env.step(int(rng.integers(env.action_space.n)))
        *earlier, last = info["captions"]
        earlier_captions += len(earlier)
        for pattern in PATTERNS:
            in_earlier = any(re.search(pattern, c) for c in earlier)
            in_last = re.search(pattern, last) is not None
            matched[pattern] += in_earlier or in_last
            hidden[pattern] += in_earlier and not in_last
        if terminated or truncated:
            env.reset()
        if step % 10_000 == 0:
            print(f"[bench] {step:,}/{args.steps:,} steps", flush=True)

    print(
        f"\n{args.steps:,} random steps, Score, seed {args.seed}; {earlier_captions:,} captions "
        "came before their step's last message\n"
    )
    print("| caption | steps with it | only before the last message | share |")
    print("|---|---|---|---|")
    for pattern in PATTERNS:
        share = f"{hidden[pattern] / matched[pattern]:.0%}" if matched[pattern] else "–"
        print(f"| {pattern} | {matched[pattern]} | {hidden[pattern]} | {share} |")


if __name__ == "__main__":
    main()
