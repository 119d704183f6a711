// Curves of one run as the API sends them: each shown point is a bucket of stored points with its
// mean, min and max (downsampled in SQL). The min/max band keeps spikes visible that the mean
// would hide; live points from the stream are appended as single-point buckets.
import type { Trace } from "plotly.js-dist-min";
import type { Axis, MetricPoint, MetricSeries } from "../types";
import { ema, seriesX } from "./smooth";

/** "1,999 shown / 1,000,000 stored" — whether the curve is the data or a summary of it. */
export function pointsShownText(shown: number, stored: number): string {
  const fmt = (n: number) => n.toLocaleString("en-US");
  return `${fmt(shown)} shown / ${fmt(stored)} stored`;
}

/** True when some bucket holds more than one distinct value, i.e. a band has something to show. */
export function hasSpread(series: MetricSeries): boolean {
  return series.min.some((lo, i) => lo !== null && series.max[i] !== null && lo !== series.max[i]);
}

export interface SeriesView {
  axis?: Axis;
  /** EMA weight in [0, 1): the mean line smoothed, the raw one kept faint behind it. */
  smooth?: number;
}

/**
 * Plotly traces of one series: when downsampled, the min (invisible) and max (filled down to
 * it) of each bucket, then the bucket means on top (smoothed, over a faint raw line, when asked).
 * Nulls (non-finite values) break the lines. Nothing until the axis has its x values.
 */
export function seriesTraces(series: MetricSeries, color: string, name = series.key, view: SeriesView = {}): Trace[] {
  const { axis = "env_step", smooth = 0 } = view;
  const x = seriesX(series, axis);
  if (x.length === 0) return [];
  const mean: Trace = {
    x, y: smooth > 0 ? ema(series.value, smooth) : series.value, type: "scatter", mode: "lines", name,
    line: { color, width: 1.6 }, legendgroup: name, connectgaps: false,
  };
  const raw: Trace[] = smooth > 0
    ? [{
      x, y: series.value, type: "scatter", mode: "lines", name: `${name} (raw)`, line: { color, width: 1 },
      opacity: 0.3, showlegend: false, legendgroup: name, hoverinfo: "skip", connectgaps: false,
    }]
    : [];
  if (!hasSpread(series)) return [...raw, mean];
  const lo: Trace = {
    x, y: series.min, type: "scatter", mode: "lines", name: `${name} min`,
    line: { color, width: 0 }, showlegend: false, legendgroup: name, hoverinfo: "skip",
    connectgaps: false,
  };
  const hi: Trace = {
    x, y: series.max, type: "scatter", mode: "lines", name: `${name} min–max`,
    line: { color, width: 0 }, fill: "tonexty", fillcolor: withAlpha(color, smooth > 0 ? 0.1 : 0.2),
    showlegend: false, legendgroup: name, hoverinfo: "skip", connectgaps: false,
  };
  return [lo, hi, ...raw, mean];
}

/** `#rrggbb` with an alpha, as rgba(). */
export function withAlpha(hex: string, alpha: number): string {
  const n = Number.parseInt(hex.replace("#", ""), 16);
  return `rgba(${(n >> 16) & 255}, ${(n >> 8) & 255}, ${n & 255}, ${alpha})`;
}

/**
 * The series with live points of its key appended (each its own bucket) in the order given, the
 * order stored: the caller hands over only points the history does not hold (plots/liveMerge.ts
 * knows which), ties at one env step included; `stored` counts them.
 */
export function appendLivePoints(series: MetricSeries, points: readonly MetricPoint[]): MetricSeries {
  const fresh = points.filter((p) => p.key === series.key);
  if (fresh.length === 0) return series;
  const values = fresh.map((p) => p.value);
  return {
    ...series,
    stored: series.stored + fresh.length,
    shown: series.shown + fresh.length,
    env_step: [...series.env_step, ...fresh.map((p) => p.env_step)],
    value: [...series.value, ...values],
    min: [...series.min, ...values],
    max: [...series.max, ...values],
    // Kept only where the history came with its wall times (asked for by the time axes).
    wall_time: series.wall_time ? [...series.wall_time, ...fresh.map((p) => p.wall_time)] : series.wall_time,
  };
}

/** An empty series for a key the run has not reported yet (live points fill it). */
export function emptySeries(key: string): MetricSeries {
  return { key, stored: 0, shown: 0, env_step: [], value: [], min: [], max: [], wall_time: [] };
}
