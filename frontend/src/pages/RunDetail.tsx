import { useEffect, useMemo, useRef, useState } from "react";
import type { Trace } from "plotly.js-dist-min";
import {
  cancelRun, errorMessage, fetchCaptions, fetchMetricKeys, fetchRun, fetchRunEvents, fetchRunLog,
  fetchRunMetrics, openRunStream, resumeRun,
} from "../api";
import Downloads, { type ExportTable } from "../components/Downloads";
import ConfirmButton from "../components/ConfirmButton";
import EpisodeViewer from "../components/EpisodeViewer";
import RunFilesPanel from "../components/RunFilesPanel";
import ErrorBanner from "../components/ErrorBanner";
import Loading from "../components/Loading";
import Plot from "../components/Plot";
import RunStudy from "../components/RunStudy";
import StatusBadge from "../components/StatusBadge";
import { formatDuration, formatNumber, formatTime, parseTime, runDuration } from "../components/format";
import { href } from "../components/route";
import { pointsShownText } from "../plots/downsample";
import { addLive, historyBehind, liveCurves, NO_LIVE, startLive, trimLive, type LiveCurves } from "../plots/liveMerge";
import { AXIS_LABELS } from "../plots/smooth";
import { panelKeys, panelTraces, resolvePanels, type ResolvedPanel } from "../plots/panels";
import { latestRewardModel, rewardModelStatus, STATUS_KEYS } from "../plots/rewardModel";
import { labelStall, STALL_KEYS } from "./labelStall";
import { FINAL_STATUSES, type Axis, type MetricSeries, type RunDetail, type RunEvent } from "../types";
import { useApi } from "../useApi";

const MAX_POINTS = 1000;
/** A run's downloads; ranking runs add their pair labels. */
const RUN_TABLES: readonly ExportTable[] = ["metrics", "episodes", "labels", "captions"];
const POLL_MS = 5000;
/** Keys one metrics request may ask for (backend/services/metrics.py MAX_KEYS). */
const KEYS_PER_REQUEST = 20;

/** The downsampled curves of `keys`, in requests of at most KEYS_PER_REQUEST keys; with their
 * buckets' wall times for the time axes. */
async function fetchSeries(runId: number, keys: readonly string[], signal: AbortSignal, wallTime: boolean): Promise<MetricSeries[]> {
  const chunks: string[][] = [];
  for (let i = 0; i < keys.length; i += KEYS_PER_REQUEST) chunks.push(keys.slice(i, i + KEYS_PER_REQUEST));
  const replies = await Promise.all(chunks.map((chunk) => fetchRunMetrics(runId, chunk, MAX_POINTS, signal, wallTime)));
  return replies.flatMap((r) => r.series);
}

/** Calls `fn` now and then every `ms` while `active`. */
function usePoll(active: boolean, ms: number, fn: () => void) {
  const saved = useRef(fn);
  saved.current = fn;
  useEffect(() => {
    saved.current();
    if (!active) return;
    const timer = setInterval(() => saved.current(), ms);
    return () => clearInterval(timer);
  }, [active, ms]);
}

export default function RunDetailPage({ runId }: { runId: number }) {
  const initial = useApi(`run-${runId}`, (signal) => fetchRun(runId, signal));
  const [run, setRun] = useState<RunDetail | null>(null);
  const [history, setHistory] = useState<Record<string, MetricSeries>>({});
  const [live, setLive] = useState<LiveCurves>(NO_LIVE);
  const series = useMemo(() => liveCurves(history, live), [history, live]);
  const [keys, setKeys] = useState<string[] | null>(null);
  const [curveError, setCurveError] = useState<string | null>(null);
  const [events, setEvents] = useState<RunEvent[]>([]);
  const [actionError, setActionError] = useState<string | null>(null);
  const [streamState, setStreamState] = useState<"connecting" | "live" | "ended" | "dropped">("connecting");
  const [refetch, setRefetch] = useState(0);
  const [view, setView] = useState<CurveView>({ axis: "env_step", smooth: 0, logY: false });
  const wallTime = view.axis !== "env_step";

  useEffect(() => {
    if (initial.data) setRun(initial.data);
  }, [initial.data]);

  // History first (keys, then their downsampled curves), then the stream from "now" on. Every
  // panel's curves are asked for, whatever the method (the panels pick theirs when drawn).
  useEffect(() => {
    const controller = new AbortController();
    (async () => {
      const available = await fetchMetricKeys(runId, controller.signal);
      const names = available.map((k) => k.key);
      const wanted = [
        ...panelKeys(resolvePanels(names).shown),
        ...[...STATUS_KEYS, ...STALL_KEYS].filter((k) => names.includes(k)),
      ];
      const loaded = wanted.length ? await fetchSeries(runId, wanted, controller.signal, wallTime) : [];
      if (controller.signal.aborted) return;
      setKeys(available.map((k) => k.key));
      // The live points stay apart from the history and are merged by count (plots/liveMerge.ts):
      // whatever streamed in while this loaded is drawn once.
      const next = Object.fromEntries(loaded.map((s) => [s.key, s]));
      setHistory(next);
      setLive((current) => trimLive(current, next));
      setCurveError(null);
    })().catch((err: unknown) => {
      if (!controller.signal.aborted) setCurveError(errorMessage(err));
    });
    return () => controller.abort();
  }, [runId, refetch, wallTime]);

  useEffect(() => {
    fetchRunEvents(runId).then(setEvents, (err: unknown) => setActionError(`Could not load events — ${errorMessage(err)}`));
  }, [runId]);

  const active = run !== null && !FINAL_STATUSES.has(run.status);
  useEffect(() => {
    if (!initial.data || FINAL_STATUSES.has(initial.data.status)) {
      if (initial.data) setStreamState("ended");
      return;
    }
    let close = () => undefined as void;
    close = openRunStream(runId, {
      open: () => setStreamState("live"),
      status: (r) => {
        setRun((prev) => (prev ? { ...prev, ...r } : prev));
        if (FINAL_STATUSES.has(r.status)) {
          setStreamState("ended");
          close(); // the server ended the stream; without this EventSource would reconnect
        }
      },
      position: ({ counts }) => setLive(startLive(counts)),
      metrics: (points) => {
        setLive((current) => addLive(current, points));
        setKeys((k) => (k ? [...new Set([...k, ...points.map((p) => p.key)])] : k));
      },
      events: (fresh) => setEvents((current) => mergeEvents(current, fresh)),
      error: () => setStreamState((s) => (s === "ended" ? s : "dropped")),
    });
    return () => close();
  }, [runId, initial.data]);

  // Live points pile up beyond the downsampled history: fetch a fresh summary now and then; and
  // again when the history predates the stream's start (the points between would be missing).
  useEffect(() => {
    if (Object.values(series).some((s) => s.shown > 2 * MAX_POINTS) || historyBehind(history, live)) {
      setRefetch((n) => n + 1);
    }
  }, [series, history, live]);

  /** Whether the action went through; a refusal stays on the page with its reason. */
  const act = async (what: string, call: (id: number) => Promise<Partial<RunDetail>>): Promise<boolean> => {
    if (!run) return false;
    setActionError(null);
    try {
      const updated = await call(run.id);
      setRun({ ...run, ...updated });
      return true;
    } catch (err) {
      setActionError(`Could not ${what} — ${errorMessage(err)}`);
      return false;
    }
  };

  if (initial.error) return <ErrorBanner message={`Could not load run ${runId} — ${initial.error}`} />;
  if (!run) return <Loading what={`run ${runId}`} />;

  return (
    <section className="run-detail">
      <RunHeader
        run={run}
        series={series}
        onCancel={() => void act("cancel", cancelRun)}
        onResume={() => void act("resume", resumeRun).then((resumed) => resumed && window.location.reload())}
        streamState={streamState}
      />
      <RunStudy run={run} onChange={(updated) => setRun({ ...run, ...updated })} />
      <ErrorBanner message={actionError} />
      <Curves keys={keys} series={series} method={run.method} error={curveError} view={view} onView={setView} />
      <LatencyPanel runId={run.id} active={active} />
      <EpisodeViewer runId={run.id} />
      <RunFilesPanel runId={run.id} />
      <div className="two-columns">
        <div className="panel">
          <h3>Events</h3>
          <EventList events={events} />
        </div>
        <div className="panel">
          <h3>Config</h3>
          <pre className="code small" data-testid="run-config">{JSON.stringify(run.config, null, 2)}</pre>
        </div>
      </div>
      <LogTailPanel runId={run.id} active={active} />
      {run.script && (
        <div className="panel">
          <h3>Slurm script</h3>
          <pre className="code small" data-testid="slurm-script">{run.script}</pre>
        </div>
      )}
    </section>
  );
}

function mergeEvents(current: RunEvent[], fresh: RunEvent[]): RunEvent[] {
  const seen = new Set(current.map((e) => e.id));
  return [...current, ...fresh.filter((e) => !seen.has(e.id))];
}

interface HeaderProps {
  run: RunDetail;
  onCancel: () => void;
  onResume: () => void;
  streamState: string;
  series: Record<string, MetricSeries>;
}

function RunHeader({ run, series, onCancel, onResume, streamState }: HeaderProps) {
  const [now, setNow] = useState(() => Date.now());
  const running = run.status === "running";
  useEffect(() => {
    if (!running) return;
    const timer = setInterval(() => setNow(Date.now()), 1000);
    return () => clearInterval(timer);
  }, [running]);
  const stall = labelStall(run, series, now);
  return (
    <div className="run-header panel">
      <div className="toolbar">
        <h2>
          Run #{run.id} {run.name}
        </h2>
        <StatusBadge status={run.status} />
        <span className="small muted" data-testid="stream-state">
          {streamState === "live" ? "● live" : streamState === "ended" ? "final" : streamState === "dropped" ? "○ reconnecting…" : "connecting…"}
        </span>
        <span className="spacer" />
        <Downloads tables={run.method === "ranking" ? [...RUN_TABLES, "pairs"] : RUN_TABLES} params={{ run: run.id }} />
        {run.group_id !== null && (
          <a className="button" href={href("compare", { group: run.group_id })}>
            Compare seed group {run.group_id}
          </a>
        )}
        {!FINAL_STATUSES.has(run.status) && (
          <ConfirmButton label="Cancel run…" question="Stop its training? It can resume from its last checkpoint." confirm={`Cancel run #${run.id}`} onConfirm={onCancel} />
        )}
        {(run.status === "failed" || run.status === "cancelled") && (
          <button type="button" onClick={onResume} title="Queue it again; it continues from its checkpoint">
            Resume
          </button>
        )}
      </div>
      <dl className="facts">
        <div><dt>Task</dt><dd>{run.task}</dd></div>
        <div><dt>Method</dt><dd>{run.method}</dd></div>
        <div><dt>Seed</dt><dd>{run.seed}</dd></div>
        <div><dt>Env steps</dt><dd data-testid="detail-env-steps">{formatNumber(run.env_steps)}</dd></div>
        <div><dt>FPS</dt><dd>{formatNumber(run.fps)}</dd></div>
        <div><dt>Labels</dt><dd data-testid="detail-labels">{formatNumber(run.labels)}{run.label_failures > 0 && <span className="muted"> (+{formatNumber(run.label_failures)} unparsed)</span>}</dd></div>
        <div><dt>Prompt</dt><dd>{run.prompt_version_id !== null ? <a href={href("prompts")} title="The prompt version this run pinned">version {run.prompt_version_id}</a> : "—"}</dd></div>
        <div><dt>β / ext coeff</dt><dd>{configText(run.config.beta)} / {configText(run.config.ext_coeff)}</dd></div>
        <div><dt>LLM mode</dt><dd>{configText(run.config.llm_mode)}{run.config.llm_max_tokens ? `, ≤ ${String(run.config.llm_max_tokens)} tokens` : ""}</dd></div>
        <div><dt>Started</dt><dd>{formatTime(run.started_at)}</dd></div>
        <div><dt>Duration</dt><dd>{formatDuration(runDuration(run, now))}</dd></div>
        <div><dt>Scheduler</dt><dd>{run.scheduler}{run.scheduler_id ? ` (${run.scheduler_id})` : ""}</dd></div>
        <div className="fact-wide"><dt>LLM</dt><dd>{run.llm_model ?? "—"} @ {run.llm_url ?? "—"}</dd></div>
        {run.exit_reason && (
          <div className="fact-wide">
            <dt>Exit</dt>
            <dd data-testid="exit-reason">{run.exit_reason}{run.exit_code !== null && !run.exit_reason.includes("exit code") ? ` (code ${run.exit_code})` : ""}</dd>
          </div>
        )}
      </dl>
      {stall && <p className="stall-notice" role="status" data-testid="label-stall">{stall}</p>}
    </div>
  );
}

/** How the run page draws its curves: every panel alike. */
interface CurveView {
  axis: Axis;
  smooth: number;
  logY: boolean;
}

interface CurvesProps {
  keys: string[] | null;
  series: Record<string, MetricSeries>;
  method: string;
  error: string | null;
  view: CurveView;
  onView: (view: CurveView) => void;
}

function Curves({ keys, series, method, error, view, onView }: CurvesProps) {
  const { shown, missing } = useMemo(() => resolvePanels(keys ?? Object.keys(series), method), [keys, series, method]);
  const status = useMemo(() => rewardModelStatus(method, latestRewardModel(series)), [method, series]);
  if (error) return <ErrorBanner message={`Could not load curves — ${error}`} />;
  if (keys === null) return <Loading what="curves" />;
  let color = 0;
  return (
    <div className="panel">
      <div className="toolbar">
        <h3>Curves</h3>
        <span className="spacer" />
        <label>
          X axis{" "}
          <select aria-label="X axis" value={view.axis} onChange={(e) => onView({ ...view, axis: e.target.value as Axis })}>
            {(Object.keys(AXIS_LABELS) as Axis[]).map((a) => <option key={a} value={a}>{AXIS_LABELS[a]}</option>)}
          </select>
        </label>
        <label>
          Smoothing {view.smooth.toFixed(2)}{" "}
          <input
            aria-label="Smoothing" type="range" min={0} max={0.95} step={0.05} value={view.smooth}
            onChange={(e) => onView({ ...view, smooth: Number(e.target.value) })}
          />
        </label>
        <label>
          <input type="checkbox" checked={view.logY} onChange={(e) => onView({ ...view, logY: e.target.checked })} /> Log y
        </label>
      </div>
      {status && (
        <p className={`small ${status.tone === "ok" ? "ok-text" : status.tone === "bad" ? "error-text" : "muted"}`} data-testid="rm-status">
          {status.text}
        </p>
      )}
      {shown.length === 0 && <p className="muted">No metrics reported yet — the curves appear as the trainer reports.</p>}
      <div className="plot-grid">
        {shown.map((panel) => {
          const first = color;
          color += panel.curves.length;
          return <PanelCell key={panel.id} panel={panel} series={series} firstColor={first} view={view} />;
        })}
      </div>
      {missing.length > 0 && <p className="small muted">Not reported by this run: {missing.join(", ")}.</p>}
    </div>
  );
}

interface PanelCellProps {
  panel: ResolvedPanel;
  series: Record<string, MetricSeries>;
  firstColor: number;
  view: CurveView;
}

function PanelCell({ panel, series, firstColor, view }: PanelCellProps) {
  const s = series[panel.key];
  const traces = usePanelTraces(panel, series, firstColor, view);
  return (
    <div className="plot-cell" data-testid={`panel-${panel.id}`}>
      <div className="plot-title">
        <strong>{panel.title}</strong> <code className="small muted">{panel.curves.map((c) => c.key).join(", ")}</code>
        {s && <span className="small muted points-shown">{pointsShownText(s.shown, s.stored)}</span>}
      </div>
      {s ? (
        <Plot traces={traces} xTitle={AXIS_LABELS[view.axis]} yRange={panel.yRange} logY={view.logY} height={200} testId={`plot-${panel.id}`} />
      ) : (
        <Loading what={panel.key} />
      )}
    </div>
  );
}

/** The panel's traces, rebuilt only when one of its curves' series (or what it draws) changed:
 * a live point of one key redraws the panels of that key, not every panel. */
function usePanelTraces(panel: ResolvedPanel, series: Record<string, MetricSeries>, firstColor: number, view: CurveView): Trace[] {
  const cache = useRef<{ shape: string; drawn: (MetricSeries | undefined)[]; traces: Trace[] } | null>(null);
  const shape = JSON.stringify([firstColor, panel.curves, panel.lines, view.axis, view.smooth]);
  const drawn = panel.curves.map((c) => series[c.key]);
  const last = cache.current;
  if (last && last.shape === shape && last.drawn.every((s, i) => s === drawn[i])) return last.traces;
  const traces = panelTraces(panel, series, firstColor, { axis: view.axis, smooth: view.smooth });
  cache.current = { shape, drawn, traces };
  return traces;
}

/** No metric key carries the LLM's latency: it comes from the run's stored labels (latency_ms). */
function LatencyPanel({ runId, active }: { runId: number; active: boolean }) {
  const [traces, setTraces] = useState<Trace[] | null>(null);
  const [count, setCount] = useState(0);
  const [error, setError] = useState<string | null>(null);
  usePoll(active, 3 * POLL_MS, () => {
    fetchCaptions({ run_id: runId, limit: 500 }).then(
      (page) => {
        const labels = page.items
          .flatMap((c) => c.labels)
          .filter((l) => l.run_id === runId && l.latency_ms !== null)
          .sort((a, b) => parseTime(a.created_at) - parseTime(b.created_at));
        setCount(labels.length);
        setTraces([{
          x: labels.map((l) => new Date(parseTime(l.created_at)).toISOString()),
          y: labels.map((l) => l.latency_ms), type: "scatter", mode: "markers", name: "latency",
        }]);
        setError(null);
      },
      (err: unknown) => setError(errorMessage(err)),
    );
  });
  return (
    <div className="panel" data-testid="panel-latency">
      <div className="plot-title">
        <strong>LLM latency (ms)</strong>
        <span className="small muted">from the run's stored labels (latency_ms) — {count} labels of its 500 most seen captions</span>
      </div>
      <ErrorBanner message={error && `Could not load labels — ${error}`} />
      {traces === null && !error && <Loading what="labels" />}
      {traces && count === 0 && <p className="small muted">No labels with a latency yet.</p>}
      {traces && count > 0 && <Plot traces={traces} xTitle="time" height={180} />}
    </div>
  );
}

function EventList({ events }: { events: RunEvent[] }) {
  if (events.length === 0) return <p className="small muted">No events.</p>;
  return (
    <ul className="events" data-testid="events">
      {events.map((e) => (
        <li key={e.id}>
          <span className="small muted">{formatTime(e.created_at)}</span> <strong>{e.kind}</strong> {e.message}
        </li>
      ))}
    </ul>
  );
}

function LogTailPanel({ runId, active }: { runId: number; active: boolean }) {
  const [lines, setLines] = useState<string[] | null>(null);
  const [truncated, setTruncated] = useState(false);
  const [error, setError] = useState<string | null>(null);
  usePoll(active, POLL_MS, () => {
    fetchRunLog(runId, 200).then(
      (tail) => {
        setLines(tail.lines);
        setTruncated(tail.truncated);
        setError(null);
      },
      (err: unknown) => setError(errorMessage(err)),
    );
  });
  return (
    <div className="panel">
      <h3>Log tail {truncated && <span className="small muted">(last 200 lines)</span>}</h3>
      <ErrorBanner message={error && `Could not load the log — ${error}`} />
      {lines === null && !error && <Loading what="log" />}
      {lines && lines.length === 0 && <p className="small muted">No log yet.</p>}
      {lines && lines.length > 0 && <pre className="code small log" data-testid="log-tail">{lines.join("\n")}</pre>}
    </div>
  );
}

/** A config value as the facts list shows it: what the run trains with, "—" where it has none. */
function configText(value: unknown): string {
  return value === undefined || value === null ? "—" : String(value);
}
