"""Training throughput of every reward method against `none` (scripted labels), in one run.

    OMP_NUM_THREADS=1 .venv/bin/python bench/throughput.py --steps 20000 --preset small

Each configuration trains from scratch in its own directory for the same number of env steps;
FPS is the trainer's own measure (env steps / wall time after start-up, from metrics.jsonl).
The two presets can be compared the same way with ``--compare-presets``.
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from trainer.methods import METHODS


def run(
    out: Path,
    steps: int,
    preset: str,
    method: str,
    workers: int,
    timeout: float,
    share: float,
    device: str,
) -> float:
    cmd = [
        sys.executable, "-m", "backend.cli", "train", "--out", str(out), "--steps", str(steps),
        "--preset", preset, "--method", method, "--workers", str(workers), "--beta", "0.5",
        "--label-source", "scripted", "--rm-cpu-share", str(share), "--device", device,
        "--save-every-sec", "3600",
    ]  # fmt: skip
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    subprocess.run(cmd, env=env, check=True, timeout=timeout, capture_output=True)
    lines = (out / "metrics.jsonl").read_text().splitlines()
    (summary,) = [r for r in map(json.loads, lines) if r["kind"] == "summary"]
    return summary["fps"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20_000)
    parser.add_argument("--preset", default="small")
    parser.add_argument("--workers", type=int, default=2)
    # Offline Motif needs a reward model trained beforehand (`oni motif train`): not benched here.
    online = [m for m in METHODS if m != "motif"]
    parser.add_argument("--methods", nargs="+", default=online, choices=online)
    parser.add_argument("--compare-presets", action="store_true")
    parser.add_argument("--timeout", type=float, default=1800)
    parser.add_argument("--rm-cpu-share", type=float, default=1.0)
    parser.add_argument("--device", default="cpu", choices=["cpu", "gpu"])
    args = parser.parse_args()

    configs = (
        [("small", "none"), ("cdgpt5", "none")]
        if args.compare_presets
        else [(args.preset, m) for m in ["none", *(m for m in args.methods if m != "none")]]
    )
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        for preset, method in configs:
            print(f"training {preset}/{method} for {args.steps} steps ...", file=sys.stderr)
            fps = run(
                Path(tmp) / f"{preset}-{method}",
                args.steps,
                preset,
                method,
                args.workers,
                args.timeout,
                args.rm_cpu_share,
                args.device,
            )
            results.append((preset, method, fps))

    base = results[0][2]
    print(f"\n| preset | method | env steps/s | ratio to {results[0][0]}/{results[0][1]} |")
    print("|---|---|---|---|")
    for preset, method, fps in results:
        print(f"| {preset} | {method} | {fps:,.0f} | {fps / base:.2f} |")


if __name__ == "__main__":
    main()
