import { describe, expect, it } from "vitest";
import type { MetricSeries } from "../types";
import { ema, seriesX } from "./smooth";

describe("ema", () => {
  it("is the identity at weight 0 and keeps a constant constant (debiased)", () => {
    expect(ema([3, -1, 4], 0)).toEqual([3, -1, 4]);
    ema(Array(50).fill(5), 0.9).forEach((v) => expect(v).toBeCloseTo(5, 12));
  });

  it("matches the API's smoothing on known values", () => {
    // s0 = 0; s1 = 0.5 * 0 + 0.5 * 10 = 5, debiased by 1 - 0.25 (backend/services/metrics.py ema).
    const [a, b] = ema([0, 10], 0.5) as number[];
    expect(a).toBe(0);
    expect(b).toBeCloseTo(5 / 0.75, 12);
  });

  it("lags a step and leaves nulls where they are", () => {
    const smoothed = ema([0, 0, null, 1, 1, 1], 0.6);
    expect(smoothed[2]).toBeNull();
    expect(smoothed[3] as number).toBeGreaterThan(0);
    expect(smoothed[3] as number).toBeLessThan(1);
    expect(smoothed[5] as number).toBeGreaterThan(smoothed[3] as number);
  });
});

describe("seriesX", () => {
  const series: MetricSeries = {
    key: "reward", stored: 3, shown: 3, env_step: [10, 20, 30], value: [1, 2, 3], min: [1, 2, 3], max: [1, 2, 3],
    wall_time: [1000, 1004, 1010],
  };

  it("gives env steps, seconds since the first point, or dates", () => {
    expect(seriesX(series, "env_step")).toEqual([10, 20, 30]);
    expect(seriesX(series, "relative_time")).toEqual([0, 4, 10]);
    expect(seriesX(series, "wall_time")).toEqual([
      "1970-01-01T00:16:40.000Z", "1970-01-01T00:16:44.000Z", "1970-01-01T00:16:50.000Z",
    ]);
  });

  it("has nothing on a time axis until the wall times came", () => {
    expect(seriesX({ ...series, wall_time: null }, "relative_time")).toEqual([]);
    expect(seriesX({ ...series, wall_time: [1000] }, "wall_time")).toEqual([]);
  });
});
