import { useEffect, useMemo, useState } from "react";
import { cancelRun, errorMessage, fetchDefaults, fetchRuns, openRunsStream } from "../api";
import { useAdminToken } from "../auth";
import ErrorBanner from "../components/ErrorBanner";
import Loading from "../components/Loading";
import StatusBadge from "../components/StatusBadge";
import { formatDuration, formatNumber, formatSteps, formatTime, runDuration } from "../components/format";
import { href, runHref } from "../components/route";
import { FINAL_STATUSES, RUN_STATUSES, type Run, type RunQuery, type RunSort, type RunStatus } from "../types";
import { useApi } from "../useApi";
import { mergeRuns } from "./runsList";

const COLUMNS: { label: string; sort?: RunSort }[] = [
  { label: "" }, { label: "Run", sort: "created" }, { label: "Status", sort: "status" },
  { label: "Task", sort: "task" }, { label: "Method", sort: "method" }, { label: "Seed" },
  { label: "Env steps", sort: "env_steps" }, { label: "FPS" }, { label: "Labels" },
  { label: "Started" }, { label: "Duration" }, { label: "" },
];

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

export default function RunsPage() {
  const [status, setStatus] = useState<RunStatus | "">("");
  const [task, setTask] = useState("");
  const [method, setMethod] = useState("");
  const [sort, setSort] = useState<RunSort>("created");
  const [order, setOrder] = useState<"asc" | "desc">("desc");
  const [reload, setReload] = useState(0);
  const [runs, setRuns] = useState<Run[] | null>(null);
  const [selected, setSelected] = useState<Set<number>>(new Set());
  const [actionError, setActionError] = useState<string | null>(null);
  const [live, setLive] = useState(false);
  const token = useAdminToken();
  const defaults = useApi("defaults", fetchDefaults);

  const query: RunQuery = useMemo(
    () => ({ status: status ? [status] : undefined, task: task || undefined, method: method || undefined, sort, order }),
    [status, task, method, sort, order],
  );
  const key = JSON.stringify(query);
  const fetched = useApi(`${key}#${reload}`, (signal) => fetchRuns(query, signal));
  useEffect(() => {
    if (fetched.data) setRuns(fetched.data);
  }, [fetched.data]);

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
    [key],
  );

  const now = useNow(runs?.some((r) => r.status === "running") ?? false);

  const onSort = (column: RunSort) => {
    if (column === sort) setOrder(order === "desc" ? "asc" : "desc");
    else {
      setSort(column);
      setOrder("desc");
    }
  };

  const onCancel = async (run: Run) => {
    setActionError(null);
    try {
      const updated = await cancelRun(run.id);
      setRuns((current) => current && current.map((r) => (r.id === updated.id ? updated : r)));
    } catch (err) {
      setActionError(`Could not cancel run ${run.id} — ${errorMessage(err)}`);
    }
  };

  const toggle = (id: number) => {
    const next = new Set(selected);
    if (next.has(id)) next.delete(id);
    else next.add(id);
    setSelected(next);
  };

  return (
    <section className="runs-page">
      <div className="toolbar">
        <h2>Runs</h2>
        <label>
          Status{" "}
          <select aria-label="Filter by status" value={status} onChange={(e) => setStatus(e.target.value as RunStatus | "")}>
            <option value="">any</option>
            {RUN_STATUSES.map((s) => (
              <option key={s}>{s}</option>
            ))}
          </select>
        </label>
        <label>
          Task{" "}
          <select aria-label="Filter by task" value={task} onChange={(e) => setTask(e.target.value)}>
            <option value="">any</option>
            {defaults.data?.tasks.map((t) => <option key={t}>{t}</option>)}
          </select>
        </label>
        <label>
          Method{" "}
          <select aria-label="Filter by method" value={method} onChange={(e) => setMethod(e.target.value)}>
            <option value="">any</option>
            {defaults.data?.methods.map((m) => <option key={m}>{m}</option>)}
          </select>
        </label>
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
      <ErrorBanner message={fetched.error && `Could not load runs — ${fetched.error}`} />
      <ErrorBanner message={actionError} />
      {fetched.loading && <Loading what="runs" />}
      {runs && runs.length === 0 && (
        <p className="muted">
          No runs{status || task || method ? " match these filters" : " yet"}. <a href={href("launch")}>Launch one.</a>
        </p>
      )}
      {runs && runs.length > 0 && (
        <div className="table-wrap">
          <table className="table" data-testid="runs-table">
            <thead>
              <tr>
                {COLUMNS.map((c, i) => (
                  <th key={i} aria-sort={c.sort === sort ? (order === "asc" ? "ascending" : "descending") : undefined}>
                    {c.sort ? (
                      <button type="button" className="link-button" onClick={() => onSort(c.sort as RunSort)}>
                        {c.label}
                        {c.sort === sort ? (order === "asc" ? " ▲" : " ▼") : ""}
                      </button>
                    ) : (
                      c.label
                    )}
                  </th>
                ))}
              </tr>
            </thead>
            <tbody>
              {runs.map((run) => (
                <tr key={run.id} data-run-id={run.id}>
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
                  </td>
                  <td>
                    <StatusBadge status={run.status} />
                  </td>
                  <td>{run.task}</td>
                  <td>{run.method}</td>
                  <td>{run.seed}</td>
                  <td className="num" data-testid="env-steps" title={formatNumber(run.env_steps)}>
                    {formatSteps(run.env_steps)}
                  </td>
                  <td className="num">{formatNumber(run.fps)}</td>
                  <td className="num">{formatNumber(run.labels)}</td>
                  <td className="small">{formatTime(run.started_at)}</td>
                  <td className="num">{formatDuration(runDuration(run, now))}</td>
                  <td>
                    {!FINAL_STATUSES.has(run.status) && (
                      <button
                        type="button"
                        className="danger small"
                        onClick={() => void onCancel(run)}
                        title={token ? "Cancel this run" : "Needs an admin token"}
                      >
                        Cancel
                      </button>
                    )}
                  </td>
                </tr>
              ))}
            </tbody>
          </table>
        </div>
      )}
    </section>
  );
}
