// The run page's view of a curve: smoothing and the x axis, done in the browser on the buckets the
// API sent (the Compare page asks the API for both instead, which smooths each run before
// resampling it).
import type { Datum } from "plotly.js-dist-min";
import type { Axis, MetricSeries } from "../types";

/**
 * TensorBoard's smoothing, as the API's (backend/services/metrics.py ema): s_t = w s_(t-1) +
 * (1 - w) x_t, debiased by 1 - w^(t+1) so that the first points are not pulled towards zero.
 * Nulls (non-finite values) stay null and do not move the average.
 */
export function ema(values: readonly (number | null)[], weight: number): (number | null)[] {
  if (weight <= 0) return [...values];
  let last = 0;
  let seen = 0;
  return values.map((v) => {
    if (v === null) return null;
    last = weight * last + (1 - weight) * v;
    seen += 1;
    return last / (1 - weight ** seen);
  });
}

export const AXIS_LABELS: Record<Axis, string> = {
  env_step: "env steps",
  relative_time: "relative time (s)",
  wall_time: "wall time",
};

/** The x of each bucket on the chosen axis; empty until the series has its wall times. */
export function seriesX(series: MetricSeries, axis: Axis): Datum[] {
  if (axis === "env_step") return series.env_step;
  const wall = series.wall_time;
  if (!wall || wall.length !== series.env_step.length) return [];
  if (axis === "wall_time") return wall.map((s) => new Date(s * 1000).toISOString());
  const first = Math.min(...wall);
  return wall.map((s) => s - first);
}
