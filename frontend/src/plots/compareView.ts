// What the Compare page shows, read from and written to its URL (#/compare?group=1&key=reward&
// key=fps&band=iqm&by=method&seeds=1&log=1): a view is a link that can be shared.
import type { Axis, BandKind } from "../types";
import { BAND_KINDS } from "./bands";

export interface CompareView {
  run: number[];
  group: number[];
  /** One plot per metric, in a grid. */
  keys: string[];
  axis: Axis;
  smooth: number;
  band: BandKind;
  /** Config fields the selected runs are grouped by, whatever launch they came from. */
  by: string[];
  /** Thin per-run lines behind each centre. */
  seeds: boolean;
  logY: boolean;
  best: "max" | "min";
}

const AXES: readonly Axis[] = ["env_step", "relative_time", "wall_time"];
export const MAX_KEYS = 6;
const FIELD = /^[A-Za-z0-9_]{1,64}$/;

function ids(params: URLSearchParams, name: string): number[] {
  return params.getAll(name).map(Number).filter((n) => Number.isInteger(n) && n > 0);
}

export function parseCompareView(params: URLSearchParams): CompareView {
  const keys = [...new Set(params.getAll("key").filter(Boolean))].slice(0, MAX_KEYS);
  const axis = params.get("axis") as Axis;
  const band = params.get("band") as BandKind;
  return {
    run: ids(params, "run"),
    group: ids(params, "group"),
    keys: keys.length ? keys : ["reward"],
    axis: AXES.includes(axis) ? axis : "env_step",
    smooth: Math.min(0.99, Math.max(0, Number(params.get("smooth") ?? 0) || 0)),
    band: BAND_KINDS.includes(band) ? band : "ci95",
    by: [...new Set(params.getAll("by").filter((f) => FIELD.test(f)))],
    seeds: params.get("seeds") === "1",
    logY: params.get("log") === "1",
    best: params.get("best") === "min" ? "min" : "max",
  };
}

/** The URL parameters of a view; defaults are left out so that links stay short. */
export function compareParams(view: CompareView): Record<string, (string | number)[] | string | number> {
  const params: Record<string, (string | number)[] | string | number> = {
    run: view.run, group: view.group, key: view.keys, axis: view.axis, smooth: view.smooth,
  };
  if (view.band !== "ci95") params.band = view.band;
  if (view.by.length) params.by = view.by;
  if (view.seeds) params.seeds = 1;
  if (view.logY) params.log = 1;
  if (view.best !== "max") params.best = view.best;
  return params;
}
