"""The ONI Lab REST API from Python: runs, groups, launching, waiting, and every table as a
pandas DataFrame (docs/client.md).

    from oni_client import Client

    oni = Client("http://127.0.0.1:8000", token="...")  # or ONI_URL / ONI_TOKEN
    sweep = oni.launch(task="score", method="classification", seeds=[0, 1, 2], steps=1_000_000)
    oni.wait(group=sweep["group"]["id"])
    reward = oni.metrics(group=sweep["group"]["id"], keys=["reward"])
"""

import io
import numbers
import os
import time
from collections.abc import Iterable, Iterator, Sequence
from typing import Any

import httpx
import pandas as pd

__all__ = ["FINAL_STATUSES", "ApiError", "Client"]

FINAL_STATUSES = frozenset({"succeeded", "failed", "cancelled"})
DEFAULT_URL = "http://127.0.0.1:8000"
PAGE = 1000  # the runs and groups lists' largest page


class ApiError(RuntimeError):
    """A refused request: the HTTP status and the backend's ``detail`` (for a 422, the list of
    ``{loc, msg}`` naming each field at fault)."""

    def __init__(self, status: int, detail: Any, method: str, path: str) -> None:
        super().__init__(f"HTTP {status} ({method} {path}): {detail}")
        self.status = status
        self.detail = detail


class Client:
    """One backend. Reads need no token; launching and cancelling need an automation (or
    admin) token. ``url`` and ``token`` default to ``ONI_URL`` and ``ONI_TOKEN``."""

    def __init__(
        self, url: str | None = None, token: str | None = None, timeout: float = 60.0
    ) -> None:
        url = url or os.environ.get("ONI_URL", DEFAULT_URL)
        token = token if token is not None else os.environ.get("ONI_TOKEN")
        headers = {"Authorization": f"Bearer {token}"} if token else {}
        self.http = httpx.Client(base_url=url, headers=headers, timeout=timeout)

    def close(self) -> None:
        self.http.close()

    def __enter__(self) -> "Client":
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()

    # --- runs and groups ------------------------------------------------------------------

    def runs(self, q: str | None = None, **filters: Any) -> pd.DataFrame:
        """Every run ``GET /api/runs`` finds (all pages), one row each: ``q`` is the run
        table's search (``"method:ranking beta>0.1"``); other filters: ``status``, ``group_id``,
        ``task``, ``method``, ``tag``, ``archived`` ("hide", "include", "only"), ``sort``,
        ``order``. The ``config`` column holds each run's config dict."""
        params = {"q": q, **filters}
        return _frame(self._pages("/api/runs", params), index="id")

    def run(self, run_id: int) -> dict[str, Any]:
        return self._get(f"/api/runs/{run_id}")

    def groups(self, q: str | None = None) -> pd.DataFrame:
        """Every seed group, newest first: ``run_ids`` and ``statuses`` (counts per status)."""
        return _frame(self._pages("/api/groups", {"q": q}), index="id")

    def group(self, group_id: int) -> dict[str, Any]:
        return self._get(f"/api/groups/{group_id}")

    def launch(self, seeds: Sequence[int] = (0,), **config: Any) -> dict[str, Any]:
        """``POST /api/runs``: one queued run per seed, in one new group. ``config`` is the rest
        of RunCreate (task, method, steps, goal, beta, reward_free, ext_coeff, preset, device,
        ...). Returns ``{"group": {...}, "runs": [...]}``."""
        return self._send("POST", "/api/runs", json={**config, "seeds": list(seeds)})

    def cancel(self, run_id: int) -> dict[str, Any]:
        return self._send("POST", f"/api/runs/{run_id}/cancel")

    def wait(
        self,
        runs: Iterable[int] = (),
        group: int | None = None,
        poll_s: float = 10.0,
        timeout_s: float | None = None,
    ) -> pd.DataFrame:
        """Polls until every run given (and every run of ``group``) has a final status;
        returns those runs. TimeoutError after ``timeout_s`` names the runs still going."""
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        run_ids = _ids(runs)
        if group is not None:
            run_ids += self.group(group)["run_ids"]
        while True:
            current = [self.run(run_id) for run_id in dict.fromkeys(run_ids)]
            going = {r["id"]: r["status"] for r in current if r["status"] not in FINAL_STATUSES}
            if not going:
                return _frame(current, index="id")
            if deadline is not None and time.monotonic() > deadline:
                raise TimeoutError(f"runs still going: {going}")
            time.sleep(poll_s)

    # --- tables ---------------------------------------------------------------------------

    def metrics(
        self, runs: Iterable[int] = (), group: int | Iterable[int] = (), keys: Iterable[str] = ()
    ) -> pd.DataFrame:
        """Every stored point of the runs (and groups) given, at full resolution: columns
        ``run_id, key, env_step, wall_time, value``, sorted by run, key, env step."""
        return self._export("metrics", runs, group, key=list(keys))

    def episodes(self, runs: Iterable[int] = (), group: int | Iterable[int] = ()) -> pd.DataFrame:
        """One row per episode: ``run_id, env_step, wall_time`` and the episode's statistics
        (``reward``, ``len``, ``success``, ``score``, ``gold``, ``scout``, ...), NaN where a
        record has no such field."""
        return self._export("episodes", runs, group)

    def labels(self, runs: Iterable[int] = (), group: int | Iterable[int] = ()) -> pd.DataFrame:
        """The runs' LLM labels: caption, prompt version, model, value, parse status, the raw
        answer and latency, and the human override in force (``override_value`` etc.)."""
        return self._export("labels", runs, group)

    def pair_labels(
        self, runs: Iterable[int] = (), group: int | Iterable[int] = ()
    ) -> pd.DataFrame:
        """The runs' pair preferences (ranking): 1 caption_a, 2 caption_b, 0 a tie."""
        return self._export("pairs", runs, group)

    def captions(self, runs: Iterable[int] = (), group: int | Iterable[int] = ()) -> pd.DataFrame:
        """The captions each run saw: ``count`` in that run, ``seen`` over all runs."""
        return self._export("captions", runs, group)

    def caption_search(self, **filters: Any) -> pd.DataFrame:
        """What the caption browser finds (q, label, prompt_version_id, model, run_id,
        parse_status, sort), one row per label with the override in force."""
        return self._table("/api/exports/caption-search", filters)

    def compare(
        self,
        key: str,
        runs: Iterable[int] = (),
        group: int | Iterable[int] = (),
        grid: int = 200,
        **options: Any,
    ) -> pd.DataFrame:
        """``GET /api/compare`` as one long frame: per selection (``label``) and grid point
        ``x``, the mean over its runs and the band ``lo``..``hi`` (further options: axis,
        smooth and whatever else the endpoint takes)."""
        params = {"key": key, "run": _ids(runs), "group": _ids(group), "grid": grid, **options}
        frames = []
        for series in self._get("/api/compare", params)["series"]:
            # Per grid point only: "runs" (one entry per run) and "run_ids" are not columns.
            columns = {
                k: v
                for k, v in series.items()
                if isinstance(v, list) and k not in ("run_ids", "runs")
            }
            frame = pd.DataFrame(columns)
            frame.insert(0, "label", series["label"])
            frames.append(frame)
        return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()

    # --- plumbing -------------------------------------------------------------------------

    def _export(
        self, kind: str, runs: Iterable[int], group: int | Iterable[int], **params: Any
    ) -> pd.DataFrame:
        return self._table(
            f"/api/exports/{kind}", {"run": _ids(runs), "group": _ids(group), **params}
        )

    def _table(self, path: str, params: dict[str, Any]) -> pd.DataFrame:
        """A CSV export read as it streams: the body is parsed from the socket, never held
        twice."""
        params = {**_clean(params), "format": "csv"}
        with self.http.stream("GET", path, params=params) as response:
            if response.is_error:
                response.read()
                _raise(response)
            body = io.BufferedReader(_Reader(response.iter_bytes()))
            return pd.read_csv(body, keep_default_na=False, na_values=[""])

    def _pages(self, path: str, params: dict[str, Any]) -> Iterator[dict[str, Any]]:
        params = {**_clean(params), "limit": PAGE}
        while True:
            page = self._get(path, params)
            yield from page["items"]
            if page["next_cursor"] is None:
                return
            params["cursor"] = page["next_cursor"]

    def _get(self, path: str, params: dict[str, Any] | None = None) -> Any:
        return self._send("GET", path, params=_clean(params or {}))

    def _send(self, method: str, path: str, **kwargs: Any) -> Any:
        response = self.http.request(method, path, **kwargs)
        if response.is_error:
            _raise(response)
        return response.json()


def _raise(response: httpx.Response) -> None:
    try:
        detail = response.json().get("detail")
    except ValueError:
        detail = response.text
    raise ApiError(response.status_code, detail, response.request.method, response.url.path)


def _ids(ids: int | Iterable[int]) -> list[int]:
    # numbers.Integral: ids taken from a DataFrame are numpy integers.
    return [int(ids)] if isinstance(ids, numbers.Integral) else [int(i) for i in ids]


def _clean(params: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in params.items() if v is not None and v != []}


def _frame(rows: Iterable[dict[str, Any]], index: str) -> pd.DataFrame:
    frame = pd.DataFrame(list(rows))
    return frame.set_index(index, drop=False) if index in frame else frame


class _Reader(io.RawIOBase):
    """A file over an iterator of byte chunks, for pandas to read a response as it arrives."""

    def __init__(self, chunks: Iterator[bytes]) -> None:
        self.chunks = chunks
        self.pending = b""

    def readable(self) -> bool:
        return True

    def readinto(self, buffer: Any) -> int:
        while not self.pending:
            try:
                self.pending = next(self.chunks)
            except StopIteration:
                return 0
        size = min(len(buffer), len(self.pending))
        buffer[:size] = self.pending[:size]
        self.pending = self.pending[size:]
        return size
