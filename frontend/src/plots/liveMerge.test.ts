import { describe, expect, it } from "vitest";
import type { MetricPoint, MetricSeries } from "../types";
import { addLive, historyBehind, liveCurves, NO_LIVE, startLive, trimLive } from "./liveMerge";

const point = (env_step: number, value: number, key = "reward"): MetricPoint => ({ key, env_step, wall_time: env_step, value });

/** The exact history of `points` (a short series comes back whole). */
function history(points: MetricPoint[], key = "reward"): MetricSeries {
  const mine = points.filter((p) => p.key === key);
  const values = mine.map((p) => p.value);
  return {
    key, wall_time: null, stored: mine.length, shown: mine.length, env_step: mine.map((p) => p.env_step),
    value: values, min: values, max: values,
  };
}

// What the database holds, in the order stored: two episodes end at step 20, both with value 0.
const stored = [point(10, 1), point(20, 0), point(20, 0), point(30, 2), point(40, 0), point(40, 0), point(50, 3)];

describe("liveCurves", () => {
  it("equals the database point for point wherever the history request lands", () => {
    for (let streamStart = 0; streamStart <= stored.length; streamStart++) {
      for (let historyAt = streamStart; historyAt <= stored.length; historyAt++) {
        // The stream said `streamStart` points were stored; the history saw `historyAt`.
        let live = startLive({ reward: streamStart });
        live = addLive(live, stored.slice(streamStart, historyAt + 1)); // some arrive before…
        const loaded = { reward: history(stored.slice(0, historyAt)) };
        live = addLive(live, stored.slice(historyAt + 1)); // …the rest after
        const merged = liveCurves(loaded, live).reward;
        expect(merged.env_step).toEqual(stored.map((p) => p.env_step));
        expect(merged.value).toEqual(stored.map((p) => p.value));
        expect(merged.stored).toBe(stored.length);
        // Trimming what the history holds changes nothing drawn.
        expect(liveCurves(loaded, trimLive(live, loaded))).toEqual(liveCurves(loaded, live));
      }
    }
  });

  it("draws a key the history does not have yet from the stream alone", () => {
    const live = addLive(startLive({}), [point(5, 900, "fps"), point(6, 910, "fps")]);
    expect(liveCurves({}, live).fps).toMatchObject({ stored: 2, env_step: [5, 6], value: [900, 910] });
  });

  it("leaves the history alone before anything streamed", () => {
    const loaded = { reward: history(stored) };
    expect(liveCurves(loaded, NO_LIVE)).toEqual(loaded);
  });

  it("after a trim, skips live points a newer history already holds", () => {
    let live = addLive(startLive({ reward: 2 }), stored.slice(2, 3));
    const newer = { reward: history(stored.slice(0, 5)) }; // holds two more than arrived
    live = trimLive(live, newer);
    expect(live.points.reward).toEqual([]);
    live = addLive(live, stored.slice(3));
    expect(liveCurves(newer, live).reward.value).toEqual(stored.map((p) => p.value));
  });
});

describe("historyBehind", () => {
  it("asks for the history again when it predates the stream's start", () => {
    const loaded = { reward: history(stored.slice(0, 3)) };
    expect(historyBehind(loaded, startLive({ reward: 4 }))).toBe(true); // point 4 is in neither
    expect(historyBehind(loaded, startLive({ reward: 3 }))).toBe(false);
    expect(historyBehind(loaded, NO_LIVE)).toBe(false);
    expect(historyBehind({}, startLive({ reward: 4 }))).toBe(false); // not loaded yet
  });
});
