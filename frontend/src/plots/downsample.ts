// Curves of one run as the API sends them: each shown point is a bucket of stored points with its
// mean, min and max (downsampled in SQL). The min/max band keeps spikes visible that the mean
// would hide; live points from the stream are appended as single-point buckets.
import type { Trace } from "plotly.js-dist-min";
import type { MetricPoint, MetricSeries } from "../types";

/** "1,999 shown / 1,000,000 stored" — whether the curve is the data or a summary of it. */
export function pointsShownText(shown: number, stored: number): string {
  const fmt = (n: number) => n.toLocaleString("en-US");
  return `${fmt(shown)} shown / ${fmt(stored)} stored`;
}

/** True when some bucket holds more than one distinct value, i.e. a band has something to show. */
export function hasSpread(series: MetricSeries): boolean {
  return series.min.some((lo, i) => lo !== null && series.max[i] !== null && lo !== series.max[i]);
}

/**
 * Plotly traces of one series: when downsampled, the min (invisible) and max (filled down to
 * it) of each bucket, then the bucket means on top. Nulls (non-finite values) break the lines.
 */
export function seriesTraces(series: MetricSeries, color: string, name = series.key): Trace[] {
  const x = series.env_step;
  const mean: Trace = {
    x, y: series.value, type: "scatter", mode: "lines", name, line: { color, width: 1.6 },
    legendgroup: name, connectgaps: false,
  };
  if (!hasSpread(series)) return [mean];
  const lo: Trace = {
    x, y: series.min, type: "scatter", mode: "lines", name: `${name} min`,
    line: { color, width: 0 }, showlegend: false, legendgroup: name, hoverinfo: "skip",
    connectgaps: false,
  };
  const hi: Trace = {
    x, y: series.max, type: "scatter", mode: "lines", name: `${name} min–max`,
    line: { color, width: 0 }, fill: "tonexty", fillcolor: withAlpha(color, 0.2),
    showlegend: false, legendgroup: name, hoverinfo: "skip", connectgaps: false,
  };
  return [lo, hi, mean];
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
  };
}

/** An empty series for a key the run has not reported yet (live points fill it). */
export function emptySeries(key: string): MetricSeries {
  return { key, stored: 0, shown: 0, env_step: [], value: [], min: [], max: [] };
}
