"""Metric curves: downsampled series of one run, and bands of compared runs and seed groups.

Values that are not finite (a NaN loss, an infinite ratio) are sent as null: JSON has no NaN.
"""

from typing import Literal

from pydantic import BaseModel


class MetricSeries(BaseModel):
    key: str
    stored: int  # points stored for (run, key)
    shown: int  # points in this response (at most max_points)
    env_step: list[int]
    value: list[float | None]  # mean of each bucket (the point itself when not downsampled)
    min: list[float | None]
    max: list[float | None]


class RunMetrics(BaseModel):
    run_id: int
    series: list[MetricSeries]


class MetricKey(BaseModel):
    key: str
    count: int


class CompareSeries(BaseModel):
    label: str
    run_ids: list[int]
    n: int  # runs that have the key and made the band
    x: list[float]
    mean: list[float | None]
    lo: list[float | None]  # 95% Student-t interval of the mean over the n runs
    hi: list[float | None]


class Compare(BaseModel):
    key: str
    axis: Literal["env_step", "wall_time"]
    series: list[CompareSeries]
    points_stored: int
    points_shown: int
