import { useEffect, useMemo, useState, type ReactNode } from "react";
import { cancelRun, errorMessage, fetchDefaults, fetchRuns, fieldErrors, openRunsStream, patchRun } from "../api";
import { useAdminToken } from "../auth";
import ConfirmButton from "../components/ConfirmButton";
import ErrorBanner from "../components/ErrorBanner";
import Loading from "../components/Loading";
import StatusBadge from "../components/StatusBadge";
import { formatDuration, formatNumber, formatSteps, formatTime, runDuration } from "../components/format";
import { href, navigate, runHref, useRoute } from "../components/route";
import { FINAL_STATUSES, RUN_STATUSES, type Run, type RunSort, type RunStatus } from "../types";
import { useApi } from "../useApi";
import {
  COLUMNS, etaSeconds, mergeRuns, parseView, progress, viewParams, viewQuery, withTag, type RunsView,
} from "./runsList";

/** Ticks every second while some run is running, so durations count up. */
function useNow(active: boolean): number {
  const [now, setNow] = useState(() => Date.now());
  useEffect(() => {
    if (!active) return;
    const timer = setInterval(() => setNow(Date.now()), 1000);
    return () => clearInterval(timer);
  }, [active]);
  return now;
}

function cell(id: string, run: Run, now: number, onTag: (tag: string) => void): ReactNode {
  switch (id) {
    case "status":
      return <StatusBadge status={run.status} />;
    case "task":
      return run.task;
    case "method":
      return run.method;
    case "seed":
      return run.seed;
    case "tags":
      return [
        ...run.tags.map((t) => (
          <button key={t} type="button" className="tag" title={`Show runs tagged ${t}`} onClick={() => onTag(t)}>
            {t}
          </button>
        )),
        ...run.group_tags.map((t) => (
          <button key={`group:${t}`} type="button" className="tag group-tag" title={`The seed group's tag: show runs tagged ${t}`} onClick={() => onTag(t)}>
            {t}
          </button>
        )),
      ];
    case "note":
      return <span className="small note-cell" title={run.note}>{run.note}</span>;
    case "env_steps":
      return <span data-testid="env-steps" title={formatNumber(run.env_steps)}>{formatSteps(run.env_steps)}</span>;
    case "progress": {
      const share = progress(run);
      return share === null ? "—" : `${(share * 100).toFixed(share < 0.1 ? 1 : 0)}%`;
    }
    case "fps":
      return formatNumber(run.fps);
    case "eta":
      return formatDuration(etaSeconds(run));
    case "reward_last":
      return formatNumber(run.summary.reward?.last, 2);
    case "reward_best":
      return formatNumber(run.summary.reward?.best, 2);
    case "success_last":
      return run.summary.success ? `${(run.summary.success.last * 100).toFixed(0)}%` : "—";
    case "labels":
      return <span title={run.label_failures ? `${formatNumber(run.label_failures)} answers gave no label` : undefined}>{formatNumber(run.labels)}</span>;
    case "prompt":
      return run.prompt_version_id ?? "—";
    case "model":
      return <span className="small">{run.llm_model ?? "—"}</span>;
    case "started":
      return <span className="small">{formatTime(run.started_at)}</span>;
    case "duration":
      return formatDuration(runDuration(run, now));
    default:
      return null;
  }
}

const NUMERIC = new Set(["env_steps", "progress", "fps", "eta", "reward_last", "reward_best", "success_last", "labels", "duration"]);

export default function RunsPage() {
  const { params } = useRoute();
  const view = parseView(params);
  const setView = (patch: Partial<RunsView>) => navigate(href("runs", viewParams({ ...view, ...patch })));
  const [draft, setDraft] = useState(view.q);
  useEffect(() => setDraft(view.q), [view.q]);
  const [reload, setReload] = useState(0);
  const [runs, setRuns] = useState<Run[] | null>(null);
  const [nextCursor, setNextCursor] = useState<string | null>(null);
  const [loadingMore, setLoadingMore] = useState(false);
  const [selected, setSelected] = useState<Set<number>>(new Set());
  const [actionError, setActionError] = useState<string | null>(null);
  const [searchError, setSearchError] = useState<string | null>(null);
  const [loadError, setLoadError] = useState<string | null>(null);
  const [live, setLive] = useState(false);
  const token = useAdminToken();
  const defaults = useApi("defaults", fetchDefaults);

  // The keys stand for the objects: a new view or query with the same values must not refetch.
  const viewKey = JSON.stringify(view);
  // eslint-disable-next-line react-hooks/exhaustive-deps -- viewKey stands for view
  const query = useMemo(() => viewQuery(view), [viewKey]);
  const key = JSON.stringify(query);
  useEffect(() => {
    const controller = new AbortController();
    setRuns(null);
    setSearchError(null);
    setLoadError(null);
    fetchRuns(query, controller.signal).then(
      (page) => {
        setRuns(page.items);
        setNextCursor(page.next_cursor);
      },
      (err: unknown) => {
        if (controller.signal.aborted) return;
        const inQuery = fieldErrors(err).q;
        if (inQuery) setSearchError(inQuery);
        else setLoadError(`Could not load runs — ${errorMessage(err)}`);
        setRuns([]);
      },
    );
    return () => controller.abort();
    // eslint-disable-next-line react-hooks/exhaustive-deps -- key stands for query
  }, [key, reload]);

  useEffect(
    () =>
      openRunsStream(
        (changed) => {
          setLive(true);
          setRuns((current) => {
            if (current === null) return current;
            const merged = mergeRuns(current, changed, query);
            if (merged.stale) setReload((n) => n + 1);
            return merged.runs;
          });
        },
        () => setLive(false),
        () => setLive(true),
      ),
    // eslint-disable-next-line react-hooks/exhaustive-deps -- key stands for query
    [key],
  );

  const now = useNow(runs?.some((r) => r.status === "running") ?? false);
  const columns = COLUMNS.filter((c) => view.columns.includes(c.id));
  const filtered = Boolean(view.q || view.status || view.task || view.method);

  const onSort = (column: RunSort) => {
    if (column === view.sort) setView({ order: view.order === "desc" ? "asc" : "desc" });
    else setView({ sort: column, order: "desc" });
  };

  const loadMore = async () => {
    if (!nextCursor) return;
    setLoadingMore(true);
    try {
      const page = await fetchRuns({ ...query, cursor: nextCursor });
      setRuns((current) => {
        const known = new Set((current ?? []).map((r) => r.id));
        return [...(current ?? []), ...page.items.filter((r) => !known.has(r.id))];
      });
      setNextCursor(page.next_cursor);
    } catch (err) {
      setActionError(`Could not load more runs — ${errorMessage(err)}`);
    } finally {
      setLoadingMore(false);
    }
  };

  const act = async (what: string, run: Run, call: () => Promise<Run>) => {
    setActionError(null);
    try {
      const updated = await call();
      setRuns((current) => {
        if (!current) return current;
        const merged = mergeRuns(current, [updated], query);
        return merged.runs;
      });
    } catch (err) {
      setActionError(`Could not ${what} run ${run.id} — ${errorMessage(err)}`);
    }
  };

  const toggle = (id: number) => {
    const next = new Set(selected);
    if (next.has(id)) next.delete(id);
    else next.add(id);
    setSelected(next);
  };

  const toggleColumn = (id: string) =>
    setView({ columns: COLUMNS.filter((c) => (c.id === id) !== view.columns.includes(c.id)).map((c) => c.id) });

  return (
    <section className="runs-page">
      <div className="toolbar">
        <h2>Runs</h2>
        <form
          className="run-search"
          onSubmit={(e) => {
            e.preventDefault();
            setView({ q: draft.trim() });
          }}
        >
          <input
            aria-label="Search runs"
            type="search"
            size={40}
            placeholder="name, tag:paper, method:ranking, beta>0.1 …"
            value={draft}
            onChange={(e) => setDraft(e.target.value)}
          />
          <button type="submit">Search</button>
        </form>
        <label>
          Status{" "}
          <select aria-label="Filter by status" value={view.status} onChange={(e) => setView({ status: e.target.value as RunStatus | "" })}>
            <option value="">any</option>
            {RUN_STATUSES.map((s) => (
              <option key={s}>{s}</option>
            ))}
          </select>
        </label>
        <label>
          Task{" "}
          <select aria-label="Filter by task" value={view.task} onChange={(e) => setView({ task: e.target.value })}>
            <option value="">any</option>
            {defaults.data?.tasks.map((t) => <option key={t}>{t}</option>)}
          </select>
        </label>
        <label>
          Method{" "}
          <select aria-label="Filter by method" value={view.method} onChange={(e) => setView({ method: e.target.value })}>
            <option value="">any</option>
            {defaults.data?.methods.map((m) => <option key={m}>{m}</option>)}
          </select>
        </label>
        <label>
          <input
            type="checkbox"
            aria-label="Show archived runs"
            checked={view.archived !== "hide"}
            onChange={(e) => setView({ archived: e.target.checked ? "include" : "hide" })}
          />{" "}
          archived
        </label>
        <details className="column-picker">
          <summary>Columns</summary>
          <div className="column-picker-list" data-testid="column-picker">
            {COLUMNS.map((c) => (
              <label key={c.id}>
                <input type="checkbox" checked={view.columns.includes(c.id)} onChange={() => toggleColumn(c.id)} /> {c.label}
              </label>
            ))}
          </div>
        </details>
        <span className={live ? "small ok-text" : "small muted"} data-testid="live-state">
          {live ? "● live" : "○ not live"}
        </span>
        <span className="spacer" />
        <a
          className={selected.size ? "button" : "button disabled"}
          aria-disabled={selected.size === 0}
          href={selected.size ? href("compare", { run: [...selected] }) : undefined}
        >
          Compare selected ({selected.size})
        </a>
        <a className="button primary" href={href("launch")}>
          Launch…
        </a>
      </div>
      {searchError && (
        <p className="field-error" role="alert" data-testid="search-error">
          Search: {searchError}
        </p>
      )}
      <ErrorBanner message={loadError} />
      <ErrorBanner message={actionError} />
      {runs === null && <Loading what="runs" />}
      {runs && runs.length === 0 && !searchError && !loadError && (
        <p className="muted">
          No runs{filtered ? " match this search" : " yet"}. <a href={href("launch")}>Launch one.</a>
        </p>
      )}
      {runs && runs.length > 0 && (
        <div className="table-wrap">
          <table className="table" data-testid="runs-table">
            <thead>
              <tr>
                <th />
                <th aria-sort={view.sort === "created" || view.sort === "name" ? (view.order === "asc" ? "ascending" : "descending") : undefined}>
                  <SortButton label="Run" sort="created" view={view} onSort={onSort} />
                  <SortButton label="name" sort="name" view={view} onSort={onSort} />
                </th>
                {columns.map((c) => (
                  <th key={c.id} aria-sort={c.sort === view.sort ? (view.order === "asc" ? "ascending" : "descending") : undefined}>
                    {c.sort ? <SortButton label={c.label} sort={c.sort} view={view} onSort={onSort} /> : c.label}
                  </th>
                ))}
                <th />
              </tr>
            </thead>
            <tbody>
              {runs.map((run) => (
                <tr key={run.id} data-run-id={run.id} className={run.archived_at ? "archived" : undefined}>
                  <td>
                    <input type="checkbox" aria-label={`Select run ${run.id}`} checked={selected.has(run.id)} onChange={() => toggle(run.id)} />
                  </td>
                  <td>
                    <a href={runHref(run.id)}>
                      #{run.id} {run.name}
                    </a>
                    {run.group_id !== null && (
                      <a className="small muted group-link" href={href("compare", { group: run.group_id })} title="Compare this seed group">
                        group {run.group_id}
                      </a>
                    )}
                    {run.archived_at && <span className="small muted"> (archived)</span>}
                  </td>
                  {columns.map((c) => (
                    <td key={c.id} className={NUMERIC.has(c.id) ? "num" : undefined} data-col={c.id}>
                      {cell(c.id, run, now, (tag) => setView({ q: withTag(view.q, tag) }))}
                    </td>
                  ))}
                  <td className="row-actions">
                    {!FINAL_STATUSES.has(run.status) && (
                      <ConfirmButton
                        label="Cancel…"
                        question={`Stop run #${run.id}?`}
                        confirm={`Cancel run #${run.id}`}
                        className="danger small"
                        onConfirm={() => void act("cancel", run, () => cancelRun(run.id))}
                        title={token ? "Cancel this run (asks first)" : "Needs an admin token"}
                      />
                    )}
                    <button
                      type="button"
                      className="small"
                      onClick={() => void act(run.archived_at ? "unarchive" : "archive", run, () => patchRun(run.id, { archived: !run.archived_at }))}
                      title={run.archived_at ? "Show it in the table again" : "Hide it from the table (Show archived brings it back)"}
                    >
                      {run.archived_at ? "Unarchive" : "Archive"}
                    </button>
                  </td>
                </tr>
              ))}
            </tbody>
          </table>
        </div>
      )}
      {runs && (nextCursor || runs.length > 0) && (
        <p className="small muted" data-testid="runs-count">
          {runs.length} run{runs.length === 1 ? "" : "s"} shown{nextCursor ? ", more to load" : ""}.{" "}
          {nextCursor && (
            <button type="button" onClick={() => void loadMore()} disabled={loadingMore}>
              {loadingMore ? "Loading…" : "Load more"}
            </button>
          )}
        </p>
      )}
    </section>
  );
}

function SortButton({ label, sort, view, onSort }: { label: string; sort: RunSort; view: RunsView; onSort: (s: RunSort) => void }) {
  return (
    <button type="button" className="link-button" onClick={() => onSort(sort)}>
      {label}
      {sort === view.sort ? (view.order === "asc" ? " ▲" : " ▼") : ""}
    </button>
  );
}
