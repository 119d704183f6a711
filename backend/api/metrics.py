"""Metric curves of runs (downsampled in SQL) and comparisons of runs and seed groups."""

from typing import Annotated, Literal

import numpy as np
from fastapi import APIRouter, HTTPException, Query, status
from pydantic import Field

from backend.api.deps import SessionDep, get_run_or_404
from backend.api.errors import field_error
from backend.schemas.common import Id
from backend.schemas.metrics import (
    Axis,
    BandKind,
    Compare,
    CompareRun,
    CompareSeries,
    MetricKey,
    MetricSeries,
    RunMetrics,
    Stat,
)
from backend.services import compare as comparison
from backend.services import metrics

router = APIRouter(tags=["metrics"])

Key = Annotated[str, Field(min_length=1, max_length=128)]


def _json(values: np.ndarray) -> list[float | None]:
    if np.isfinite(values).all():
        return values.tolist()
    return [v if np.isfinite(v) else None for v in values.tolist()]


@router.get("/runs/{run_id}/metrics", response_model=RunMetrics)
def run_metrics(
    run_id: Id,
    session: SessionDep,
    key: Annotated[list[Key], Query(min_length=1, max_length=metrics.MAX_KEYS)],
    max_points: Annotated[int, Query(ge=2, le=metrics.MAX_MAX_POINTS)] = metrics.DEFAULT_MAX_POINTS,
    wall_time: bool = False,
) -> RunMetrics:
    get_run_or_404(session, run_id)
    series = []
    for name in dict.fromkeys(key):  # a key asked twice is sent once, in the order asked
        s = metrics.downsample(session, run_id, name, max_points, with_wall_time=wall_time)
        series.append(
            MetricSeries(
                key=name,
                stored=s.stored,
                shown=s.shown,
                env_step=s.env_step.tolist(),
                value=_json(s.value),
                min=_json(s.min),
                max=_json(s.max),
                wall_time=None if s.wall_time is None else s.wall_time.tolist(),
            )  # fmt: skip
        )
    return RunMetrics(run_id=run_id, series=series)


@router.get("/runs/{run_id}/metric-keys", response_model=list[MetricKey])
def run_metric_keys(run_id: Id, session: SessionDep) -> list[MetricKey]:
    get_run_or_404(session, run_id)
    return [MetricKey(key=k, count=n) for k, n in metrics.metric_keys(session, run_id)]


Field_ = Annotated[str, Field(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_]+$")]


@router.get("/compare", response_model=Compare)
def compare(
    session: SessionDep,
    key: Annotated[str, Query(min_length=1, max_length=128)],
    run: Annotated[list[Id], Query(max_length=comparison.MAX_SELECTIONS)] = [],  # noqa: B006
    group: Annotated[list[Id], Query(max_length=comparison.MAX_SELECTIONS)] = [],  # noqa: B006
    grid: Annotated[int, Query(ge=2, le=comparison.MAX_GRID)] = comparison.DEFAULT_GRID,
    axis: Axis = "env_step",
    smooth: Annotated[float, Query(ge=0, lt=1)] = 0.0,
    band: BandKind = "ci95",
    by: Annotated[list[Field_], Query(max_length=5)] = [],  # noqa: B006
    best: Literal["max", "min"] = "max",
) -> Compare:
    if not run and not group:
        raise field_error(422, "query", "run", "give at least one run or group")
    try:
        selections = comparison.resolve(session, run, group, by)
    except comparison.NotFoundError as err:
        raise HTTPException(status.HTTP_404_NOT_FOUND, str(err)) from err
    bands = comparison.compare(session, key, selections, grid, axis, smooth, band, best)
    differing = comparison.differing_fields([r for s in selections for r in s.runs])
    return Compare(
        key=key,
        axis=axis,
        band=band,
        by=list(by),
        differing=differing,
        series=[_series(b, differing) for b in bands],
        points_stored=sum(b.stored for b in bands),
        points_shown=sum(len(b.x) for b in bands),
    )


def _stat(stat: comparison.Stat | None) -> Stat | None:
    if stat is None:
        return None
    value, lo, hi = (v if np.isfinite(v) else None for v in (stat.value, stat.lo, stat.hi))
    return Stat(value=value, lo=lo, hi=hi)


def _series(b: comparison.Band, differing: list[str]) -> CompareSeries:
    return CompareSeries(
        label=b.label,
        run_ids=b.run_ids,
        n=b.n,
        x=b.x.tolist(),
        mean=_json(b.centre),
        lo=_json(b.lo),
        hi=_json(b.hi),
        count=b.count.tolist(),
        final=_stat(b.final),
        best=_stat(b.best),
        runs=[
            CompareRun(
                run_id=r.run.id,
                name=r.run.name,
                seed=r.run.seed,
                status=r.run.status,
                stored=r.stored,
                x_last=r.x_last,
                final=r.final,
                best=r.best,
                y=_json(r.y),
                config={field: r.run.config.get(field) for field in differing},
            )
            for r in b.runs
        ],
    )
