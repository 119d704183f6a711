// The run list's live merge: the runs stream sends the runs whose status or progress changed.
import type { Run, RunQuery } from "../types";

/** Whether a run belongs in a list fetched with `query` (the filters the server applied). */
export function matchesQuery(run: Run, query: RunQuery): boolean {
  if (query.status?.length && !query.status.includes(run.status)) return false;
  if (query.task && run.task !== query.task) return false;
  if (query.method && run.method !== query.method) return false;
  if (query.group_id && run.group_id !== query.group_id) return false;
  return true;
}

/**
 * The list with changed runs replaced in place; runs that no longer match the filters leave it.
 * Returns `stale: true` when a changed run is new to the list and matches: its position depends
 * on the server's sort, so the caller refetches instead of guessing.
 */
export function mergeRuns(list: readonly Run[], changed: readonly Run[], query: RunQuery): { runs: Run[]; stale: boolean } {
  const byId = new Map(changed.map((r) => [r.id, r]));
  const known = new Set(list.map((r) => r.id));
  const runs = list
    .map((r) => byId.get(r.id) ?? r)
    .filter((r) => !byId.has(r.id) || matchesQuery(r, query));
  const stale = changed.some((r) => !known.has(r.id) && matchesQuery(r, query));
  return { runs, stale };
}
