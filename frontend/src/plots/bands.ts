// Bands of compared runs and seed groups, as the API computes them over the whole range: at each
// grid point the centre (mean, or IQM) and interval of the runs that reach it, and their count.
// A band needs both edges; where either is null (one run left for an interval that needs two, a
// non-finite value) the band breaks there instead of being drawn to zero. Behind it, optionally,
// each run's own thin line; a run that failed is marked where its curve stops, always.
import type { Datum, Trace } from "plotly.js-dist-min";
import type { Axis, BandKind, CompareSeries, Stat } from "../types";
import { withAlpha } from "./downsample";

export const BAND_LABELS: Record<BandKind, string> = {
  ci95: "95% CI of the mean",
  se: "mean ± 1 standard error",
  sd: "mean ± 1 standard deviation",
  minmax: "mean, min–max",
  iqm: "IQM, 95% stratified bootstrap CI",
};

export const BAND_KINDS = Object.keys(BAND_LABELS) as BandKind[];

/** Short names of the band, for legends. */
const BAND_SHORT: Record<BandKind, string> = {
  ci95: "95% CI", se: "± s.e.", sd: "± s.d.", minmax: "min–max", iqm: "IQM 95% CI",
};

export interface BandSegment {
  x: number[];
  lo: number[];
  hi: number[];
}

/** Maximal runs of grid points where both lo and hi are finite. */
export function bandSegments(series: Pick<CompareSeries, "x" | "lo" | "hi">): BandSegment[] {
  const segments: BandSegment[] = [];
  let current: BandSegment | null = null;
  series.x.forEach((x, i) => {
    const lo = series.lo[i];
    const hi = series.hi[i];
    if (lo === null || hi === null || lo === undefined || hi === undefined) {
      current = null;
      return;
    }
    if (current === null) {
      current = { x: [], lo: [], hi: [] };
      segments.push(current);
    }
    current.x.push(x);
    current.lo.push(lo);
    current.hi.push(hi);
  });
  return segments;
}

/** The x values as Plotly draws them: wall time (Unix seconds) as dates, the rest as numbers. */
export function axisValues(x: readonly number[], axis: Axis): Datum[] {
  return axis === "wall_time" ? x.map((s) => new Date(s * 1000).toISOString()) : [...x];
}

export interface BandOptions {
  band?: BandKind;
  axis?: Axis;
  /** Each run's thin line behind the centre. */
  perRun?: boolean;
}

/**
 * Per-run lines (optional), one closed polygon per band segment (lo left to right, then hi right
 * to left, filled "toself": unlike "tonexty" it never bridges a gap nor pairs with another
 * group's trace), the centre with the run count in its hover, and a mark where a failed run's
 * curve stops.
 */
export function bandTraces(series: CompareSeries, color: string, options: BandOptions = {}): Trace[] {
  const { band = "ci95", axis = "env_step", perRun = false } = options;
  const label = series.label;
  const xs = (x: number[]) => axisValues(x, axis);
  const runs: Trace[] = perRun
    ? series.runs.filter((r) => r.stored > 0).map((r): Trace => ({
      x: xs(series.x), y: r.y, type: "scatter", mode: "lines", name: `run ${r.run_id} (seed ${r.seed})`,
      line: { color, width: 0.8 }, opacity: 0.45, legendgroup: label, showlegend: false,
      connectgaps: false, hovertemplate: `run ${r.run_id} seed ${r.seed}: %{y:.4g}<extra></extra>`,
    }))
    : [];
  const polygons = bandSegments(series).map(
    (s, i): Trace => ({
      x: xs([...s.x, ...[...s.x].reverse()]),
      y: [...s.lo, ...[...s.hi].reverse()],
      type: "scatter", mode: "lines", fill: "toself", fillcolor: withAlpha(color, 0.18),
      line: { color, width: 0 }, name: `${label} ${BAND_SHORT[band]}`, legendgroup: label,
      showlegend: i === 0, hoverinfo: "skip",
    }),
  );
  const centre: Trace = {
    x: xs(series.x), y: series.mean, type: "scatter", mode: "lines",
    name: `${label} (${band === "iqm" ? "IQM, " : ""}n=${series.n})`,
    line: { color, width: 2 }, legendgroup: label, connectgaps: false, customdata: series.count,
    hovertemplate: `${band === "iqm" ? "IQM" : "mean"} %{y:.4g}, n=%{customdata}<extra>${label}</extra>`,
  };
  return [...runs, ...polygons, centre, ...failureMarks(series, color, axis)];
}

/** Where each failed run's curve stops: an × at its last grid point. */
export function failureMarks(series: CompareSeries, color: string, axis: Axis = "env_step"): Trace[] {
  const stops = series.runs.flatMap((r) => {
    if (r.status !== "failed") return [];
    const last = lastIndex(r.y);
    return last < 0 ? [] : [{ run: r, x: series.x[last], y: r.y[last] as number }];
  });
  if (stops.length === 0) return [];
  return [{
    x: axisValues(stops.map((s) => s.x), axis), y: stops.map((s) => s.y), type: "scatter", mode: "markers",
    name: `${series.label}: failed`, legendgroup: series.label, showlegend: false,
    marker: { color, symbol: "x", size: 10, line: { width: 2, color } },
    text: stops.map((s) => `run ${s.run.run_id} (seed ${s.run.seed}) failed here`),
    hovertemplate: "%{text}<extra></extra>",
  }];
}

function lastIndex(values: readonly (number | null)[]): number {
  for (let i = values.length - 1; i >= 0; i -= 1) if (values[i] !== null) return i;
  return -1;
}

/** "1.23 [0.98, 1.51]": a value with its interval; "—" when there is none. */
export function formatStat(stat: Stat | null): string {
  if (!stat || stat.value === null) return "—";
  const f = (v: number) => formatValue(v);
  return stat.lo === null || stat.hi === null ? f(stat.value) : `${f(stat.value)} [${f(stat.lo)}, ${f(stat.hi)}]`;
}

export function formatValue(v: number): string {
  return Math.abs(v) >= 1e4 || (v !== 0 && Math.abs(v) < 1e-3) ? v.toExponential(2) : Number(v.toPrecision(4)).toString();
}

/** How many of a series' runs have points, and how many of those failed: "3 runs, 1 failed". */
export function runCounts(series: CompareSeries): string {
  const reported = series.runs.filter((r) => r.stored > 0);
  const failed = series.runs.filter((r) => r.status === "failed").length;
  const silent = series.runs.length - reported.length;
  const parts = [`${reported.length} run${reported.length === 1 ? "" : "s"}`];
  if (failed) parts.push(`${failed} failed`);
  if (silent) parts.push(`${silent} without points`);
  return parts.join(", ");
}

/** The runs present at the end of the grid, when fewer than at its start (the band narrowed). */
export function countRange(series: CompareSeries): { most: number; last: number } {
  const most = series.count.length ? Math.max(...series.count) : 0;
  return { most, last: series.count.length ? series.count[series.count.length - 1] : 0 };
}
