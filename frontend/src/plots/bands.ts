// Confidence bands of compared runs and seed groups: the mean of the group on the common grid and
// its 95% Student-t interval (computed by the API). A band needs both edges; where either is
// null (one run, a non-finite value) the band breaks there instead of being drawn to zero.
import type { Trace } from "plotly.js-dist-min";
import type { CompareSeries } from "../types";
import { withAlpha } from "./downsample";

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

/**
 * One closed polygon per segment (lo left to right, then hi right to left, filled "toself"):
 * unlike "tonexty" fills it never bridges a gap nor pairs with another group's trace.
 */
export function bandTraces(series: CompareSeries, color: string): Trace[] {
  const label = series.label;
  const band = bandSegments(series).map(
    (s, i): Trace => ({
      x: [...s.x, ...[...s.x].reverse()],
      y: [...s.lo, ...[...s.hi].reverse()],
      type: "scatter", mode: "lines", fill: "toself", fillcolor: withAlpha(color, 0.18),
      line: { color, width: 0 }, name: `${label} 95% CI`, legendgroup: label,
      showlegend: i === 0, hoverinfo: "skip",
    }),
  );
  const mean: Trace = {
    x: series.x, y: series.mean, type: "scatter", mode: "lines", name: `${label} (n=${series.n})`,
    line: { color, width: 2 }, legendgroup: label, connectgaps: false,
  };
  return [...band, mean];
}
