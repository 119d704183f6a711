"""Training throughput of every reward method against `none` (scripted labels), in one run.

    OMP_NUM_THREADS=1 .venv/bin/python bench/throughput.py --steps 40000 --repeats 5 --beta 0

Each configuration trains from scratch in its own directory for the same number of env steps.
All the configurations of a repeat train at once and share the machine by turns of ``--slice``
seconds (bench/time_sliced.py): each runs alone on every core in its turn, so a host whose speed
wanders (this VM's by ±15% from minute to minute) slows every row alike, where runs made one
after another differed by more than the few percent under test. The first row, ``none``, is
there twice: the second copy's ratio to the first is the resolution of the table on that day.
``--repeats`` repeats, each in an order rotated by one; the table gives medians. env steps/s is
the steady-state rate: env steps per second of the trainer's own turns between its train
records after the first ``--warmup`` fraction of the run (start-up and the first batches are not
what a long run sees), up to when the first trainer of the repeat finished. Beside the ratio of
the medians, the table gives the median of each repeat's own ratio, and the CPU seconds the
trainer's processes spent per env step over the whole run (the hypervisor's steal is shown too).
The CPU view counts the feedback thread's work even where it used cycles that would have gone
idle, so it bounds a method's cost from above.

Labels are scripted (``trainer.labels.ScriptedLabelSource``: a caption matching its rule is 1;
pairs prefer the matching caption), so new labels arrive with every batch: the reward
model's busiest case. "rm steps / 1k" (reward-model gradient steps per 1,000 env steps) shows
what the reward model got in return; a ratio near 1 from a starved reward model would mean
nothing. "reward ms" is the learner's time in the intrinsic reward per batch, the median over
the train records (a turn may end inside one; the budget: at most 2% of the learner's time);
"rm CPU s / 1k" the reward model's threads' CPU seconds per 1,000 env steps, training and
publishing; "rm steps / update" the same per APPO update (the paper's
continuous phase takes one); "floor steps / 1k" the part of them the floor thread took at normal
priority because the feedback thread's cycles did not deliver them (trainer/rewards/pace.py).
``--rm-priorities`` and ``--rm-cpu-shares`` give each reward-model method a row per priority
and per share of the feedback thread (``--rm-cpu-share``: it rests (1/share - 1) times as long
as each of its sessions took). ``--busy N`` keeps N more processes spinning at normal
priority through every run, a machine kept fully busy, where spare cycles are none and the
floor is all the reward model gets. With the intrinsic reward in use (``--beta 0.5``, or
``--beta paper``: each method's β of the paper for the task, as a run without --beta gets)
each row's agent learns from another reward and plays differently, which moves FPS too
(episode lengths, hence NLE resets); ``--beta 0`` removes that difference.

Offline Motif rewards with a model trained beforehand: the bench fits one to scripted pairs of
the caption corpus first (quality is beside the point; the model's size is what costs).
The two presets can be compared the same way with ``--compare-presets``, and episode traces
(the run page's viewer, trainer/traces/) on against off with ``--compare-traces`` (budget: on
keeps at least 0.98 of off's env steps/s); the other rows record traces as a run does.
"""

import argparse
import contextlib
import json
import os
import statistics
import subprocess
import sys
import tempfile
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path

from bench.corpus import corpus_counts
from bench.time_sliced import TimeSliced
from oni_core.run_layout import METRICS_FILE
from trainer.labels import ScriptedLabelSource
from trainer.methods import METHODS
from trainer.rewards.thread_priority import PRIORITIES

RM_METHODS = ("classification", "ranking")


@dataclass(frozen=True)
class Config:
    preset: str
    method: str
    priority: str = "idle"
    cpu_share: float | None = None  # the feedback thread's --rm-cpu-share (None: its default)
    extra: tuple[str, ...] = ()
    note: str = ""  # shown beside the method


@dataclass(frozen=True)
class Measured:
    fps: float  # steady-state env steps/s
    rm_steps_per_1k: float
    rm_steps_per_update: float
    floor_steps_per_1k: float
    reward_ms: float  # per learner batch
    # CPU seconds of the trainer and every process it ran, per 1,000 env steps of the whole run:
    # what a method costs in work, which another tenant of the machine does not move as it
    # moves wall time.
    cpu_s_per_1k: float
    steal: float  # the share of the machine's CPU time its hypervisor took during the run
    # The reward model's threads' CPU seconds per 1,000 env steps: gradient steps (and their
    # validation), and publishing (the weights' copy and the cache's warm-up).
    rm_train_cpu_per_1k: float
    rm_publish_cpu_per_1k: float


@dataclass
class Result:
    runs: list[Measured] = field(default_factory=list)

    def median(self, name: str) -> float:
        return statistics.median(getattr(run, name) for run in self.runs)


def command(out: Path, cfg: Config, args: argparse.Namespace) -> list[str]:
    beta = [] if args.beta == "paper" else ["--beta", args.beta]
    floor = [] if args.rm_floor is None else ["--rm-floor", str(args.rm_floor)]
    share = [] if cfg.cpu_share is None else ["--rm-cpu-share", str(cfg.cpu_share)]
    cmd = [
        sys.executable, "-m", "backend.cli", "train", "--out", str(out),
        "--steps", str(args.steps), "--preset", cfg.preset, "--method", cfg.method,
        "--workers", str(args.workers), *beta, "--label-source", "scripted",
        *share, "--rm-priority", cfg.priority, *floor,
        "--device", args.device, "--save-every-sec", "3600", *cfg.extra,
    ]  # fmt: skip
    if args.continuous_after is not None:
        cmd += ["--continuous-after", str(args.continuous_after)]
    return cmd


def run_repeat(
    tmp: Path, repeat: int, rows: list[tuple[int, Config]], args: argparse.Namespace
) -> dict[Config, Measured]:
    """Every row of one repeat, trained at once by turns (bench/time_sliced.py)."""
    outs = {f"{repeat}-{i}": (tmp / f"{repeat}-{i}", cfg) for i, cfg in rows}
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    with spinning(args.busy):
        stat_before = _cpu_stat()
        sliced = TimeSliced(
            {name: command(out, cfg, args) for name, (out, cfg) in outs.items()},
            tmp / "logs", env, slice_s=args.slice, timeout_s=args.timeout,
        )  # fmt: skip
        runs = sliced.run()
        spent = [after - before for before, after in zip(stat_before, _cpu_stat(), strict=True)]
    for name, run in runs.items():
        if run.returncode != 0:
            sys.exit(f"{outs[name][1]} failed ({run.returncode}):\n{run.log.read_text()[-3000:]}")
    steal = spent[_STEAL] / max(sum(spent), 1)
    trains = {name: _train_records(out) for name, (out, _) in outs.items()}
    # Rates are taken while every row still ran: the first to finish ends the comparison.
    until = min(records[-1]["wall_time"] for records in trains.values())
    return {
        cfg: measure(trains[name], cfg, args, partial(sliced.running_s, name), until,
                     runs[name].cpu_s, steal)
        for name, (_, cfg) in outs.items()
    }  # fmt: skip


def _train_records(out: Path) -> list[dict]:
    records = [json.loads(line) for line in (out / METRICS_FILE).read_text().splitlines()]
    return [r for r in records if r["kind"] == "train"]


def measure(
    trains: list[dict],
    cfg: Config,
    args: argparse.Namespace,
    running_s: Callable[[float], float],
    until: float,
    cpu_s: float,
    steal: float,
) -> Measured:
    steady = [
        r for r in trains if r["env_step"] >= args.warmup * args.steps and r["wall_time"] <= until
    ]
    if len(steady) < 2:
        sys.exit(f"{cfg}: fewer than two train records after the warm-up; raise --steps")
    first, last, final = steady[0], steady[-1], trains[-1]
    seconds = running_s(last["wall_time"]) - running_s(first["wall_time"])
    return Measured(
        fps=(last["env_step"] - first["env_step"]) / seconds,
        rm_steps_per_1k=final.get("oni_rm_updates", 0.0) / final["env_step"] * 1000,
        rm_steps_per_update=statistics.mean(r.get("oni_rm_steps_per_update", 0.0) for r in steady),
        floor_steps_per_1k=final.get("oni_rm_floor_updates", 0.0) / final["env_step"] * 1000,
        reward_ms=statistics.median(r.get("oni_reward_time_s", 0.0) for r in steady) * 1000,
        cpu_s_per_1k=cpu_s / final["env_step"] * 1000,
        steal=steal,
        rm_train_cpu_per_1k=final.get("oni_rm_train_cpu_s", 0.0) / final["env_step"] * 1000,
        rm_publish_cpu_per_1k=final.get("oni_rm_publish_cpu_s", 0.0) / final["env_step"] * 1000,
    )


_STEAL = 7  # the 8th of the aggregate "cpu" line's fields (proc(5))


def _cpu_stat() -> list[int]:
    """The machine's CPU time so far by kind (user, nice, system, idle, ..., steal), in ticks."""
    line = Path("/proc/stat").read_text().splitlines()[0]
    return [int(field) for field in line.split()[1:9]]


@contextlib.contextmanager
def spinning(n: int) -> Iterator[None]:
    """n processes that keep a core each busy at normal priority, killed on the way out."""
    spinners = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(n)]
    try:
        yield
    finally:
        for spinner in spinners:
            spinner.kill()
            spinner.wait()


def fit_motif_model(path: Path) -> None:
    """A Motif model fitted for a few steps to the runs' scripted pairs of the caption corpus's
    2,000 most frequent captions, drawn by their counts."""
    from trainer.rewards.motif import save_motif_model, train_motif_model

    counts = dict(list(corpus_counts().items())[:2000])
    source = ScriptedLabelSource("pairs", pairs_per_offer=1000)
    source.offer(counts)
    state, stats, metrics = train_motif_model(source.poll_pairs(), steps=20, batch_size=64)
    save_motif_model(path, state, stats, metrics, {"models": [], "prompt_sha256": [], "goals": []})


def configs(args: argparse.Namespace, motif_model: Path) -> list[Config]:
    if args.compare_presets:
        return [Config("small", "none"), Config("cdgpt5", "none")]
    if args.compare_traces:
        off = Config(args.preset, "none", extra=("--trace-every", "0"), note="traces off")
        return [off, Config(args.preset, "none", note="traces on")]
    # The same configuration twice: its ratio is what the bench resolves on this host today.
    rows = [Config(args.preset, "none"), Config(args.preset, "none", note="again")]
    for method in (m for m in args.methods if m != "none"):
        if method in RM_METHODS:
            rows += [
                Config(args.preset, method, p, s, note="" if s is None else f"share {s}")
                for p in args.rm_priorities
                for s in args.rm_cpu_shares
            ]
        elif method == "motif":
            rows.append(Config(args.preset, method, extra=("--motif-model", str(motif_model))))
        else:
            rows.append(Config(args.preset, method))
    return rows


def _name(cfg: Config) -> str:
    return f"{cfg.method} ({cfg.note})" if cfg.note else cfg.method


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=40_000)
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--warmup", type=float, default=0.25, help="fraction of steps skipped")
    parser.add_argument("--preset", default="small")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--methods", nargs="+", default=list(METHODS), choices=list(METHODS))
    parser.add_argument("--rm-priorities", nargs="+", default=["idle"], choices=PRIORITIES)
    parser.add_argument(
        "--rm-cpu-shares", nargs="+", type=float, default=[None], help="the trainer's by default"
    )
    parser.add_argument("--rm-floor", type=float, help="the trainer's (default: its own)")
    parser.add_argument("--busy", type=int, default=0, help="spinning processes beside each run")
    parser.add_argument("--continuous-after", type=int, help="the trainer's, for the 25k rule")
    # 0: every method computes its reward but the agent learns from the game's alone, so every
    # row's agent plays alike and only the methods' machinery differs.
    parser.add_argument(
        "--beta", default="0.5", type=_beta, help="a number, or paper: each method's own"
    )
    parser.add_argument("--compare-presets", action="store_true")
    parser.add_argument("--compare-traces", action="store_true")
    parser.add_argument("--timeout", type=float, default=1800, help="running seconds a run")
    parser.add_argument("--slice", type=float, default=1.0, help="seconds of each turn")
    parser.add_argument("--device", default="cpu", choices=["cpu", "gpu"])
    args = parser.parse_args()

    results: dict[Config, Result] = {}
    with tempfile.TemporaryDirectory() as tmp:
        motif_model = Path(tmp) / "motif.pt"
        rows = configs(args, motif_model)
        if any(c.method == "motif" for c in rows):
            fit_motif_model(motif_model)
        for repeat in range(args.repeats):
            # Each repeat starts one row later, so that no row always takes the first turn.
            shift = repeat % len(rows)
            numbered = list(enumerate(rows))
            order = numbered[shift:] + numbered[:shift]
            names = ", ".join(_name(cfg) for _, cfg in order)
            print(f"[{repeat + 1}/{args.repeats}] by turns: {names} ...", file=sys.stderr,
                  flush=True)  # fmt: skip
            for cfg, measured in run_repeat(Path(tmp), repeat, order, args).items():
                results.setdefault(cfg, Result()).runs.append(measured)
                print(f"    {_name(cfg)}: {measured.fps:,.0f} steps/s", file=sys.stderr,
                      flush=True)  # fmt: skip

    base = results[rows[0]]
    print(f"\n{cpu_model()}, {os.cpu_count()} cores; beta {args.beta}; {args.busy} spinning")
    print(f"{args.repeats} run(s) each, medians; {args.steps:,} steps, {args.workers} workers")
    print(
        f"ratios to {_name(rows[0])}: of the medians; paired: the median of each repeat's own "
        f"(the runs next to each other in time); CPU: of CPU seconds per env step (>1: less)"
    )
    columns = ["preset", "method", "rm priority", "env steps/s", "ratio", "paired ratio",
               "CPU s / 1k", "CPU ratio", "steal", "rm steps / 1k", "rm steps / update",
               "floor steps / 1k", "rm CPU s / 1k: train + publish"]  # fmt: skip
    print(f"\n| {' | '.join(columns)} | reward ms |\n|{'---|' * (len(columns) + 1)}")
    for cfg in rows:
        result = results[cfg]
        fps = result.median("fps")
        priority = cfg.priority if cfg.method in RM_METHODS else ""
        paired = statistics.median(
            run.fps / alone.fps for run, alone in zip(result.runs, base.runs, strict=True)
        )
        cpu = result.median("cpu_s_per_1k")
        print(
            f"| {cfg.preset} | {_name(cfg)} | {priority} | {fps:,.0f} "
            f"| {fps / base.median('fps'):.2f} | {paired:.2f} "
            f"| {cpu:.2f} | {base.median('cpu_s_per_1k') / cpu:.2f} "
            f"| {result.median('steal'):.1%} "
            f"| {result.median('rm_steps_per_1k'):.2f} "
            f"| {result.median('rm_steps_per_update'):.2f} "
            f"| {result.median('floor_steps_per_1k'):.2f} "
            f"| {result.median('rm_train_cpu_per_1k'):.2f} + "
            f"{result.median('rm_publish_cpu_per_1k'):.2f} "
            f"| {result.median('reward_ms'):.1f} |"
        )
    print("\nSingle runs (env steps/s, CPU s / 1k in brackets, in repeat order):")
    for cfg in rows:
        runs = (f"{run.fps:,.0f} ({run.cpu_s_per_1k:.2f})" for run in results[cfg].runs)
        print(f"- {_name(cfg)}: {' / '.join(runs)}")


def _beta(value: str) -> str:
    if value != "paper":
        float(value)  # argparse turns the ValueError into "invalid _beta value"
    return value


def cpu_model() -> str:
    for line in Path("/proc/cpuinfo").read_text().splitlines():
        if line.startswith("model name"):
            return line.split(":", 1)[1].strip()
    return "unknown CPU"


if __name__ == "__main__":
    main()
