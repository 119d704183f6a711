"""Backend API budgets (docs/architecture.md) on SQLite and PostgreSQL, through the real app.

    .venv/bin/python bench/api.py --db both --labels 1000000 --metric-points 10000000
    .venv/bin/python bench/api.py --db both --captions 170000   # the realistic caption shape

For each database: a fresh one (a SQLite file under /tmp; a new schema in PostgreSQL's ``test``
database, dropped afterwards) is migrated by the app, then filled with bulk inserts (SQLite:
executemany in large transactions; PostgreSQL: COPY): ``--labels`` labels over ``--captions``
captions (default: as many, one label each, the worst case for search; the real corpus has ~3.5k
distinct captions, so 3 prompt versions x 2 models give ~170k captions for 1M labels), variants of
the real NetHack captions in data/, spread over the shipped label prompts, two models and the runs;
and ``--metric-points`` points: a fifth in one 2M-point series (at the full size), the rest in 20
runs x 10 keys, their rollups by the backfill of migration 0004. Then, through the app in-process
(FastAPI TestClient, so without a network hop):

- caption browser: p95 of ~50 varied ``GET /api/captions`` queries (text search, filters, sort by
  seen or text, second pages through the cursor); budget p95 <= 50 ms over 1M labels;
- curves: ``GET /api/runs/{id}/metrics`` of a typical series, the largest series, all 10 keys of
  a run, and ``GET /api/compare`` of the 20-run group; budget <= 200 ms and <= 2,000 points per
  series over 10M stored points;
- runs table: ``GET /api/runs`` first pages of 100 (plain, sorted by a summary metric, three
  searches, each one's second page) among 10,000 more runs; budget p95 <= 50 ms;
- ingest: ``POST /api/runs/{id}/ingest`` with batches of 1,000 new label records, the run's own
  token; budget >= 10k label rows/s; and batches of 10,000 metric points (10 keys x 1,000 steps),
  reported as points/s (no budget: it must not collapse under the rollup upserts);
- exports: ``GET /api/exports/metrics`` of the 20-run group (CSV) and of the large series (JSON
  lines), over a real socket: points/s and the growth of resident memory while streaming (an
  export must not load into memory).

An endpoint that is not there yet (404/405 on its path) is reported as such, not measured.
"""

import argparse
import hashlib
import json
import math
import os
import random
import shutil
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
import uuid
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Any

import numpy as np
from fastapi.testclient import TestClient
from sqlalchemy import Engine, create_engine, func, select, text

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from backend.app import create_app  # noqa: E402
from backend.db.models import Goal, PromptVersion, Run, RunGroup  # noqa: E402
from backend.db.session import make_session_factory  # noqa: E402
from backend.services.rollups import backfill_rollups  # noqa: E402
from backend.services.tokens import create_token  # noqa: E402
from backend.settings import Settings  # noqa: E402
from bench.corpus import corpus_captions  # noqa: E402

POSTGRES_URL = os.environ.get(
    "ONI_TEST_POSTGRES_URL", "postgresql+psycopg://postgres@127.0.0.1:5432/test"
)
MODELS = ("smollm2-135m", "llama-3.1-8b")
KEYS = ("reward", "len", "true_objective", "fps", "oni_intrinsic_reward_mean", "policy_loss",
        "value_loss", "entropy", "lr", "oni_labels")  # fmt: skip
RUNS = 20
CHUNK = 200_000
BUDGETS = {"caption": 50.0, "curve": 200.0, "ingest": 10_000.0, "run_table": 50.0}


def corpus() -> list[str]:
    return corpus_captions(non_empty=True)


# --- filling ---------------------------------------------------------------------------------


class Writer:
    """Bulk rows into one table: executemany in big transactions, or COPY on PostgreSQL."""

    def __init__(self, engine: Engine) -> None:
        self.engine = engine
        self.postgres = engine.dialect.name == "postgresql"

    def write(self, table: str, columns: tuple[str, ...], rows: Iterator[tuple]) -> None:
        conn = self.engine.raw_connection()
        try:
            cursor = conn.cursor()
            if self.postgres:
                with cursor.copy(f"COPY {table} ({', '.join(columns)}) FROM STDIN") as copy:
                    for row in rows:
                        copy.write_row(row)
            else:
                marks = ", ".join("?" * len(columns))
                sql = f"INSERT INTO {table} ({', '.join(columns)}) VALUES ({marks})"
                batch: list[tuple] = []
                for row in rows:
                    batch.append(row)
                    if len(batch) == CHUNK:
                        cursor.executemany(sql, batch)
                        batch.clear()
                cursor.executemany(sql, batch)
            conn.commit()
        finally:
            conn.close()


def fill(client: TestClient, labels: int, captions: int, metric_points: int) -> dict[str, Any]:
    engine: Engine = client.app.state.engine
    writer = Writer(engine)
    rng = random.Random(0)
    with make_session_factory(engine)() as session:
        versions = list(
            session.scalars(select(PromptVersion.id).where(PromptVersion.kind == "label"))
        )
        group = RunGroup(name="bench-sweep", config={})
        session.add(group)
        session.flush()
        # RUNS seeds in the group; the last run, with the one large series, stands alone.
        runs = [
            Run(name=f"bench-{i}", task="score", method="retrieval", seed=i,
                group_id=group.id if i < RUNS else None, prompt_version_id=versions[0],
                status="running", llm_model=MODELS[0])
            for i in range(RUNS + 1)
        ]  # fmt: skip
        session.add_all(runs)
        session.commit()
        run_ids = [r.id for r in runs]

    if captions * len(versions) * len(MODELS) < labels:
        # At most one label per (caption, prompt version, model).
        raise SystemExit(f"--captions {captions:,} is too few for {labels:,} labels")
    base = corpus()
    start = datetime(2026, 12, 1, tzinfo=UTC)
    t0 = time.perf_counter()

    def caption_rows() -> Iterator[tuple]:
        for i in range(1, captions + 1):
            caption = f"{base[i % len(base)]} #{i}"
            seen = int(rng.paretovariate(1.2))
            yield i, caption, hashlib.sha256(caption.encode()).hexdigest(), seen

    writer.write("captions", ("id", "text", "hash", "seen"), caption_rows())

    def label_rows() -> Iterator[tuple]:
        for i in range(1, labels + 1):
            failed = i % 31 == 0
            value = None if failed else (1.0 if rng.random() < 0.3 else 0.0)
            raw = (
                "garbled" if failed else f"reasoning... <label>{'FOO' if value else 'BAR'}</label>"
            )
            # The k-th label of a caption takes the caption's k-th (version, model) pair after
            # its own offset: unique per caption, and spread over all pairs.
            caption, k = (i - 1) % captions, (i - 1) // captions
            pair = (caption + k) % (len(versions) * len(MODELS))
            yield (
                i, caption + 1, versions[pair % len(versions)], MODELS[pair // len(versions)],
                value, raw, "parse_failure" if failed else "ok", 40.0 + i % 200,
                run_ids[i % RUNS], start + timedelta(seconds=i),
            )  # fmt: skip

    writer.write(
        "labels",
        ("id", "caption_id", "prompt_version_id", "model", "value", "raw_response",
         "parse_status", "latency_ms", "run_id", "created_at"),
        label_rows(),
    )  # fmt: skip
    with engine.begin() as conn:  # ingest keeps the flag; the bulk fill sets it as 0011 does
        conn.execute(text(
            "UPDATE captions SET labelled = true WHERE EXISTS (SELECT 1 FROM labels WHERE "
            "labels.caption_id = captions.id AND labels.parse_status = 'ok')"
        ))  # fmt: skip
    overrides = max(1, labels // 1000)
    writer.write(
        "label_overrides",
        ("caption_id", "prompt_version_id", "value", "author", "note", "created_at"),
        ((i * 997 % captions + 1, versions[0], 1.0, "bench", "", start) for i in range(overrides)),
    )
    t_labels = time.perf_counter() - t0

    big = metric_points // 5
    per_series = (metric_points - big) // (RUNS * len(KEYS))

    def metric_rows() -> Iterator[tuple]:
        noise = np.random.default_rng(0)
        for run_id in run_ids[:RUNS]:
            for key in KEYS:
                steps = np.arange(per_series) * 200
                values = np.log1p(steps / 1e5) + noise.normal(0, 0.1, per_series)
                yield from zip([run_id] * per_series, [key] * per_series, steps.tolist(),
                               (steps / 1000.0).tolist(), values.tolist(), strict=True)  # fmt: skip
        for lo in range(0, big, CHUNK):
            steps = np.arange(lo, min(big, lo + CHUNK)) * 20
            values = np.sin(steps / 1e6) + noise.normal(0, 0.1, len(steps))
            yield from zip([run_ids[RUNS]] * len(steps), ["reward"] * len(steps), steps.tolist(),
                           (steps / 1000.0).tolist(), values.tolist(), strict=True)  # fmt: skip

    t0 = time.perf_counter()
    writer.write("metrics", ("run_id", "key", "env_step", "wall_time", "value"), metric_rows())
    t_metrics = time.perf_counter() - t0
    t0 = time.perf_counter()
    with engine.begin() as conn:
        backfill_rollups(conn)
    t_rollups = time.perf_counter() - t0
    with engine.connect() as conn:
        if writer.postgres:
            # COPY gave explicit ids: move the sequences past them before the app inserts.
            for table in ("captions", "labels"):
                conn.execute(text(f"SELECT setval(pg_get_serial_sequence('{table}', 'id'), "
                                  f"(SELECT max(id) FROM {table}))"))  # fmt: skip
            conn.commit()
            conn.execution_options(isolation_level="AUTOCOMMIT").execute(text("VACUUM ANALYZE"))
        else:
            conn.execute(text("ANALYZE"))
            conn.commit()
        stored = conn.scalar(select(func.count()).select_from(text("metrics")))
        rollups = conn.scalar(select(func.count()).select_from(text("metric_rollups")))
    return {
        "run_ids": run_ids, "group_id": group.id, "versions": versions, "big_run": run_ids[RUNS],
        "stored": stored, "fill_labels_s": t_labels, "fill_metrics_s": t_metrics,
        "rollups": rollups, "fill_rollups_s": t_rollups,
        "per_series": per_series, "big": big,
    }  # fmt: skip


# --- measuring -------------------------------------------------------------------------------


def timed(call: Callable[[], Any]) -> tuple[float, Any]:
    t0 = time.perf_counter()
    response = call()
    return (time.perf_counter() - t0) * 1000, response


def caption_queries(info: dict[str, Any]) -> list[dict[str, Any]]:
    words = ["newt", "gold", "door", "You kill", "hit", "welcome", "fountain", "It's a wall",
             "jackal", "pray"]  # fmt: skip
    pv, runs = info["versions"], info["run_ids"]
    queries: list[dict[str, Any]] = []
    for i, word in enumerate(words):
        queries.append({"q": word})
        queries.append({"q": word, "sort": "text"})
        queries.append({"q": word, "label": ("helpful", "unhelpful", "unlabelled")[i % 3]})
    for version in pv:
        for model in MODELS:
            queries.append({"prompt_version_id": version, "model": model, "sort": "seen"})
    queries += [{"sort": "seen"}, {"sort": "text"}, {"label": "helpful"}, {"label": "unlabelled"},
                {"parse_status": "parse_failure"}, {"parse_status": "ok", "sort": "seen"},
                {"run_id": runs[3]}, {"run_id": runs[7], "label": "helpful"},
                {"q": "gold", "prompt_version_id": pv[0], "model": MODELS[1]},
                {"q": "#12345"}, {"model": MODELS[0], "parse_status": "parse_failure"}]  # fmt: skip
    return queries


def measure_captions(client: TestClient, info: dict[str, Any]) -> dict[str, Any]:
    times: list[tuple[float, dict[str, Any]]] = []
    errors: list[str] = []
    client.get("/api/captions", params={"limit": 50})  # the first request warms up the app
    for params in caption_queries(info):
        params = {"limit": 50, **params}
        ms, response = timed(lambda p=params: client.get("/api/captions", params=p))
        if response.status_code != 200:
            if response.status_code in (404, 405) and params == {"limit": 50, "q": "newt"}:
                return {"missing": f"GET /api/captions answers {response.status_code}"}
            errors.append(f"{params}: {response.status_code} {response.text[:120]}")
            continue
        times.append((ms, params))
        cursor = response.json().get("next_cursor")
        if cursor and len(times) % 3 == 0:
            page = {**params, "cursor": cursor}
            ms, response = timed(lambda p=page: client.get("/api/captions", params=p))
            if response.status_code == 200:
                times.append((ms, page))
            else:
                errors.append(f"{page}: {response.status_code} {response.text[:120]}")
    if not times:
        return {"missing": "no caption query answered 200", "errors": errors}
    ms = [t for t, _ in times]
    return {"p95": float(np.percentile(ms, 95)), "p50": statistics.median(ms), "n": len(ms),
            "errors": errors, "slowest": sorted(times, key=lambda t: -t[0])[:5]}  # fmt: skip


def measure_curves(client: TestClient, info: dict[str, Any], repeats: int) -> list[tuple]:
    run, big = info["run_ids"][5], info["big_run"]
    cases = [
        (f"curve: 1 series of {info['per_series']:,} points", f"/api/runs/{run}/metrics",
         {"key": "reward"}),
        (f"curve: 1 series of {info['big']:,} points", f"/api/runs/{big}/metrics",
         {"key": "reward"}),
        (f"curve: {len(KEYS)} series of {info['per_series']:,}", f"/api/runs/{run}/metrics",
         {"key": list(KEYS)}),
        (f"compare: group of {RUNS} runs x {info['per_series']:,}", "/api/compare",
         {"key": "reward", "group": info["group_id"]}),
    ]  # fmt: skip
    results = []
    for name, path, params in cases:
        client.get(path, params=params)  # warm the page cache once
        samples, shown = [], 0
        for _ in range(repeats):
            ms, response = timed(lambda p=path, q=params: client.get(p, params=q))
            if response.status_code != 200:
                raise SystemExit(f"{path} {params}: {response.status_code} {response.text}")
            samples.append(ms)
            body = response.json()
            if "points_shown" in body:
                shown = max(len(s["x"]) for s in body["series"])
            else:
                shown = max(s["shown"] for s in body["series"])
        results.append((name, statistics.median(samples), shown))
    return results


def run_headers(client: TestClient, run_id: int) -> dict[str, str]:
    with make_session_factory(client.app.state.engine)() as session:
        _token, secret = create_token(session, f"bench-run-{run_id}", "run", run_id=run_id)
        session.commit()
    return {"Authorization": f"Bearer {secret}"}


def post_all(client: TestClient, path: str, headers: dict[str, str], bodies: list[dict]) -> Any:
    """Seconds to post every body in turn, or a string saying why one failed. The bodies are
    encoded before the clock starts: the trainer's reporter posts bytes it already has
    (trainer/reporter/client.py), and encoding 1,000 labels costs the client ~8 ms."""
    encoded = [json.dumps(body).encode() for body in bodies]
    headers = {**headers, "Content-Type": "application/json"}
    t0 = time.perf_counter()
    for body in encoded:
        response = client.post(path, content=body, headers=headers)
        if response.status_code != 200:
            return f"POST {path}: {response.status_code} {response.text[:300]}"
    return time.perf_counter() - t0


TABLE_RUNS = 10_000


def measure_run_table(client: TestClient, repeats: int) -> dict[str, Any]:
    """The runs table's first page (the dashboard's 100 runs) among TABLE_RUNS more runs with
    tags, configs and summaries: plain, sorted by a summary metric, searched, and a second page."""
    rng = random.Random(1)
    methods = ("retrieval", "classification", "ranking", "ellm_bow", "none")
    statuses = ("succeeded", "failed", "cancelled", "running", "queued")
    with make_session_factory(client.app.state.engine)() as session:
        session.add_all(
            Run(name=f"table-{i}", task="score", method=methods[i % 5], seed=i % 5,
                status=statuses[i % 5], env_steps=i * 1000, tags=["paper"] if i % 7 == 0 else [],
                archived_at=datetime(2026, 12, 2, tzinfo=UTC) if i % 11 == 0 else None,
                config={"steps": 10_000_000, "beta": rng.choice((0.05, 0.1, 0.5)),
                        "preset": "small"},
                summary={"reward": {"last": rng.gauss(5, 2), "step": i * 1000,
                                    "best": rng.gauss(8, 2)}} if i % 3 else {})
            for i in range(TABLE_RUNS)
        )  # fmt: skip
        session.commit()
        # As after the fill (and as autovacuum soon would): PostgreSQL planned the empty table's
        # statistics, a sort of every run, 39 ms, instead of a walk of the primary key.
        session.execute(text("ANALYZE runs"))
        session.commit()
    cases = [
        ("first page", {}),
        ("sorted by best reward", {"sort": "reward_best"}),
        ("search tag:paper", {"q": "tag:paper"}),
        ("search beta>0.1 method:ranking", {"q": "beta>0.1 method:ranking"}),
        ("search a name", {"q": "table-99"}),
    ]
    # Wall time, and this process's CPU time (app and client: all in-process), which a loaded
    # shared machine inflates far less than the wall time.
    times: list[tuple[float, float, str]] = []
    for name, params in cases:
        params = {"limit": 100, **params}
        response = client.get("/api/runs", params=params)  # warm
        if response.status_code != 200:
            return {"missing": f"GET /api/runs answers {response.status_code}"}
        cursor = response.json()["next_cursor"]
        pages = [(name, params)] + (
            [(f"{name}, page 2", {**params, "cursor": cursor})] if cursor else []
        )
        for label, page in pages:
            for _ in range(repeats):
                cpu = time.process_time()
                ms, _response = timed(lambda p=page: client.get("/api/runs", params=p))
                times.append((ms, (time.process_time() - cpu) * 1000, label))
    by_case: dict[str, list[tuple[float, float]]] = {}
    for ms, cpu_ms, name in times:
        by_case.setdefault(name, []).append((ms, cpu_ms))
    return {
        "p95": float(np.percentile([t for t, _, _ in times], 95)), "n": len(times),
        "p50": statistics.median(t for t, _, _ in times),
        "cpu": statistics.median(c for _, c, _ in times),
        "cases": {name: (float(np.percentile([m for m, _ in v], 95)),
                         statistics.median(m for m, _ in v), statistics.median(c for _, c in v))
                  for name, v in by_case.items()},
    }  # fmt: skip


def measure_ingest(client: TestClient, info: dict[str, Any], batches: int) -> dict[str, Any]:
    run_id = info["run_ids"][0]
    headers = run_headers(client, run_id)
    with make_session_factory(client.app.state.engine)() as session:
        goal = session.scalar(
            select(Goal.name).join(PromptVersion).where(PromptVersion.id == info["versions"][0])
        )
    now = datetime.now(UTC).isoformat()

    def batch(b: int) -> dict[str, Any]:
        labels = [
            {"kind": "label", "run_id": run_id, "prompt_version_id": info["versions"][0],
             "goal": goal, "prompt_sha256": "0" * 64, "model": MODELS[0], "mode": "generate",
             "status": "ok", "raw": "<label>FOO</label>", "latency_s": 0.05, "llm_calls": 1,
             "created_at": now, "caption": f"ingest bench {b}-{i} {uuid.uuid4().hex[:8]}",
             "value": float(i % 2)}
            for i in range(1000)
        ]  # fmt: skip
        return {"batch_id": f"bench-{b}-{uuid.uuid4().hex}", "metrics": [], "labels": labels,
                "pair_labels": [], "caption_counts": {}, "events": []}  # fmt: skip

    elapsed = post_all(
        client, f"/api/runs/{run_id}/ingest", headers, [batch(b) for b in range(batches)]
    )
    if isinstance(elapsed, str):
        return {"missing": elapsed}
    return {"rows_s": batches * 1000 / elapsed, "rows": batches * 1000}


def measure_metric_ingest(client: TestClient, info: dict[str, Any], batches: int) -> dict:
    """Batches of 10 keys x 1,000 consecutive steps (200 apart) appended to a run's series, as a
    trainer reports them: points and rollup upserts in one transaction per batch."""
    run_id = info["run_ids"][1]
    headers = run_headers(client, run_id)
    first = info["per_series"] * 200  # after the series the fill stored
    bodies = [
        {"batch_id": f"bench-metrics-{b}", "metrics": [
            {"key": key, "env_step": first + (b * 1000 + i) * 200, "wall_time": 1e6 + b + i / 1e3,
             "value": math.sin(i / 100)}
            for key in KEYS for i in range(1000)
        ]}
        for b in range(batches)
    ]  # fmt: skip
    elapsed = post_all(client, f"/api/runs/{run_id}/ingest", headers, bodies)
    if isinstance(elapsed, str):
        return {"missing": elapsed}
    return {"points_s": batches * 10_000 / elapsed, "points": batches * 10_000}


# --- databases -------------------------------------------------------------------------------


def _rss_mib() -> float:
    with open("/proc/self/status") as status:
        line = next(line for line in status if line.startswith("VmRSS:"))
    return int(line.split()[1]) / 1024


def measure_exports(client: TestClient, info: dict[str, Any]) -> list[dict[str, Any]]:
    """``GET /api/exports/metrics`` served by uvicorn (the same app, in a thread of this
    process) and downloaded by curl in another process (TestClient would buffer the whole body,
    and an in-process reader would share the server's GIL): the rate, and the growth of this
    process's resident memory while it streams (an export must not load into memory)."""
    import uvicorn

    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    config = uvicorn.Config(client.app, port=port, lifespan="off", log_level="warning")
    server = uvicorn.Server(config)
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    while not server.started:
        time.sleep(0.05)
    base = f"http://127.0.0.1:{port}/api/exports/metrics"
    group, big = f"{base}?group={info['group_id']}", f"{base}?run={info['big_run']}"
    cases = [  # (name, url, header lines)
        ("metrics of the 20-run group, CSV", f"{group}&format=csv", 1),
        ("metrics of the large series (a fifth of all), JSON lines", f"{big}&format=jsonl", 0),
    ]
    results = []
    try:
        for name, url, header_lines in cases:
            before = peak = _rss_mib()
            t0 = time.perf_counter()
            # wc counts lines and bytes; curl fails (-f) on an HTTP error.
            download = subprocess.Popen(
                f"set -o pipefail; curl -sSf '{url}' | wc -l -c",
                shell=True, executable="/bin/bash", stdout=subprocess.PIPE, text=True,
            )  # fmt: skip
            while download.poll() is None:
                peak = max(peak, _rss_mib())
                time.sleep(0.2)
            seconds = time.perf_counter() - t0
            out = download.stdout.read() if download.stdout else ""
            if download.returncode != 0:
                return [{"missing": f"GET /api/exports/metrics failed: curl {download.returncode}"}]
            lines, size = (int(n) for n in out.split())
            points = lines - header_lines
            results.append({"name": name, "points": points, "points_s": points / seconds,
                            "mib_s": size / 2**20 / seconds, "rss_mib": peak - before})  # fmt: skip
    finally:
        server.should_exit = True
        thread.join(timeout=30)
    return results


@contextmanager
def fresh_database(kind: str, work: Path, keep: bool) -> Iterator[str]:
    if kind == "sqlite":
        yield f"sqlite:///{work / 'oni.db'}"
        return
    schema = f"oni_bench_{uuid.uuid4().hex[:10]}"
    admin = create_engine(POSTGRES_URL)
    with admin.begin() as conn:
        conn.execute(text(f'CREATE SCHEMA "{schema}"'))
    try:
        yield f"{POSTGRES_URL}?options=-csearch_path%3D{schema}"
    finally:
        if keep:
            print(f"[{kind}] kept schema {schema} (DROP SCHEMA {schema} CASCADE when done)")
        else:
            with admin.begin() as conn:
                conn.execute(text(f'DROP SCHEMA "{schema}" CASCADE'))
        admin.dispose()


def bench(kind: str, args: argparse.Namespace) -> list[tuple]:
    work = Path(tempfile.mkdtemp(prefix=f"oni-bench-{kind}-", dir="/tmp"))
    rows: list[tuple] = []
    try:
        with fresh_database(kind, work, args.keep) as url:
            # API only: the supervisor would try to start (or fail) the bench's process-less runs.
            settings = Settings(
                database_url=url, data_dir=work, frontend_dist=work / "none", supervise=False
            )
            with TestClient(create_app(settings)) as client:
                info = fill(client, args.labels, args.captions, args.metric_points)
                print(f"[{kind}] filled {args.labels:,} labels of {args.captions:,} captions in "
                      f"{info['fill_labels_s']:.0f} s, {info['stored']:,} metric points in "
                      f"{info['fill_metrics_s']:.0f} s, their {info['rollups']:,} rollup rows "
                      f"(backfill) in {info['fill_rollups_s']:.0f} s", flush=True)  # fmt: skip
                captions = measure_captions(client, info)
                if "missing" in captions:
                    rows.append((kind, "caption query p95 (ms)", captions["missing"], "<= 50", ""))
                else:
                    rows.append((kind, f"caption query p95 (ms), {captions['n']} queries",
                                 captions["p95"], BUDGETS["caption"], "<="))  # fmt: skip
                    rows.append((kind, "caption query p50 (ms)", captions["p50"], "", ""))
                for error in captions.get("errors", [])[:5]:
                    print(f"[{kind}] caption query failed: {error}")
                for ms, params in captions.get("slowest", []):
                    print(f"[{kind}] slow caption query: {ms:.0f} ms {params}")
                for name, ms, shown in measure_curves(client, info, args.repeats):
                    rows.append((kind, f"{name} -> {shown} shown (ms)", ms, BUDGETS["curve"], "<="))
                ingest = measure_ingest(client, info, args.ingest_batches)
                if "missing" in ingest:
                    rows.append((kind, "ingest label rows/s", ingest["missing"], ">= 10000", ""))
                else:
                    rows.append((kind, f"ingest label rows/s ({ingest['rows']:,} rows)",
                                 ingest["rows_s"], BUDGETS["ingest"], ">="))  # fmt: skip
                table_runs = measure_run_table(client, args.repeats * 4)
                if "missing" in table_runs:
                    rows.append((kind, "runs table page p95 (ms)", table_runs["missing"], "", ""))
                else:
                    rows.append((kind, f"runs table page p95 (ms), {TABLE_RUNS:,} runs, "
                                 f"{table_runs['n']} requests", table_runs["p95"],
                                 BUDGETS["run_table"], "<="))  # fmt: skip
                    rows.append((kind, "runs table page p50 (ms)", table_runs["p50"], "", ""))
                    rows.append((kind, "runs table page CPU per request, median (ms)",
                                 table_runs["cpu"], "", ""))  # fmt: skip
                    for name, (p95, p50, cpu) in table_runs["cases"].items():
                        print(f"[{kind}] runs table, {name}: p95 {p95:.1f} ms, p50 {p50:.1f} ms, "
                              f"CPU {cpu:.1f} ms")  # fmt: skip
                for export in measure_exports(client, info):
                    if "missing" in export:
                        rows.append((kind, "export points/s", export["missing"], "", ""))
                        continue
                    rows.append((kind, f"export {export['name']}: points/s ({export['points']:,} "
                                 f"points, {export['mib_s']:.0f} MiB/s)", export["points_s"], "",
                                 ""))  # fmt: skip
                    rows.append((kind, f"export {export['name']}: resident memory growth (MiB)",
                                 export["rss_mib"], "", ""))  # fmt: skip
                points = measure_metric_ingest(client, info, args.ingest_batches // 2)
                if "missing" in points:
                    rows.append((kind, "ingest metric points/s", points["missing"], "", ""))
                else:
                    rows.append((kind, f"ingest metric points/s ({points['points']:,} points)",
                                 points["points_s"], "", ""))  # fmt: skip
    finally:
        if args.keep and kind == "sqlite":
            print(f"[{kind}] kept {work / 'oni.db'} (rm -r {work} when done)")
        else:
            shutil.rmtree(work, ignore_errors=True)
    return rows


def table(rows: list[tuple]) -> str:
    lines = ["| db | measurement | value | budget | ratio | met |", "|---|---|---|---|---|---|"]
    for kind, name, value, budget, sense in rows:
        if isinstance(value, str) or not sense:
            shown = value if isinstance(value, str) else f"{value:,.1f}"
            lines.append(f"| {kind} | {name} | {shown} | {budget} | | |")
            continue
        ratio = value / budget
        met = ratio <= 1 if sense == "<=" else ratio >= 1
        lines.append(f"| {kind} | {name} | {value:,.1f} | {sense} {budget:,.0f} | {ratio:.2f} | "
                     f"{'yes' if met else '**no**'} |")  # fmt: skip
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--db", choices=["sqlite", "postgres", "both"], default="both")
    parser.add_argument("--labels", type=int, default=1_000_000)
    parser.add_argument("--captions", type=int, help="distinct captions (default: --labels)")
    parser.add_argument("--metric-points", type=int, default=10_000_000)
    parser.add_argument("--ingest-batches", type=int, default=20, help="of 1,000 labels each")
    parser.add_argument("--repeats", type=int, default=5, help="timed requests per curve case")
    parser.add_argument(
        "--keep", action="store_true", help="keep the database (file or schema) for inspection"
    )
    args = parser.parse_args()
    if args.labels < 1000 or args.metric_points < RUNS * len(KEYS) * 10:
        parser.error("--labels >= 1000 and --metric-points >= 2000")
    args.captions = args.captions or args.labels
    if args.captions > args.labels:
        parser.error("--captions <= --labels")
    rows: list[tuple] = []
    for kind in ("sqlite", "postgres") if args.db == "both" else (args.db,):
        rows += bench(kind, args)
    print(table(rows))


if __name__ == "__main__":
    main()
