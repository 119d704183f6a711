"""Metric curves: downsampled series of one run, and bands of compared runs and seed groups.

Values that are not finite (a NaN loss, an infinite ratio) are sent as null: JSON has no NaN.
"""

from typing import Any, Literal

from backend.schemas.common import Schema

# env steps; seconds since each run's first point; the clock (Unix seconds)
Axis = Literal["env_step", "relative_time", "wall_time"]
# 95% t interval of the mean, standard error, standard deviation, min-max, IQM with a stratified
# bootstrap 95% interval (backend/services/bands.py)
BandKind = Literal["ci95", "se", "sd", "minmax", "iqm"]


class MetricSeries(Schema):
    key: str
    stored: int  # points stored for (run, key)
    shown: int  # points in this response (at most max_points)
    env_step: list[int]
    value: list[float | None]  # mean of each bucket (the point itself when not downsampled)
    min: list[float | None]
    max: list[float | None]
    wall_time: list[float] | None = None  # mean Unix time of each bucket, when asked for


class RunMetrics(Schema):
    run_id: int
    series: list[MetricSeries]


class MetricKey(Schema):
    key: str
    count: int


class Stat(Schema):
    """One value per run (its final or best value) summarised as the band is: centre, interval."""

    value: float | None
    lo: float | None
    hi: float | None


class CompareRun(Schema):
    run_id: int
    name: str
    seed: int
    status: str  # a failed (crashed) run's curve ends where it stopped
    stored: int  # its points of the key; 0: it reported none and is not in the statistics
    x_last: float | None  # the last x its curve reaches
    final: float | None  # its last value (smoothed when smoothing is on)
    best: float | None  # its largest value (smallest with best=min)
    y: list[float | None]  # on the series' grid; null outside the run's own range
    config: dict[str, Any]  # its values of the fields in which the compared runs differ


class CompareSeries(Schema):
    label: str
    run_ids: list[int]
    n: int  # runs that have the key (the most that any grid point can count)
    x: list[float]
    mean: list[float | None]  # the centre: the mean, or the interquartile mean with band=iqm
    lo: list[float | None]  # the band's edges at each x, over the runs present there
    hi: list[float | None]
    count: list[int]  # runs present at each x: the band narrows and ends where runs end
    final: Stat | None  # each run's final value, summarised by the band's statistic
    best: Stat | None
    runs: list[CompareRun]


class Compare(Schema):
    key: str
    axis: Axis
    band: BandKind
    by: list[str]  # the config fields the runs were grouped by (empty: by selection)
    differing: list[str]  # the config fields in which the compared runs differ
    series: list[CompareSeries]
    points_stored: int
    points_shown: int
