"""Does an intrinsic reward teach? Reward-free NetHack, scripted labels, each method against `none`.

    OMP_NUM_THREADS=1 .venv/bin/python bench/learning.py --steps 500000 --seeds 1 2 \
        --out bench-results/learning

Every run is the Score task with extrinsic coefficient 0 (the paper's reward-free setting), so
the agent learns from the intrinsic reward alone, at the method's reward-free beta (the trainer's
default: the sparse tasks' beta). Labels come from ``trainer.labels.ScriptedLabelSource``, the
LLM's stand-in: a caption saying the hero killed, picked up gold or gained a level
(``trainer.labels.SCRIPTED_HELPFUL``) is helpful, and pairs prefer it. The rewarded behaviours
are therefore the hero's kills and gold pickups, what the tables read; `none` learns
from nothing, so its agent is the baseline any teaching method must beat.

For each method the table gives, over the episodes that ended in the last ``--tail`` (20%) of each
run's env steps, pooled over seeds, the mean and a 95% t interval of the rewarded behaviours (kills,
gold in the purse and gold pickups per episode) and the paper's progress metrics (experience level,
dungeon level, scout, episode length), and the difference to `none` with its 95% Welch interval. A
second table gives the same behaviours per 1,000 env steps: an agent that lives longer kills more
per episode without killing more often, and reward-free agents' episode lengths differ by tenfold
between seeds. A third treats each seed as one observation (its tail's mean per episode and rate per
1,000 steps), with 95% t intervals over seeds and Welch intervals against `none`'s seeds: a
reward-free baseline drifts to a different behaviour in every seed (tail kills per episode 0.04-1.13
over five `none` seeds, docs/benchmarks.md), so pooling episodes of one or two seeds understates the
uncertainty that matters, and a method teaches only where this table says so. A fourth compares them
at equal episode length (bins of agent steps): per episode favours agents that live longer, per step
penalises them where a level's supply is finite (gold), so a method that teaches beats `none` within
each bin. A fifth follows each run through blocks of ``--block`` env steps (kills, gold and gold
pickups per 1k, the mean r_int and the share of captions paid), where teaching starts or fades. A
sixth reads each run's last traced episodes for what r_int paid: the scripted rule's captions, the
blank message, or other captions. A seventh shows what each reward model had learned by the
end (``oni_rm_*``: updates, held-out accuracy, balanced accuracy, recall, whether it beats
chance) and the intrinsic reward it paid.

Runs live under ``--out`` (one directory per method and seed); a run already finished there is
not trained again, so the bench resumes after an interruption and ``--report-only`` reprints the
tables. ``--preset cdgpt5 --device gpu`` runs the same on a GPU box.
"""

import argparse
import json
import math
import os
import random
import statistics
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from oni_core.clocks import HOST, clock_of_run
from oni_core.run_layout import METRICS_FILE, RUN_CONFIG, TRACES_DIR
from trainer.labels import ScriptedLabelSource
from trainer.methods import METHODS
from trainer.traces.store import list_episodes, read_episode

BEHAVIOURS = ("kills", "gold", "gold_pickups")  # gold: how much; gold_pickups: how often
RM_METHODS = ("classification", "ranking")  # the methods with a reward model
PROGRESS = ("experience_level", "max_dungeon_level", "scout", "episode_length")
RM_KEYS = (
    ("updates", "oni_rm_updates"),
    ("val acc", "oni_rm_val_accuracy"),
    ("bal acc", "oni_rm_val_balanced_accuracy"),
    ("recall", "oni_rm_val_recall"),
    ("val loss", "oni_rm_val_loss"),
    ("learned", "oni_rm_learned"),
)


@dataclass(frozen=True)
class Run:
    method: str
    seed: int

    @property
    def name(self) -> str:
        return f"{self.method}-s{self.seed}"


def records(out: Path) -> list[dict]:
    path = out / METRICS_FILE
    if not path.exists():
        return []
    run = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    # An episode recorded before a behaviour was measured reads as nan for it.
    missing = dict.fromkeys(BEHAVIOURS, math.nan)
    return [missing | r if r["kind"] == "episode" else r for r in run]


def finished(out: Path, steps: int) -> bool:
    return any(r["kind"] == "summary" and r["env_step"] >= steps for r in records(out))


def train(run: Run, out: Path, args: argparse.Namespace) -> float:
    """Trains (or resumes) one run; returns its wall time in seconds."""
    cmd = [
        sys.executable, "-m", "backend.cli", "train", "--out", str(out), "--steps", str(args.steps),
        "--task", "score", "--ext-coeff", "0", "--method", run.method, "--seed", str(run.seed),
        "--label-source", "scripted", "--preset", args.preset, "--device", args.device,
        "--save-every-sec", "300", *args.extra,
    ]  # fmt: skip
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    start = time.monotonic()
    with (out.parent / f"{run.name}.log").open("a") as log:
        done = subprocess.run(cmd, env=env, timeout=args.timeout, stdout=log, stderr=log)
    if done.returncode != 0:
        sys.exit(f"{run.name} failed ({done.returncode}); see {out.parent / f'{run.name}.log'}")
    return time.monotonic() - start


def tail_episodes(out: Path, steps: int, tail: float) -> list[dict]:
    run = records(out)
    last = max((r["env_step"] for r in run), default=steps)
    start = (1 - tail) * max(last, steps)
    return [r for r in run if r["kind"] == "episode" and r["env_step"] >= start]


def last_train(out: Path) -> dict:
    trains = [r for r in records(out) if r["kind"] == "train"]
    return trains[-1] if trains else {}


def t95(n: int) -> float:
    """Two-sided 95% quantile of Student's t with n degrees of freedom (n >= 1)."""
    table = {1: 12.71, 2: 4.30, 3: 3.18, 4: 2.78, 5: 2.57, 10: 2.23, 20: 2.09, 30: 2.04}
    for dof in sorted(table, reverse=True):
        if n >= dof:
            return table[dof] if dof < 30 or n < 60 else 1.96
    return table[1]


def mean_ci(values: list[float]) -> tuple[float, float]:
    if any(math.isnan(v) for v in values):  # a run recorded before the behaviour was measured
        return math.nan, math.nan
    if len(values) < 2:
        return (values[0] if values else math.nan), math.nan
    return statistics.fmean(values), t95(len(values) - 1) * statistics.stdev(values) / math.sqrt(
        len(values)
    )


def rate(episodes: list[dict], key: str) -> float:
    """``key`` per 1,000 env steps over the episodes: a ratio of sums, so long episodes weigh
    as much as the steps they took."""
    steps = sum(e["episode_length"] for e in episodes)
    return 1000 * sum(e[key] for e in episodes) / steps if steps else math.nan


def rate_diff(a: list[dict], b: list[dict], key: str, draws: int = 2000) -> tuple[float, float]:
    """rate(a) - rate(b) and the half-width of a 95% bootstrap interval over episodes."""
    if len(a) < 2 or len(b) < 2:
        return math.nan, math.nan
    rng = random.Random(0)
    diffs = sorted(
        rate(rng.choices(a, k=len(a)), key) - rate(rng.choices(b, k=len(b)), key)
        for _ in range(draws)
    )
    low, high = diffs[int(0.025 * draws)], diffs[int(0.975 * draws) - 1]
    return rate(a, key) - rate(b, key), (high - low) / 2


def welch_diff(a: list[float], b: list[float]) -> tuple[float, float]:
    """mean(a) - mean(b) and the half-width of its 95% Welch interval."""
    if len(a) < 2 or len(b) < 2 or any(math.isnan(v) for v in (*a, *b)):
        return math.nan, math.nan
    va, vb = statistics.variance(a) / len(a), statistics.variance(b) / len(b)
    se = math.sqrt(va + vb)
    if se == 0:
        return statistics.fmean(a) - statistics.fmean(b), 0.0
    dof = (va + vb) ** 2 / (va**2 / (len(a) - 1) + vb**2 / (len(b) - 1))
    return statistics.fmean(a) - statistics.fmean(b), t95(int(dof)) * se


def report(args: argparse.Namespace, wall: dict[str, float]) -> None:
    # method -> each seed's tail episodes (a seed that has none is left out)
    tails = {
        m: [
            eps
            for s in args.seeds
            if (eps := tail_episodes(args.out / f"{m}-s{s}", args.steps, args.tail))
        ]
        for m in args.methods
    }
    episodes = {m: [e for eps in seeds for e in eps] for m, seeds in tails.items()}
    keys = (*BEHAVIOURS, *PROGRESS)
    clock_line(args)
    print(f"\nlast {args.tail:.0%} of each run's env steps; mean ± 95% t interval over episodes of"
          f" seeds {args.seeds}; Δ: difference to none ± 95% Welch interval")  # fmt: skip
    head = (
        f"| method | beta | rm share | episodes | {' | '.join(keys)} | "
        + " | ".join(f"Δ {k}" for k in BEHAVIOURS)
        + " | teaches |"
    )
    print(head)
    print("|" + "---|" * (head.count("|") - 1))
    for method in args.methods:
        eps = episodes[method]
        config = _config(args.out / f"{method}-s{args.seeds[0]}")
        beta, share = config.get("oni_beta", math.nan), config.get("oni_rm_cpu_share", math.nan)
        cells = [f"{m:.2f} ± {h:.2f}" for m, h in (mean_ci([e[k] for e in eps]) for k in keys)]
        deltas, teaches = [], []
        for k in BEHAVIOURS:
            d, h = welch_diff([e[k] for e in eps], [e[k] for e in episodes.get("none", [])])
            deltas.append(f"{d:+.2f} ± {h:.2f}")
            teaches.append(d - h > 0)
        verdict = "—" if method == "none" else ("yes" if any(teaches) else "no")
        share_cell = f"{share:g}" if method in RM_METHODS else "—"
        print(f"| {method} | {beta:g} | {share_cell} | {len(eps)} | {' | '.join(cells)} | "
              f"{' | '.join(deltas)} | {verdict} |")  # fmt: skip
    print("\nper 1,000 env steps over the same episodes; Δ ± 95% bootstrap interval over episodes")
    head = "| method | steps | " + " | ".join(f"{k} / 1k | Δ {k} / 1k" for k in BEHAVIOURS) + " |"
    print(head)
    print("|" + "---|" * (head.count("|") - 1))
    for method in args.methods:
        eps = episodes[method]
        cells = []
        for k in BEHAVIOURS:
            d, h = rate_diff(eps, episodes.get("none", []), k)
            cells += [f"{rate(eps, k):.2f}", f"{d:+.2f} ± {h:.2f}"]
        steps = int(sum(e["episode_length"] for e in eps))
        print(f"| {method} | {steps:,} | {' | '.join(cells)} |")
    seed_table(args.methods, tails)
    length_table(args.methods, episodes)
    block_table(args)
    paid_table(args)
    print("\nat the end of each run (seeds separated by /)")
    head = ("| method | " + " | ".join(k for k, _ in RM_KEYS) +
            " | r_int mean | labels | steps/s | wall |")  # fmt: skip
    print(head)
    print("|" + "---|" * (head.count("|") - 1))
    for method in args.methods:
        lasts = [last_train(args.out / f"{method}-s{s}") for s in args.seeds]
        cols = ["/".join(_fmt(t.get(key)) for t in lasts) for _, key in RM_KEYS]
        cols.append("/".join(_fmt(t.get("oni_intrinsic_reward_mean"), 4) for t in lasts))
        cols.append("/".join(_fmt(t.get("oni_pairs", t.get("oni_labels")), 0) for t in lasts))
        fps = [_summary_fps(args.out / f"{method}-s{s}") for s in args.seeds]
        cols.append("/".join(_fmt(f, 0) for f in fps))
        walls = [wall.get(f"{method}-s{s}") for s in args.seeds]
        cols.append("/".join(_fmt(w / 60 if w else None, 0) + "m" for w in walls))
        print(f"| {method} | {' | '.join(cols)} |")


def clock_line(args: argparse.Namespace) -> None:
    """The day NetHack's clock showed in each run: runs on different days are different
    experiments (docs/trainer.md, "NetHack's clock")."""
    runs = [f"{m}-s{s}" for s in args.seeds for m in args.methods]
    clocks = {r: clock_of_run(_config(args.out / r)) for r in runs
              if (args.out / r / RUN_CONFIG).exists()}  # fmt: skip
    if len(set(clocks.values())) > 1:
        given = ", ".join(f"{run} {clock}" for run, clock in clocks.items())
        print(f"\nNetHack's clock differs between these runs, which then compare two experiments: "
              f"{given}")  # fmt: skip
    elif clocks:
        print(f"\nNetHack's clock: {next(iter(clocks.values()))} in every run")
    if HOST in clocks.values():
        print("(host: the date each run ran on, which the rows cannot say)")


def seed_means(seeds: list[list[dict]]) -> dict[str, list[float]]:
    """Per seed's tail episodes: their mean per episode and rate per 1k steps of each rewarded
    behaviour (keys ``kills``, ``kills / 1k``, ...)."""
    means: dict[str, list[float]] = {}
    for eps in seeds:
        for k in BEHAVIOURS:
            means.setdefault(k, []).append(statistics.fmean(e[k] for e in eps))
            means.setdefault(f"{k} / 1k", []).append(rate(eps, k))
    return means


def seed_table(methods: list[str], tails: dict[str, list[list[dict]]]) -> None:
    keys = [key for k in BEHAVIOURS for key in (k, f"{k} / 1k")]
    print("\nacross seeds (each seed's tail is one observation): mean ± 95% t interval over "
          "seeds; Δ: difference to none ± 95% Welch interval over seeds")  # fmt: skip
    head = "| method | seeds | " + " | ".join(f"{k} | Δ {k}" for k in keys) + " | teaches |"
    print(head)
    print("|" + "---|" * (head.count("|") - 1))
    baseline = seed_means(tails.get("none", []))
    for method in methods:
        means = seed_means(tails[method])
        cells, teaches = [], []
        for k in keys:
            m, h = mean_ci(means.get(k, []))
            d, dh = welch_diff(means.get(k, []), baseline.get(k, []))
            cells += [f"{m:.2f} ± {h:.2f}", f"{d:+.2f} ± {dh:.2f}"]
            teaches.append(d - dh > 0)
        verdict = "—" if method == "none" else ("yes" if any(teaches) else "no")
        print(f"| {method} | {len(means.get('kills', []))} | {' | '.join(cells)} | {verdict} |")


# Episode-length bins of length_table, in agent steps.
LENGTH_BINS = ((0, 300), (300, 1000), (1000, 3000), (3000, math.inf))


def length_table(methods: list[str], episodes: dict[str, list[dict]]) -> None:
    """The rewarded behaviours per episode at equal episode length. Per episode favours agents
    that live longer; per step penalises them where a level's supply is finite (gold: in `none`'s
    own episodes gold per episode levels off as they lengthen while gold per step falls), so a
    method that teaches should beat `none` within each bin."""
    spans = [f"{lo:g}–{hi:g}" if hi < math.inf else f"{lo:g}+" for lo, hi in LENGTH_BINS]
    print(f"\nby episode length (the tail episodes, pooled over seeds): {', '.join(BEHAVIOURS)}"
          " per episode (episodes)")  # fmt: skip
    print("| method | " + " | ".join(f"{span} steps" for span in spans) + " |")
    print("|" + "---|" * (len(spans) + 1))
    for method in methods:
        cells = []
        for lo, hi in LENGTH_BINS:
            inside = [e for e in episodes[method] if lo <= e["episode_length"] < hi]
            means = (statistics.fmean(e[k] for e in inside) if inside else math.nan
                     for k in BEHAVIOURS)  # fmt: skip
            cells.append(", ".join(f"{m:.2f}" for m in means) + f" ({len(inside)})")
        print(f"| {method} | {' | '.join(cells)} |")


def block_table(args: argparse.Namespace) -> None:
    """Each run's course: where in the run a method starts (or stops) teaching."""
    blocks = range(0, args.steps, args.block)
    print(
        f"\nby {args.block:,}-step block, each run: kills, gold, gold pickups / 1k (episodes "
        "that ended in the block); mean r_int a step and share of scored captions paid"
    )
    spans = (f"{b // 1000}k–{(b + args.block) // 1000}k" for b in blocks)
    head = "| run | " + " | ".join(spans) + " |"
    print(head)
    print("|" + "---|" * (head.count("|") - 1))
    for method in args.methods:
        for seed in args.seeds:
            run = records(args.out / f"{method}-s{seed}")
            if not run:
                continue
            cells = []
            for start in blocks:
                inside = [r for r in run if start <= r["env_step"] < start + args.block]
                eps = [r for r in inside if r["kind"] == "episode"]
                trains = [r for r in inside if r["kind"] == "train"]
                cell = ", ".join(f"{rate(eps, k):.2f}" for k in BEHAVIOURS)
                r_int = [t["oni_intrinsic_reward_mean"] for t in trains
                         if "oni_intrinsic_reward_mean" in t]  # fmt: skip
                paid = [t["oni_reward_sparsity"] for t in trains if "oni_reward_sparsity" in t]
                if r_int:
                    cell += f" ({statistics.fmean(r_int):.3f}"
                    cell += f", {statistics.fmean(paid):.0%})" if paid else ")"
                cells.append(cell)
            print(f"| {method}-s{seed} | {' | '.join(cells)} |")


def paid_by_caption(traces: Path) -> tuple[int, int, int, dict[str, float]]:
    """Over a run's kept traces: (traces, steps with an r_int, steps paid, r_int by caption).
    Each step's caption is its final message, the one the reward reads."""
    episodes = [read_episode(traces, e["id"]) for e in list_episodes(traces)]
    paid: dict[str, float] = {}
    steps = paid_steps = 0
    for episode in episodes:
        for pages, r_int in zip(episode["captions"][1:], episode["r_int"][1:], strict=True):
            if r_int is None:
                continue  # not yet in a learner batch
            steps += 1
            if r_int > 0:
                paid_steps += 1
                caption = pages[-1] if pages else ""
                paid[caption] = paid.get(caption, 0.0) + r_int
    return len(episodes), steps, paid_steps, paid


def paid_table(args: argparse.Namespace) -> None:
    """What each run's reward paid at its end, read from its traces (the trainer keeps each
    worker's latest episodes): a reward that teaches the rule's behaviours pays their captions,
    and one that pays the blank message (a step without a caption) pays the agent for nothing."""
    helpful = ScriptedLabelSource().label  # the rule the run's labels came from
    print("\nwhat r_int paid at the end of each run (its kept traces): steps, share of steps "
          "paid, r_int a step, and the share of r_int on the blank message, on the scripted "
          "rule's captions and on the rest (the rest's most paid caption)")  # fmt: skip
    print("| run | traces | steps | paid | r_int / step | blank | rule | rest | rest's top |")
    print("|---|---|---|---|---|---|---|---|---|")
    for method in (m for m in args.methods if m != "none"):
        for seed in args.seeds:
            traces = args.out / f"{method}-s{seed}" / TRACES_DIR
            if not traces.is_dir():
                continue
            n, steps, paid_steps, paid = paid_by_caption(traces)
            total = sum(paid.values())
            blank = paid.get("", 0.0)
            on_rule = {c for c in paid if helpful(c)}
            rest = {c: r for c, r in paid.items() if c and c not in on_rule}
            top = max(rest, key=rest.__getitem__) if rest else "–"
            paid_on_rule = sum(paid[c] for c in on_rule)
            shares = " | ".join(f"{x / total:.0%}" if total else "–"
                                for x in (blank, paid_on_rule, sum(rest.values())))  # fmt: skip
            print(f"| {method}-s{seed} | {n} | {steps:,} | {paid_steps / max(steps, 1):.1%} | "
                  f"{total / max(steps, 1):.3f} | {shares} | {top[:40]} |")  # fmt: skip


def _config(out: Path) -> dict:
    path = out / RUN_CONFIG  # Sample Factory's, with every oni_* option
    return json.loads(path.read_text()) if path.exists() else {}


def _summary_fps(out: Path) -> float | None:
    summaries = [r for r in records(out) if r["kind"] == "summary"]
    return summaries[-1]["fps"] if summaries else None


def _fmt(value: float | None, digits: int = 2) -> str:
    if value is None:
        return "–"
    return f"{value:,.{digits}f}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--steps", type=int, default=500_000)
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--methods", nargs="+", default=["none", "retrieval", "classification",
                        "ranking"], choices=sorted(METHODS))  # fmt: skip
    parser.add_argument("--preset", default="small")
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--tail", type=float, default=0.2, help="share of env steps reported")
    parser.add_argument("--block", type=int, default=100_000, help="env steps a block")
    parser.add_argument("--out", type=Path, default=Path("bench-results/learning"))
    parser.add_argument("--timeout", type=float, default=6 * 3600, help="per run, seconds")
    parser.add_argument("--report-only", action="store_true")
    parser.add_argument("extra", nargs="*", help="after --: more `oni train` arguments")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    wall_file = args.out / "wall.json"
    wall = json.loads(wall_file.read_text()) if wall_file.exists() else {}
    if not args.report_only:
        # Seed by seed, every method in turn: an interrupted bench has comparable rows.
        for seed in args.seeds:
            for method in args.methods:
                run = Run(method, seed)
                out = args.out / run.name
                if finished(out, args.steps):
                    continue
                print(f"[bench] {run.name}: training {args.steps:,} steps", flush=True)
                wall[run.name] = wall.get(run.name, 0.0) + train(run, out, args)
                wall_file.write_text(json.dumps(wall))
                print(f"[bench] {run.name}: {wall[run.name] / 60:.1f} min", flush=True)
    report(args, wall)


if __name__ == "__main__":
    main()
