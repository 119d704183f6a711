import { describe, expect, it } from "vitest";
import type { MetricSeries } from "../types";
import { appendLivePoints, emptySeries, hasSpread, pointsShownText, seriesTraces } from "./downsample";

const downsampled: MetricSeries = {
  key: "reward", wall_time: null, stored: 1_000_000, shown: 3,
  env_step: [100, 200, 300], value: [1, 2, 3], min: [0, 1.5, -10], max: [2, 2.5, 3],
};

describe("pointsShownText", () => {
  it("says how many of the stored points the curve shows", () => {
    expect(pointsShownText(1999, 1_000_000)).toBe("1,999 shown / 1,000,000 stored");
    expect(pointsShownText(0, 0)).toBe("0 shown / 0 stored");
  });
});

describe("seriesTraces", () => {
  it("draws the min/max band of each bucket under the mean, band filled from max down to min", () => {
    const [lo, hi, mean] = seriesTraces(downsampled, "#1f77b4");
    expect(lo.y).toEqual([0, 1.5, -10]); // the spike to -10 survives downsampling
    expect(hi.y).toEqual([2, 2.5, 3]);
    expect(hi.fill).toBe("tonexty"); // fills down to the trace before it: lo
    expect(lo.fill).toBeUndefined();
    expect(hi.fillcolor).toBe("rgba(31, 119, 180, 0.2)");
    expect(mean.y).toEqual([1, 2, 3]);
    expect(mean.x).toEqual([100, 200, 300]);
    expect([lo.showlegend, hi.showlegend]).toEqual([false, false]);
  });

  it("draws only the line when every bucket is one value (nothing was downsampled)", () => {
    const raw: MetricSeries = { ...downsampled, stored: 3, min: [1, 2, 3], max: [1, 2, 3] };
    expect(hasSpread(raw)).toBe(false);
    const traces = seriesTraces(raw, "#000000");
    expect(traces).toHaveLength(1);
    expect(traces[0].y).toEqual([1, 2, 3]);
  });

  it("keeps nulls (non-finite values) as gaps rather than joining across them", () => {
    const gappy: MetricSeries = { ...downsampled, value: [1, null, 3], min: [0, null, 2], max: [2, null, 4] };
    const traces = seriesTraces(gappy, "#000000");
    expect(traces.map((t) => t.y[1])).toEqual([null, null, null]);
    expect(traces.every((t) => t.connectgaps === false)).toBe(true);
  });
});

describe("appendLivePoints", () => {
  const point = (env_step: number, value: number, key = "reward") => ({ key, env_step, wall_time: 0, value });

  it("appends the points of its key as single-point buckets, in the order given, and counts them", () => {
    const next = appendLivePoints(downsampled, [point(400, 4), point(450, 9, "fps"), point(500, 5), point(500, 6)]);
    expect(next.env_step).toEqual([100, 200, 300, 400, 500, 500]); // two at one step stay two
    expect(next.value.slice(3)).toEqual([4, 5, 6]);
    expect(next.min.slice(3)).toEqual([4, 5, 6]);
    expect(next.max.slice(3)).toEqual([4, 5, 6]);
    expect([next.shown, next.stored]).toEqual([6, 1_000_003]);
  });

  it("is the series itself when none of the points is of its key", () => {
    expect(appendLivePoints(downsampled, [point(400, 7, "fps")])).toBe(downsampled);
  });

  it("grows a series that had no history yet", () => {
    const next = appendLivePoints(emptySeries("fps"), [point(10, 100, "fps"), point(20, 110, "fps")]);
    expect(next).toMatchObject({ key: "fps", shown: 2, stored: 2, env_step: [10, 20], value: [100, 110] });
  });
});
