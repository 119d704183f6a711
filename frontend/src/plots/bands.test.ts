import { describe, expect, it } from "vitest";
import type { CompareRun, CompareSeries } from "../types";
import { axisValues, bandSegments, bandTraces, countRange, failureMarks, formatStat, runCounts } from "./bands";

const run = (over: Partial<CompareRun>): CompareRun => ({
  run_id: 1, name: "r", seed: 0, status: "succeeded", stored: 5, x_last: 40, final: 5, best: 5,
  y: [1, 2, 3, 4, 5], config: {}, ...over,
});

const group: CompareSeries = {
  label: "retrieval (group 1)", run_ids: [1, 2, 3], n: 3,
  x: [0, 10, 20, 30, 40], mean: [1, 2, 3, 4, 5], lo: [0, 1, null, 3, 4], hi: [2, 3, null, 5, 6],
  count: [3, 3, 3, 2, 1], final: { value: 5, lo: 4, hi: 6 }, best: { value: 5, lo: null, hi: null },
  runs: [
    run({ run_id: 1, seed: 0 }),
    run({ run_id: 2, seed: 1, status: "failed", x_last: 20, y: [0, 1, 2.5, null, null] }),
    run({ run_id: 3, seed: 2, stored: 0, x_last: null, final: null, best: null, y: [null, null, null, null, null] }),
  ],
};

describe("bandSegments", () => {
  it("splits the band where an edge is missing instead of drawing it to zero", () => {
    expect(bandSegments(group)).toEqual([
      { x: [0, 10], lo: [0, 1], hi: [2, 3] },
      { x: [30, 40], lo: [3, 4], hi: [5, 6] },
    ]);
  });

  it("has no segment when no point has both edges (a single run has no interval)", () => {
    expect(bandSegments({ x: [0, 1], lo: [null, null], hi: [null, null] })).toEqual([]);
    expect(bandSegments({ x: [0, 1], lo: [1, null], hi: [null, 2] })).toEqual([]);
  });
});

describe("bandTraces", () => {
  it("closes each segment into a polygon: lo forwards, then hi backwards", () => {
    const traces = bandTraces(group, "#ff7f0e");
    const [first, second] = traces;
    expect(first.x).toEqual([0, 10, 10, 0]);
    expect(first.y).toEqual([0, 1, 3, 2]);
    expect(second.x).toEqual([30, 40, 40, 30]);
    expect(second.y).toEqual([3, 4, 6, 5]);
    expect(first.fill).toBe("toself");
    expect(first.fillcolor).toBe("rgba(255, 127, 14, 0.18)");
    expect(first.name).toBe("retrieval (group 1) 95% CI");
  });

  it("puts the centre on top, named with n, with the runs present at each x in its hover", () => {
    const traces = bandTraces(group, "#ff7f0e");
    const centre = traces[2];
    expect(centre.y).toEqual([1, 2, 3, 4, 5]);
    expect(centre.name).toBe("retrieval (group 1) (n=3)");
    expect(centre.customdata).toEqual([3, 3, 3, 2, 1]);
    expect(centre.hovertemplate).toContain("n=%{customdata}");
    expect(traces.slice(0, 2).map((t) => t.showlegend)).toEqual([true, false]);
    expect(new Set(traces.map((t) => t.legendgroup))).toEqual(new Set(["retrieval (group 1)"]));
  });

  it("names the IQM and its band", () => {
    const traces = bandTraces(group, "#ff7f0e", { band: "iqm" });
    expect(traces[0].name).toBe("retrieval (group 1) IQM 95% CI");
    expect(traces[2].name).toBe("retrieval (group 1) (IQM, n=3)");
  });

  it("draws a thin line per run that has points, behind the band, only when asked", () => {
    expect(bandTraces(group, "#1f77b4").filter((t) => t.name?.startsWith("run "))).toHaveLength(0);
    const traces = bandTraces(group, "#1f77b4", { perRun: true });
    const lines = traces.filter((t) => t.name?.startsWith("run "));
    expect(lines.map((t) => t.name)).toEqual(["run 1 (seed 0)", "run 2 (seed 1)"]);
    expect(traces.indexOf(lines[1])).toBeLessThan(traces.findIndex((t) => t.fill === "toself"));
    expect(lines[1].y).toEqual([0, 1, 2.5, null, null]);
    expect(lines[0].line?.width).toBeLessThan(1);
  });

  it("marks where a failed run stopped, with or without per-run lines", () => {
    const marks = failureMarks(group, "#1f77b4");
    expect(marks).toHaveLength(1);
    expect(marks[0].x).toEqual([20]);
    expect(marks[0].y).toEqual([2.5]);
    expect(marks[0].text).toEqual(["run 2 (seed 1) failed here"]);
    expect(bandTraces(group, "#1f77b4").at(-1)).toEqual(marks[0]);
    expect(failureMarks({ ...group, runs: [run({})] }, "#1f77b4")).toEqual([]);
  });

  it("draws wall time as dates", () => {
    expect(axisValues([0, 86400], "wall_time")).toEqual(["1970-01-01T00:00:00.000Z", "1970-01-02T00:00:00.000Z"]);
    expect(axisValues([0, 5], "relative_time")).toEqual([0, 5]);
    expect(bandTraces(group, "#1f77b4", { axis: "wall_time" })[2].x[0]).toBe("1970-01-01T00:00:00.000Z");
  });
});

describe("the series table", () => {
  it("writes a value with its interval, or alone, or a dash", () => {
    expect(formatStat({ value: 1.23456, lo: 0.98, hi: 1.5 })).toBe("1.235 [0.98, 1.5]");
    expect(formatStat({ value: 2, lo: null, hi: null })).toBe("2");
    expect(formatStat(null)).toBe("—");
    expect(formatStat({ value: 123456, lo: 1e5, hi: 2e5 })).toBe("1.23e+5 [1.00e+5, 2.00e+5]");
  });

  it("counts runs with points, failed ones and silent ones, and the runs left at the end", () => {
    expect(runCounts(group)).toBe("2 runs, 1 failed, 1 without points");
    expect(countRange(group)).toEqual({ most: 3, last: 1 });
  });
});
