import { afterEach, describe, expect, it, vi } from "vitest";
import { cleanup, fireEvent, render, screen, waitFor } from "@testing-library/react";
import type { Trace } from "plotly.js-dist-min";
import { jsonResponse } from "../testUtils";
import type { MetricSeries, RunDetail } from "../types";
import RunDetailPage from "./RunDetail";

// Plotly does not draw in jsdom: each plot writes out its traces' names, x values and y axis.
vi.mock("../components/Plot", () => ({
  default: ({ traces, logY, xTitle, testId }: { traces: Trace[]; logY?: boolean; xTitle?: string; testId?: string }) => (
    <div
      data-testid={testId}
      data-names={traces.map((t) => t.name).join("|")}
      data-x={JSON.stringify(traces.at(-1)?.x ?? [])}
      data-y={JSON.stringify(traces.at(-1)?.y ?? [])}
      data-log-y={String(Boolean(logY))}
      data-x-title={xTitle}
    />
  ),
}));

afterEach(cleanup);

const run: RunDetail = {
  id: 9, group_id: null, name: "score-none", task: "score", method: "none", seed: 1, status: "succeeded",
  scheduler: "local", scheduler_id: null, config: {}, prompt_version_id: 1, llm_url: null, llm_model: null,
  warm_start: false, env_steps: 300, created_at: "2026-01-01T00:00:00", started_at: "2026-01-01T00:00:00",
  finished_at: "2026-01-01T01:00:00", exit_code: 0, exit_reason: null, labels: 0, fps: 100, group_tags: [], label_failures: 0, last_label_at: null, script: null,
  tags: [], note: "", archived_at: null, summary: {},
};

function serve() {
  const wallTimeAsked: boolean[] = [];
  vi.stubGlobal("fetch", vi.fn(async (input: RequestInfo | URL) => {
    const url = new URL(typeof input === "string" ? input : input instanceof URL ? input.href : input.url, "http://x");
    const path = url.pathname;
    if (path === "/api/runs/9") return jsonResponse(run);
    if (path === "/api/runs/9/metric-keys") return jsonResponse([{ key: "reward", count: 3 }]);
    if (path === "/api/runs/9/metrics") {
      const wall = url.searchParams.get("wall_time") === "true";
      wallTimeAsked.push(wall);
      const series: MetricSeries = {
        key: "reward", stored: 3, shown: 3, env_step: [100, 200, 300], value: [0, 10, 10], min: [0, 10, 10],
        max: [0, 10, 10], wall_time: wall ? [5000, 5030, 5090] : null,
      };
      return jsonResponse({ run_id: 9, series: [series] });
    }
    if (path === "/api/runs/9/events") return jsonResponse([]);
    if (path === "/api/runs/9/log") return jsonResponse({ run_id: 9, path: null, lines: [], truncated: false });
    if (path === "/api/captions") return jsonResponse({ items: [], next_cursor: null });
    return jsonResponse({ detail: `no mock for ${path}` }, 404, "Not Found");
  }));
  return wallTimeAsked;
}

describe("RunDetailPage: axis, smoothing and log scale for every panel", () => {
  it("asks for wall times only for a time axis and draws seconds since the first point", async () => {
    const asked = serve();
    render(<RunDetailPage runId={9} />);
    const plot = await screen.findByTestId("plot-return");
    expect(JSON.parse(plot.dataset.x ?? "")).toEqual([100, 200, 300]);
    expect(asked).toEqual([false]);
    fireEvent.change(screen.getByLabelText("X axis"), { target: { value: "relative_time" } });
    await waitFor(() => expect(JSON.parse(screen.getByTestId("plot-return").dataset.x ?? "")).toEqual([0, 30, 90]));
    expect(asked).toEqual([false, true]);
    expect(screen.getByTestId("plot-return").dataset.xTitle).toBe("relative time (s)");
    fireEvent.change(screen.getByLabelText("X axis"), { target: { value: "wall_time" } });
    await waitFor(() => expect(JSON.parse(screen.getByTestId("plot-return").dataset.x ?? "")[0]).toBe("1970-01-01T01:23:20.000Z"));
  });

  it("smooths the mean over a faint raw line, and switches the y axis to log", async () => {
    serve();
    render(<RunDetailPage runId={9} />);
    const plot = await screen.findByTestId("plot-return");
    expect(plot.dataset.names).toBe("reward");
    fireEvent.change(screen.getByLabelText("Smoothing"), { target: { value: "0.5" } });
    const smoothed = screen.getByTestId("plot-return");
    expect(smoothed.dataset.names).toBe("reward (raw)|reward");
    const y = JSON.parse(smoothed.dataset.y ?? "") as number[];
    expect(y[0]).toBe(0);
    expect(y[1]).toBeCloseTo(5 / 0.75, 9); // the API's debiased EMA
    expect(smoothed.dataset.logY).toBe("false");
    fireEvent.click(screen.getByLabelText("Log y"));
    expect(screen.getByTestId("plot-return").dataset.logY).toBe("true");
  });
});
