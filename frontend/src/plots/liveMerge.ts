// Live curve points merged exactly with the history, however the two requests interleave.
//
// A run stream's first message (`position`) says how many points of each key the database held
// where the stream starts; after it every point comes once, in the order stored (EventSource
// sends the last message's id back on reconnect and the stream resumes right after it,
// backend/api/stream.py). A history loaded at any moment holds `stored` points of its key, so the
// first `stored - position` live points of that key are in it already and the rest come after.
// Nothing is compared by step or value: two episodes ending at one env step stay two points.
import type { MetricPoint, MetricSeries } from "../types";
import { appendLivePoints, emptySeries } from "./downsample";

export interface LiveCurves {
  /** Points per key stored where the stream started; null before its `position` message. */
  start: Record<string, number> | null;
  /** The live points since then, per key, in the order stored (less those trimmed away). */
  points: Record<string, MetricPoint[]>;
}

export const NO_LIVE: LiveCurves = { start: null, points: {} };

/** A fresh stream: what it says was stored, nothing received yet. */
export function startLive(counts: Record<string, number>): LiveCurves {
  return { start: { ...counts }, points: {} };
}

export function addLive(live: LiveCurves, points: readonly MetricPoint[]): LiveCurves {
  const byKey: Record<string, MetricPoint[]> = {};
  for (const p of points) (byKey[p.key] ??= []).push(p);
  const next = { ...live.points };
  for (const [key, fresh] of Object.entries(byKey)) next[key] = [...(next[key] ?? []), ...fresh];
  return { ...live, points: next };
}

/** How many of `key`'s live points the history holds already. */
function held(history: MetricSeries | undefined, live: LiveCurves, key: string): number {
  return history ? Math.max(0, history.stored - (live.start?.[key] ?? 0)) : 0;
}

/** Each history series with the live points it does not hold; a key only the stream has yet is
 * drawn from its live points alone. */
export function liveCurves(history: Record<string, MetricSeries>, live: LiveCurves): Record<string, MetricSeries> {
  const out = { ...history };
  for (const [key, points] of Object.entries(live.points)) {
    const rest = points.slice(held(history[key], live, key));
    if (rest.length || !out[key]) out[key] = appendLivePoints(out[key] ?? emptySeries(key), rest);
  }
  return out;
}

/** `live` less the points a fresh history holds (they are drawn from it now): the buffer stays
 * as long as what arrived since the last history load. */
export function trimLive(live: LiveCurves, history: Record<string, MetricSeries>): LiveCurves {
  if (live.start === null) return live;
  const start = { ...live.start };
  const points = { ...live.points };
  for (const [key, series] of Object.entries(history)) {
    const drop = Math.min(held(series, live, key), points[key]?.length ?? 0);
    if (!drop) continue;
    points[key] = (points[key] ?? []).slice(drop);
    start[key] = (start[key] ?? 0) + drop;
  }
  return { start, points };
}

/** Whether some history was loaded before the stream started (it holds fewer points than the
 * stream said were stored): the points between the two are in neither, so load it again. */
export function historyBehind(history: Record<string, MetricSeries>, live: LiveCurves): boolean {
  if (live.start === null) return false;
  return Object.entries(live.start).some(([key, count]) => history[key] !== undefined && history[key].stored < count);
}
