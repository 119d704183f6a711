// The runs table's view (search, filters, sort, columns; kept in the URL so a view is a link),
// its columns' derived values, and the live merge of the runs stream into a loaded page.
import type { ArchivedFilter, Run, RunQuery, RunSort, RunStatus } from "../types";
import { RUN_STATUSES } from "../types";

export interface ColumnDef {
  id: string;
  label: string;
  sort?: RunSort;
  /** Shown unless the view names its columns. */
  initial: boolean;
}

export const COLUMNS: readonly ColumnDef[] = [
  { id: "status", label: "Status", sort: "status", initial: true },
  { id: "task", label: "Task", sort: "task", initial: true },
  { id: "method", label: "Method", sort: "method", initial: true },
  { id: "seed", label: "Seed", initial: true },
  { id: "tags", label: "Tags", initial: true },
  { id: "note", label: "Note", initial: false },
  { id: "env_steps", label: "Env steps", sort: "env_steps", initial: true },
  { id: "progress", label: "% of target", sort: "progress", initial: true },
  { id: "fps", label: "FPS", sort: "fps", initial: true },
  { id: "eta", label: "ETA", sort: "eta", initial: true },
  { id: "reward_last", label: "Reward (last)", sort: "reward_last", initial: true },
  { id: "reward_best", label: "Reward (best)", sort: "reward_best", initial: false },
  { id: "success_last", label: "Success rate", sort: "success_last", initial: false },
  { id: "labels", label: "Labels", initial: true },
  { id: "prompt", label: "Prompt version", initial: false },
  { id: "model", label: "LLM model", initial: false },
  { id: "started", label: "Started", initial: true },
  { id: "duration", label: "Duration", initial: true },
];
const COLUMN_IDS = new Set(COLUMNS.map((c) => c.id));
const SORTS = new Set<string>(["created", "name", ...COLUMNS.flatMap((c) => (c.sort ? [c.sort] : []))]);
export const PAGE_SIZE = 100;

export interface RunsView {
  q: string;
  status: RunStatus | "";
  task: string;
  method: string;
  archived: ArchivedFilter;
  sort: RunSort;
  order: "asc" | "desc";
  columns: string[];
}

/** The view a URL's query describes; anything unknown falls back to the default. */
export function parseView(params: URLSearchParams): RunsView {
  const status = params.get("status") ?? "";
  const archived = params.get("archived");
  const sort = params.get("sort") ?? "created";
  const cols = params.get("cols");
  return {
    q: params.get("q") ?? "",
    status: (RUN_STATUSES as readonly string[]).includes(status) ? (status as RunStatus) : "",
    task: params.get("task") ?? "",
    method: params.get("method") ?? "",
    archived: archived === "include" || archived === "only" ? archived : "hide",
    sort: SORTS.has(sort) ? (sort as RunSort) : "created",
    order: params.get("order") === "asc" ? "asc" : "desc",
    columns: cols === null ? COLUMNS.filter((c) => c.initial).map((c) => c.id) : cols.split(",").filter((c) => COLUMN_IDS.has(c)),
  };
}

/** The URL query of a view: defaults left out, so the plain page stays `#/runs`. */
export function viewParams(view: RunsView): Record<string, string> {
  const out: Record<string, string> = {};
  if (view.q) out.q = view.q;
  if (view.status) out.status = view.status;
  if (view.task) out.task = view.task;
  if (view.method) out.method = view.method;
  if (view.archived !== "hide") out.archived = view.archived;
  if (view.sort !== "created") out.sort = view.sort;
  if (view.order !== "desc") out.order = view.order;
  const initial = COLUMNS.filter((c) => c.initial).map((c) => c.id);
  if (view.columns.join(",") !== initial.join(",")) out.cols = view.columns.join(",");
  return out;
}

export function viewQuery(view: RunsView): RunQuery {
  return {
    q: view.q || undefined,
    status: view.status ? [view.status] : undefined,
    task: view.task || undefined,
    method: view.method || undefined,
    archived: view.archived === "hide" ? undefined : view.archived,
    sort: view.sort,
    order: view.order,
    limit: PAGE_SIZE,
  };
}

/** A search with `tag:<tag>` added (once), for clicking a tag in the table. */
export function withTag(q: string, tag: string): string {
  const term = `tag:${tag}`;
  return q.split(/\s+/).includes(term) ? q : `${q} ${term}`.trim();
}

/** The share of the run's target steps (config.steps) it has trained, 0..1; null without one. */
export function progress(run: Run): number | null {
  const steps = run.config.steps;
  return typeof steps === "number" && steps > 0 ? Math.min(1, run.env_steps / steps) : null;
}

/** Seconds until a running run reaches its target steps at its current FPS. */
export function etaSeconds(run: Run): number | null {
  const steps = run.config.steps;
  if (run.status !== "running" || typeof steps !== "number" || !run.fps || run.fps <= 0) return null;
  return Math.max(0, steps - run.env_steps) / run.fps;
}

/** Whether a run belongs in a list fetched with `query`; null when only the server can tell (a search). */
export function matchesQuery(run: Run, query: RunQuery): boolean | null {
  if (query.status?.length && !query.status.includes(run.status)) return false;
  if (query.task && run.task !== query.task) return false;
  if (query.method && run.method !== query.method) return false;
  if (query.group_id && run.group_id !== query.group_id) return false;
  if (query.tag?.some((t) => !run.tags.includes(t) && !run.group_tags.includes(t))) return false;
  const archived = query.archived ?? "hide";
  if (archived === "hide" && run.archived_at !== null) return false;
  if (archived === "only" && run.archived_at === null) return false;
  return query.q ? null : true;
}

/**
 * The list with changed runs replaced in place; runs that no longer match the filters leave it.
 * Returns `stale: true` when a changed run is new to the list and matches: its position depends
 * on the server's sort, so the caller refetches instead of guessing. Under a search the server
 * alone knows what matches: known runs update in place, and new ones wait for a refresh.
 */
export function mergeRuns(list: readonly Run[], changed: readonly Run[], query: RunQuery): { runs: Run[]; stale: boolean } {
  const byId = new Map(changed.map((r) => [r.id, r]));
  const known = new Set(list.map((r) => r.id));
  const runs = list
    .map((r) => byId.get(r.id) ?? r)
    .filter((r) => !byId.has(r.id) || matchesQuery(r, query) !== false);
  const stale = changed.some((r) => !known.has(r.id) && matchesQuery(r, query) === true);
  return { runs, stale };
}
