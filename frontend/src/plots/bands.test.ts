import { describe, expect, it } from "vitest";
import type { CompareSeries } from "../types";
import { bandSegments, bandTraces } from "./bands";

const group: CompareSeries = {
  label: "retrieval (group 1)", run_ids: [1, 2, 3], n: 3,
  x: [0, 10, 20, 30, 40], mean: [1, 2, 3, 4, 5], lo: [0, 1, null, 3, 4], hi: [2, 3, null, 5, 6],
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
    expect(traces).toHaveLength(3);
    expect(first.x).toEqual([0, 10, 10, 0]);
    expect(first.y).toEqual([0, 1, 3, 2]);
    expect(second.x).toEqual([30, 40, 40, 30]);
    expect(second.y).toEqual([3, 4, 6, 5]);
    expect(first.fill).toBe("toself");
    expect(first.fillcolor).toBe("rgba(255, 127, 14, 0.18)");
  });

  it("puts the mean on top, named with n, and one legend entry for the band", () => {
    const traces = bandTraces(group, "#ff7f0e");
    const mean = traces[traces.length - 1];
    expect(mean.y).toEqual([1, 2, 3, 4, 5]);
    expect(mean.name).toBe("retrieval (group 1) (n=3)");
    expect(traces.slice(0, -1).map((t) => t.showlegend)).toEqual([true, false]);
    expect(new Set(traces.map((t) => t.legendgroup))).toEqual(new Set(["retrieval (group 1)"]));
  });
});
