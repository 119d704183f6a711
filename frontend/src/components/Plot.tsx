import { useEffect, useRef, useState } from "react";
import type { Layout, Trace } from "plotly.js-dist-min";

interface Props {
  traces: Trace[];
  xTitle?: string;
  yTitle?: string;
  /** A fixed y range; autoscaled when left out. */
  yRange?: readonly [number, number];
  /** A logarithmic y axis (Plotly leaves out values <= 0). */
  logY?: boolean;
  height?: number;
  testId?: string;
  /** A vertical line at this x (the episode viewer's current step). */
  markerX?: number;
}

type PlotlyModule = typeof import("plotly.js-dist-min");
let plotly: Promise<PlotlyModule> | null = null;

// Plotly is ~1 MB: loaded once, on the first page that draws a curve.
function loadPlotly(): Promise<PlotlyModule> {
  plotly ??= import("plotly.js-dist-min");
  return plotly;
}

/** A Plotly chart redrawn in place (Plotly.react) whenever its traces change. */
export default function Plot({ traces, xTitle, yTitle, yRange, logY = false, height = 240, testId, markerX }: Props) {
  const ref = useRef<HTMLDivElement>(null);
  const [error, setError] = useState<string | null>(null);

  const [yLow, yHigh] = yRange ?? [undefined, undefined];
  useEffect(() => {
    const root = ref.current;
    if (!root) return;
    let cancelled = false;
    const layout: Layout = {
      height,
      margin: { l: 55, r: 10, t: 10, b: 40 },
      xaxis: { title: { text: xTitle ?? "" }, automargin: true },
      yaxis: {
        title: { text: yTitle ?? "" }, automargin: true, type: logY ? "log" : "linear",
        // A log axis takes its range in decades; a fixed linear range would not fit it.
        ...(yLow !== undefined && yHigh !== undefined && !logY ? { range: [yLow, yHigh] } : {}),
      },
      showlegend: traces.some((t) => t.showlegend !== false) && traces.length > 1,
      // Above the plot: below it, a legend of several rows runs into the x axis's title.
      legend: { orientation: "h", x: 0, y: 1.02, yanchor: "bottom" },
      uirevision: "keep", // zoom and pan survive live redraws
      shapes: markerX === undefined ? [] : [
        { type: "line", x0: markerX, x1: markerX, yref: "paper", y0: 0, y1: 1, line: { color: "#888", width: 1 } },
      ],
    };
    loadPlotly()
      .then((mod) => {
        if (!cancelled) return (mod.default ?? mod).react(root, traces, layout, { displaylogo: false, responsive: true });
      })
      .then(
        () => !cancelled && setError(null),
        (err: unknown) => !cancelled && setError(err instanceof Error ? err.message : String(err)),
      );
    return () => {
      cancelled = true;
    };
  }, [traces, xTitle, yTitle, yLow, yHigh, logY, height, markerX]);

  useEffect(() => {
    const root = ref.current;
    return () => {
      if (root) void loadPlotly().then((mod) => (mod.default ?? mod).purge(root), () => undefined);
    };
  }, []);

  return (
    <div className="plot" data-testid={testId} data-points={traces.reduce((n, t) => n + t.x.length, 0)} data-log-y={logY}>
      {error && <p className="error-text small">Plot failed: {error}</p>}
      <div ref={ref} />
    </div>
  );
}
