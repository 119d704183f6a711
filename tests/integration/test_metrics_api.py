"""Metric curves through the API on SQLite and PostgreSQL: SQL downsampling, keys, comparisons."""

import math

import numpy as np
import pytest
from fastapi.testclient import TestClient
from sqlalchemy import insert

from backend.db.models import Metric, Run, RunGroup
from backend.db.session import make_session_factory
from backend.services.bands import t_critical
from tests.support.api import create_run_row


def _insert(client: TestClient, run_id: int, key: str, steps, values, wall=None) -> None:
    wall = steps if wall is None else wall
    rows = [
        {"run_id": run_id, "key": key, "env_step": int(s), "wall_time": float(w), "value": float(v)}
        for s, v, w in zip(steps, values, wall, strict=True)
    ]
    with make_session_factory(client.app.state.engine)() as session:
        session.execute(insert(Metric), rows)
        session.commit()


def _group(client: TestClient, name: str = "sweep") -> int:
    with make_session_factory(client.app.state.engine)() as session:
        group = RunGroup(name=name, config={})
        session.add(group)
        session.commit()
        return group.id


def _series(client: TestClient, run_id: int, *keys: str, **params) -> list[dict]:
    response = client.get(f"/api/runs/{run_id}/metrics", params={"key": list(keys), **params})
    assert response.status_code == 200, response.text
    assert response.json()["run_id"] == run_id
    return response.json()["series"]


def test_long_series_is_downsampled_with_its_spike_and_dip(client: TestClient) -> None:
    run_id, _ = create_run_row(client)
    steps = np.arange(100_000) * 64
    values = np.sin(steps / 50_000.0)
    values[54_321], values[77_777] = 1e6, -1e6  # single points: a mean alone would hide them
    _insert(client, run_id, "reward", steps, values)
    _insert(client, run_id, "len", np.arange(10), np.arange(10))

    reward, length = _series(client, run_id, "reward", "len", max_points=2000)
    assert reward["key"] == "reward" and reward["stored"] == 100_000
    assert 1900 <= reward["shown"] == len(reward["env_step"]) <= 2000
    assert np.all(np.diff(reward["env_step"]) > 0)
    assert reward["env_step"][0] >= 0 and reward["env_step"][-1] <= steps[-1]
    assert max(reward["max"]) == 1e6 and min(reward["min"]) == -1e6
    assert sorted(reward["max"])[-2] <= 1.0  # the spike is in one bucket only
    lo, mid, hi = (np.array(reward[k]) for k in ("min", "value", "max"))
    assert np.all(lo <= mid) and np.all(mid <= hi)
    assert length["stored"] == length["shown"] == 10
    assert reward["wall_time"] is None  # only when asked for

    few = _series(client, run_id, "reward", max_points=10)[0]
    assert few["shown"] == 10 and few["stored"] == 100_000
    assert max(few["max"]) == 1e6


def test_short_series_comes_back_whole_and_exact(client: TestClient) -> None:
    run_id, _ = create_run_row(client)
    # Uneven steps: with 2000 buckets over 0..9000 the first three share a bucket.
    steps = [0, 1, 2, 3001, 3002, 9000]
    values = [0.5, -2.25, 7.0, 1e-9, 3.0, 42.0]
    _insert(client, run_id, "true_objective", steps, values)

    (series,) = _series(client, run_id, "true_objective")
    assert series["stored"] == series["shown"] == 6
    assert series["env_step"] == steps
    assert series["value"] == series["min"] == series["max"] == values

    (capped,) = _series(client, run_id, "true_objective", max_points=3)
    assert capped["stored"] == 6 and capped["shown"] == 3
    assert capped["min"] == [-2.25, 1e-9, 42.0] and capped["max"] == [7.0, 3.0, 42.0]


def test_wall_times_of_the_buckets_when_asked_for(client: TestClient) -> None:
    run_id, _ = create_run_row(client)
    _insert(client, run_id, "reward", [0, 10, 20, 30], [1, 2, 3, 4], wall=[100, 101, 103, 106])
    (whole,) = _series(client, run_id, "reward", wall_time="true")
    assert whole["wall_time"] == [100, 101, 103, 106]
    (halves,) = _series(client, run_id, "reward", wall_time="true", max_points=2)
    assert halves["wall_time"] == [100.5, 104.5]  # the mean of each bucket


def test_unknown_key_is_an_empty_series(client: TestClient) -> None:
    run_id, _ = create_run_row(client)
    (series,) = _series(client, run_id, "fps")
    assert series == {"key": "fps", "stored": 0, "shown": 0, "env_step": [], "value": [],
                      "min": [], "max": [], "wall_time": None}  # fmt: skip


def test_metric_keys_with_counts(client: TestClient) -> None:
    run_id, _ = create_run_row(client)
    other, _ = create_run_row(client)
    _insert(client, run_id, "reward", range(5), range(5))
    _insert(client, run_id, "fps", range(3), range(3))
    _insert(client, other, "len", range(7), range(7))
    response = client.get(f"/api/runs/{run_id}/metric-keys")
    assert response.status_code == 200
    assert response.json() == [{"key": "fps", "count": 3}, {"key": "reward", "count": 5}]


def _seed_group(client: TestClient, slopes, last_steps, wall_offsets=None) -> tuple[int, list[int]]:
    group_id = _group(client)
    run_ids = []
    for seed, (slope, last) in enumerate(zip(slopes, last_steps, strict=True)):
        run_id, _ = create_run_row(client, group_id=group_id, seed=seed)
        steps = np.arange(0, last + 1, 10)
        offset = wall_offsets[seed] if wall_offsets else 0.0
        _insert(client, run_id, "reward", steps, slope * steps, wall=offset + steps / 100.0)
        run_ids.append(run_id)
    return group_id, run_ids


def _compare(client: TestClient, **params) -> dict:
    response = client.get("/api/compare", params={"key": "reward", **params})
    assert response.status_code == 200, response.text
    return response.json()


def test_compare_seed_group_mean_and_ci_of_linear_curves(client: TestClient) -> None:
    group_id, run_ids = _seed_group(client, slopes=[1.0, 2.0, 3.0], last_steps=[990] * 3)
    body = _compare(client, group=group_id, run=run_ids[0], grid=34)
    assert body["key"] == "reward" and body["axis"] == "env_step"
    single, band = body["series"]

    assert band["run_ids"] == run_ids and band["n"] == 3
    x = np.array(band["x"])
    np.testing.assert_allclose(x, np.linspace(0, 990, 34))
    # Per x the seeds give x, 2x, 3x: mean 2x, sample std x, half-width t(2) x / sqrt(3).
    np.testing.assert_allclose(band["mean"], 2 * x, atol=1e-9)
    half = t_critical(2) * x / math.sqrt(3)
    np.testing.assert_allclose(band["lo"], 2 * x - half, atol=1e-9)
    np.testing.assert_allclose(band["hi"], 2 * x + half, atol=1e-9)
    assert np.all(np.array(band["lo"]) <= band["mean"]) and np.all(
        band["mean"] <= np.array(band["hi"])
    )

    assert single["run_ids"] == [run_ids[0]] and single["n"] == 1
    np.testing.assert_allclose(single["mean"], x, atol=1e-9)
    # One run has no interval of its mean: null edges, not a zero-wide band.
    assert single["lo"] == single["hi"] == [None] * 34 and single["count"] == [1] * 34
    assert body["points_stored"] == 4 * 100 and body["points_shown"] == 2 * 34
    # Final and best: each seed's last value 990, 1980, 2970, summarised like the band.
    assert band["final"]["value"] == pytest.approx(1980)
    half_final = t_critical(2) * 990 / math.sqrt(3)
    assert band["final"]["lo"] == pytest.approx(1980 - half_final)
    assert band["best"] == band["final"]  # rising curves: the best value is the last
    assert [r["final"] for r in band["runs"]] == pytest.approx([990, 1980, 2970])


def test_compare_uses_the_whole_range_and_counts_the_runs_at_each_point(
    client: TestClient,
) -> None:
    # Seeds of slope 1, 2, 3 that stop at steps 990, 500 and 740 (the second one crashed).
    group_id, run_ids = _seed_group(client, slopes=[1.0, 2.0, 3.0], last_steps=[990, 500, 740])
    _set_status(client, run_ids[1], "failed")
    (band,) = _compare(client, group=group_id, grid=100, band="minmax")["series"]
    x = np.array(band["x"])
    np.testing.assert_allclose(x, np.linspace(0, 990, 100))  # not cut to the shortest run
    count = np.array(band["count"])
    np.testing.assert_array_equal(count, (x <= 500).astype(int) + (x <= 740) + 1)
    mean, lo, hi = (np.array(band[k], dtype=float) for k in ("mean", "lo", "hi"))
    present = [(x <= 990), (x <= 500), (x <= 740)]
    slopes = np.array([1.0, 2.0, 3.0])
    for i in range(len(x)):
        here = slopes[[p[i] for p in present]]
        assert mean[i] == pytest.approx(here.mean() * x[i])
        assert (lo[i], hi[i]) == pytest.approx((here.min() * x[i], here.max() * x[i]))
    # Each run's own line stops where the run stopped; the crashed one says so.
    runs = {r["run_id"]: r for r in band["runs"]}
    crashed = runs[run_ids[1]]
    assert crashed["status"] == "failed" and crashed["x_last"] == 500
    assert crashed["y"][-1] is None and crashed["y"][0] == 0
    assert sum(v is not None for v in crashed["y"]) == int((x <= 500).sum())
    assert runs[run_ids[0]]["x_last"] == 990 and runs[run_ids[0]]["final"] == 990
    # Final: 990, 1000 and 2220 at each run's own end; min-max over them.
    assert band["final"] == {"value": pytest.approx(4210 / 3), "lo": 990, "hi": 2220}


def _set_status(client: TestClient, run_id: int, status: str) -> None:
    with make_session_factory(client.app.state.engine)() as session:
        session.get(Run, run_id).status = status
        session.commit()


@pytest.mark.parametrize("kind", ["ci95", "se", "sd", "minmax", "iqm"])
def test_compare_band_kinds(client: TestClient, kind: str) -> None:
    group_id, _ = _seed_group(client, slopes=[1.0, 2.0, 3.0, 4.0, 10.0], last_steps=[100] * 5)
    body = _compare(client, group=group_id, grid=11, band=kind)
    assert body["band"] == kind
    (band,) = body["series"]
    x = np.array(band["x"])
    slopes = np.array([1.0, 2.0, 3.0, 4.0, 10.0])
    centre = 3.0 if kind == "iqm" else 4.0  # IQM of 5: the middle three slopes, 2, 3, 4
    np.testing.assert_allclose(band["mean"], centre * x, atol=1e-9)
    lo, hi = np.array(band["lo"]), np.array(band["hi"])
    sd = slopes.std(ddof=1) * x
    t = t_critical(4) / math.sqrt(5)
    expected = {
        "ci95": (4 * x - t * sd, 4 * x + t * sd),
        "se": (4 * x - sd / math.sqrt(5), 4 * x + sd / math.sqrt(5)),
        "sd": (4 * x - sd, 4 * x + sd),
        "minmax": (x, 10 * x),
    }
    if kind in expected:
        np.testing.assert_allclose(lo, expected[kind][0], atol=1e-9)
        np.testing.assert_allclose(hi, expected[kind][1], atol=1e-9)
    else:
        # A percentile interval of resampled IQMs: inside min-max, around the IQM.
        assert np.all(lo[1:] < 3 * x[1:]) and np.all(3 * x[1:] < hi[1:])
        assert np.all(lo >= x - 1e-9) and np.all(hi <= 10 * x + 1e-9)
        assert band["final"]["value"] == pytest.approx(300)


def test_compare_groups_by_config_fields_across_launches(client: TestClient) -> None:
    # Two launches (groups); each has a classification run and a retrieval run.
    groups = [_group(client, "batch-a"), _group(client, "batch-b")]
    made = {}
    for g, group_id in enumerate(groups):
        for method, slope in (("classification", 2.0), ("retrieval", 1.0)):
            run_id, _ = create_run_row(
                client, group_id=group_id, seed=g, method=method, config={"beta": 0.1 * (g + 1)}
            )
            steps = np.arange(0, 101, 10)
            _insert(client, run_id, "reward", steps, (slope + g) * steps)
            made[(method, g)] = run_id
    body = _compare(client, group=groups, by="method", grid=11)
    assert body["by"] == ["method"]
    labels = [s["label"] for s in body["series"]]
    assert labels == ["method=classification", "method=retrieval"]
    classification, retrieval = body["series"]
    assert classification["run_ids"] == [made[("classification", 0)], made[("classification", 1)]]
    np.testing.assert_allclose(classification["mean"], 2.5 * np.array(classification["x"]))
    assert retrieval["n"] == 2
    # Where the compared runs differ: the method, the launch, beta; the seed is not listed.
    assert body["differing"] == ["beta", "group_id", "method"]
    assert classification["runs"][1]["config"] == {
        "beta": 0.2,
        "group_id": groups[1],
        "method": "classification",
    }
    two = _compare(client, group=groups, by=["method", "beta"], grid=11)
    assert [s["label"] for s in two["series"]] == [
        "method=classification · beta=0.1", "method=classification · beta=0.2",
        "method=retrieval · beta=0.1", "method=retrieval · beta=0.2",
    ]  # fmt: skip


def test_compare_best_is_the_max_or_the_min(client: TestClient) -> None:
    run_id, _ = create_run_row(client)
    _insert(client, run_id, "loss", [0, 1, 2, 3], [5.0, 1.0, 2.0, 3.0])
    (top,) = _compare(client, key="loss", run=run_id)["series"]
    (low,) = _compare(client, key="loss", run=run_id, best="min")["series"]
    assert top["best"]["value"] == 5.0 and low["best"]["value"] == 1.0
    assert top["final"]["value"] == low["final"]["value"] == 3.0
    assert top["final"]["lo"] is None  # one run: no interval


def test_compare_on_relative_time_since_each_runs_first_point(client: TestClient) -> None:
    group_id, _ = _seed_group(
        client, slopes=[1.0, 3.0], last_steps=[990, 990], wall_offsets=[1000.0, 5000.0]
    )
    body = _compare(client, group=group_id, axis="relative_time", grid=5)
    assert body["axis"] == "relative_time"
    (band,) = body["series"]
    np.testing.assert_allclose(band["x"], np.linspace(0, 9.9, 5))
    np.testing.assert_allclose(band["mean"], 2 * 100 * np.array(band["x"]), atol=1e-6)


def test_compare_on_wall_time_is_the_clock(client: TestClient) -> None:
    # Started 4000 s apart: on the clock the runs do not overlap, and each point counts one run.
    group_id, _ = _seed_group(
        client, slopes=[1.0, 3.0], last_steps=[990, 990], wall_offsets=[1000.0, 5000.0]
    )
    (band,) = _compare(client, group=group_id, axis="wall_time", grid=3)["series"]
    np.testing.assert_allclose(band["x"], [1000.0, 3004.95, 5009.9])
    assert band["count"] == [1, 0, 1] and band["mean"][1] is None


def test_compare_smoothing_lags_a_step_change(client: TestClient) -> None:
    run_id, _ = create_run_row(client)
    steps = np.arange(100)
    _insert(client, run_id, "reward", steps, (steps >= 50).astype(float))
    raw = _compare(client, run=run_id, grid=100)["series"][0]["mean"]
    smooth = _compare(client, run=run_id, grid=100, smooth=0.9)["series"][0]["mean"]
    assert raw[50] == 1.0 and 0 < smooth[50] < 0.2 and smooth[-1] > 0.95


def test_compare_leaves_out_runs_without_the_key(client: TestClient) -> None:
    group_id, run_ids = _seed_group(client, slopes=[1.0], last_steps=[100])
    create_run_row(client, group_id=group_id, seed=5)
    empty_group = _group(client, "empty")
    band, empty = _compare(client, group=[group_id, empty_group])["series"]
    assert band["n"] == 1 and len(band["run_ids"]) == 2
    assert empty == {"label": f"empty (group {empty_group})", "run_ids": [], "n": 0, "x": [],
                     "mean": [], "lo": [], "hi": [], "count": [], "final": None, "best": None,
                     "runs": []}  # fmt: skip
    # The run without a point is listed, with nothing to draw, and counts nowhere.
    silent = [r for r in band["runs"] if r["stored"] == 0]
    assert len(silent) == 1 and silent[0]["x_last"] is None
    assert set(silent[0]["y"]) == {None} and band["count"] == [1] * len(band["x"])


@pytest.mark.parametrize(
    ("path", "params"),
    [
        ("/api/runs/999999/metrics", {"key": "reward"}),
        ("/api/runs/999999/metric-keys", {}),
        ("/api/compare", {"key": "reward", "run": 999999}),
        ("/api/compare", {"key": "reward", "group": 999999}),
    ],
)
def test_unknown_run_or_group_is_404(client: TestClient, path: str, params: dict) -> None:
    response = client.get(path, params=params)
    assert response.status_code == 404
    assert "999999 not found" in response.json()["detail"]


@pytest.mark.parametrize(
    ("path", "params", "field"),
    [
        ("metrics", {"key": [f"k{i}" for i in range(21)]}, "key"),
        ("metrics", {}, "key"),
        ("metrics", {"key": "x" * 129}, "key"),
        ("metrics", {"key": "reward", "max_points": 1}, "max_points"),
        ("metrics", {"key": "reward", "max_points": 10_001}, "max_points"),
        ("metrics", {"key": "reward", "max_points": "many"}, "max_points"),
        ("compare", {"key": "reward"}, "run"),
        ("compare", {"run": "RUN"}, "key"),
        ("compare", {"key": "reward", "run": 0}, "run"),
        ("compare", {"key": "reward", "run": 1, "grid": 1}, "grid"),
        ("compare", {"key": "reward", "run": 1, "grid": 2001}, "grid"),
        ("compare", {"key": "reward", "run": 1, "axis": "time"}, "axis"),
        ("compare", {"key": "reward", "run": 1, "band": "ci99"}, "band"),
        ("compare", {"key": "reward", "run": 1, "by": "config.beta"}, "by"),
        ("compare", {"key": "reward", "run": 1, "by": [f"f{i}" for i in range(6)]}, "by"),
        ("compare", {"key": "reward", "run": 1, "best": "last"}, "best"),
        ("metrics", {"key": "reward", "wall_time": "maybe"}, "wall_time"),
        ("compare", {"key": "reward", "run": 1, "smooth": 1}, "smooth"),
        ("compare", {"key": "reward", "group": list(range(1, 52))}, "group"),
    ],
)
def test_bad_parameters_are_422_naming_the_field(
    client: TestClient, path: str, params: dict, field: str
) -> None:
    run_id, _ = create_run_row(client)
    url = f"/api/runs/{run_id}/metrics" if path == "metrics" else "/api/compare"
    response = client.get(url, params=params)
    assert response.status_code == 422, response.text
    assert any(field in error["loc"] for error in response.json()["detail"]), response.text
