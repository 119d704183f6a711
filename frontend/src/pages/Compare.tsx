import { useEffect, useMemo, useState } from "react";
import { fetchCompare, fetchGroup, fetchMetricKeys } from "../api";
import { GroupPicker, RunPicker } from "../components/ComparePickers";
import Downloads, { type ExportTable } from "../components/Downloads";
import ErrorBanner from "../components/ErrorBanner";
import Loading from "../components/Loading";
import Plot from "../components/Plot";
import { navigate, href, runHref } from "../components/route";
import { BAND_KINDS, BAND_LABELS, bandTraces, countRange, formatStat, formatValue, runCounts } from "../plots/bands";
import { colorAt } from "../plots/colors";
import { compareParams, MAX_KEYS, parseCompareView, type CompareView } from "../plots/compareView";
import { pointsShownText } from "../plots/downsample";
import { AXIS_LABELS } from "../plots/smooth";
import type { Axis, BandKind, Compare } from "../types";
import { useApi } from "../useApi";

/** Every point and episode of the compared runs, at full resolution. */
const COMPARE_TABLES: readonly ExportTable[] = ["metrics", "episodes"];
const KEY_SUGGESTIONS = ["reward", "success", "true_objective", "experience_level", "dungeon_level", "scout", "gold", "fps"];
/** Config fields offered for grouping, beside those in which the compared runs differ. */
const GROUP_FIELDS = ["method", "task", "label_source", "llm_model", "goal", "beta", "reward_free", "group_id"];

/** The selection lives in the URL (#/compare?group=1&group=2&key=reward), so a view is a link. */
export default function ComparePage({ params }: { params: URLSearchParams }) {
  const view = parseCompareView(params);
  const { run: runs, group: groups, keys: metricKeys, axis, smooth, band, by } = view;

  const update = (patch: Partial<CompareView>) => navigate(href("compare", compareParams({ ...view, ...patch })));
  const toggle = (list: number[], id: number) => (list.includes(id) ? list.filter((x) => x !== id) : [...list, id]);

  const firstGroup = useApi(runs.length || !groups.length ? null : `group-${groups[0]}`, (signal) => fetchGroup(groups[0] ?? 0, signal));
  const firstRun = runs[0] ?? firstGroup.data?.run_ids[0] ?? null;
  const keys = useApi(firstRun === null ? null : `keys-${firstRun}`, (signal) => fetchMetricKeys(firstRun ?? 0, signal));
  const selection = runs.length + groups.length;
  const query = { run: runs, group: groups, axis, smooth, band, by, best: view.best, grid: 200 };
  const compareKey = selection ? JSON.stringify({ ...query, metricKeys }) : null;
  // One comparison per metric: the plots of the grid.
  const result = useApi(compareKey, (signal) =>
    Promise.all(metricKeys.map((key) => fetchCompare({ ...query, key }, signal))),
  );

  const keyOptions = [...new Set([...KEY_SUGGESTIONS, ...(keys.data?.map((k) => k.key) ?? []), ...metricKeys])];
  const [smoothDraft, setSmoothDraft] = useState(smooth);
  useEffect(() => setSmoothDraft(smooth), [smooth]);
  const first = result.data?.[0];
  const groupFields = [...new Set([...GROUP_FIELDS, ...(first?.differing ?? []), ...by])];

  return (
    <section className="compare-page">
      <div className="compare-layout">
        <aside className="panel compare-picker">
          <h3>Seed groups</h3>
          <GroupPicker selected={groups} onToggle={(id) => update({ group: toggle(groups, id) })} />
          <h3>Runs</h3>
          <RunPicker selected={runs} onToggle={(id) => update({ run: toggle(runs, id) })} />
        </aside>
        <div className="panel compare-main">
          <div className="toolbar">
            <label>
              Metrics{" "}
              <select
                aria-label="Metrics" multiple size={3} value={metricKeys}
                onChange={(e) => {
                  const chosen = [...e.target.selectedOptions].map((o) => o.value).slice(0, MAX_KEYS);
                  if (chosen.length) update({ keys: chosen });
                }}
              >
                {keyOptions.map((k) => <option key={k}>{k}</option>)}
              </select>
            </label>
            <label>
              Axis{" "}
              <select aria-label="Axis" value={axis} onChange={(e) => update({ axis: e.target.value as Axis })}>
                {(Object.keys(AXIS_LABELS) as Axis[]).map((a) => <option key={a} value={a}>{AXIS_LABELS[a]}</option>)}
              </select>
            </label>
            <label>
              Band{" "}
              <select aria-label="Band" value={band} onChange={(e) => update({ band: e.target.value as BandKind })}>
                {BAND_KINDS.map((b) => <option key={b} value={b}>{BAND_LABELS[b]}</option>)}
              </select>
            </label>
            <label>
              Smoothing {smoothDraft.toFixed(2)}{" "}
              <input
                aria-label="Smoothing"
                type="range" min={0} max={0.95} step={0.05} value={smoothDraft}
                onChange={(e) => setSmoothDraft(Number(e.target.value))}
                onPointerUp={() => update({ smooth: smoothDraft })}
                onKeyUp={() => update({ smooth: smoothDraft })}
              />
            </label>
            <label>
              <input type="checkbox" checked={view.seeds} onChange={(e) => update({ seeds: e.target.checked })} /> Per-run lines
            </label>
            <label>
              <input type="checkbox" checked={view.logY} onChange={(e) => update({ logY: e.target.checked })} /> Log y
            </label>
            <label>
              Best{" "}
              <select aria-label="Best" value={view.best} onChange={(e) => update({ best: e.target.value === "min" ? "min" : "max" })}>
                <option value="max">max</option>
                <option value="min">min</option>
              </select>
            </label>
            <span className="spacer" />
            {selection > 0 && <Downloads tables={COMPARE_TABLES} params={{ run: runs, group: groups }} />}
            {result.data && (
              <span className="small muted" data-testid="compare-points">
                {pointsShownText(
                  result.data.reduce((n, c) => n + c.points_shown, 0),
                  result.data.reduce((n, c) => n + c.points_stored, 0),
                )}
              </span>
            )}
          </div>
          <div className="toolbar small" data-testid="group-by">
            <span>Group by:</span>
            {groupFields.map((field) => (
              <label key={field}>
                <input
                  type="checkbox" checked={by.includes(field)}
                  onChange={() => update({ by: by.includes(field) ? by.filter((f) => f !== field) : [...by, field] })}
                />{" "}
                {field}
              </label>
            ))}
            {by.length === 0 && <span className="muted">(each picked group and run is its own series)</span>}
          </div>
          {selection === 0 && <p className="muted">Pick seed groups or runs on the left: each becomes a centre curve with its band.</p>}
          <ErrorBanner message={result.error && `Could not compare — ${result.error}`} />
          {result.loading && <Loading what="comparison" />}
          {result.data && first && first.series.length === 0 && <p className="muted">No series: nothing selected reported these metrics.</p>}
          {result.data && first && first.series.length > 0 && <CompareResults comparisons={result.data} view={view} />}
        </div>
      </div>
    </section>
  );
}

function CompareResults({ comparisons, view }: { comparisons: Compare[]; view: CompareView }) {
  const traces = useMemo(
    () => comparisons.map((c) => c.series.flatMap((s, i) => bandTraces(s, colorAt(i), { band: view.band, axis: view.axis, perRun: view.seeds }))),
    [comparisons, view.band, view.axis, view.seeds],
  );
  const first = comparisons[0];
  const xTitle = AXIS_LABELS[view.axis];
  return (
    <>
      <div className={comparisons.length > 1 ? "plot-grid" : ""}>
        {comparisons.map((c, i) => (
          <div className="plot-cell" key={c.key} data-testid={`compare-cell-${c.key}`}>
            <div className="plot-title"><strong>{c.key}</strong></div>
            <Plot
              traces={traces[i]} xTitle={xTitle} yTitle={c.key} logY={view.logY}
              height={comparisons.length > 1 ? 300 : 440} testId={i === 0 ? "compare-plot" : `compare-plot-${c.key}`}
            />
          </div>
        ))}
      </div>
      <h3>Series</h3>
      <div style={{ overflowX: "auto" }}>
      <table className="table small" data-testid="compare-legend">
        <thead>
          <tr>
            <th>Series</th><th>Metric</th><th>Runs</th><th>n (most / at the end)</th>
            <th>Final</th><th>Best ({view.best})</th><th>Reached</th>
          </tr>
        </thead>
        <tbody>
          {comparisons.flatMap((c) => c.series.map((s, i) => {
            const { most, last } = countRange(s);
            const reached = Math.max(...s.runs.map((r) => r.x_last ?? -Infinity));
            return (
              <tr key={`${c.key}-${s.label}`}>
                <td><span className="swatch" style={{ background: colorAt(i) }} /> {s.label}</td>
                <td>{c.key}</td>
                <td>{runCounts(s)}</td>
                <td>{most} / {last}</td>
                <td data-testid="series-final">{formatStat(s.final)}</td>
                <td>{formatStat(s.best)}</td>
                <td>{Number.isFinite(reached) ? formatX(reached, view.axis) : "—"}</td>
              </tr>
            );
          }))}
        </tbody>
      </table>
      </div>
      <RunsTable comparison={first} axis={view.axis} />
      <p className="small muted">
        Each run is resampled on a grid of 200 points over the whole range the runs of its series cover (linear
        interpolation inside the run's own range, after smoothing); at each point the centre and the band —{" "}
        {BAND_LABELS[view.band]} — are taken over the runs that reach it, and the hover gives their number n. A band
        narrows or ends where runs end; × marks where a failed run stopped. Final and best: each run's last and{" "}
        {view.best === "max" ? "largest" : "smallest"} value of the curve as drawn, summarised over the runs the same way.
        {view.band === "iqm" && " IQM: the mean of the middle 50% of runs; its interval is a 95% percentile bootstrap (2,000 resamples of the runs, drawn within each task)."}
      </p>
    </>
  );
}

function formatX(x: number, axis: Axis): string {
  if (axis === "wall_time") return new Date(x * 1000).toISOString().replace("T", " ").slice(0, 19);
  return axis === "env_step" ? Math.round(x).toLocaleString("en-US") : `${formatValue(x)} s`;
}

/** Every compared run of the first metric: its status (a failed seed stands out), how far it got,
 * and its values of the config fields in which the compared runs differ. */
function RunsTable({ comparison, axis }: { comparison: Compare; axis: Axis }) {
  const fields = comparison.differing;
  return (
    <>
      <h3>Runs of {comparison.key}{fields.length > 0 && <span className="small muted"> · config fields that differ: {fields.join(", ")}</span>}</h3>
      <div style={{ overflowX: "auto" }}>
      <table className="table small" data-testid="compare-runs">
        <thead>
          <tr>
            <th>Series</th><th>Run</th><th>Seed</th><th>Status</th><th>Reached</th><th>Final</th><th>Best</th>
            {fields.map((f) => <th key={f}>{f}</th>)}
          </tr>
        </thead>
        <tbody>
          {comparison.series.flatMap((s, i) => s.runs.map((r) => (
            <tr key={`${s.label}-${r.run_id}`} className={r.status === "failed" ? "failed-row" : undefined}>
              <td><span className="swatch" style={{ background: colorAt(i) }} /> {s.label}</td>
              <td><a href={runHref(r.run_id)}>#{r.run_id} {r.name}</a></td>
              <td>{r.seed}</td>
              <td className={r.status === "failed" ? "error-text" : undefined}>{r.status}{r.stored === 0 ? " (no points)" : ""}</td>
              <td>{r.x_last === null ? "—" : formatX(r.x_last, axis)}</td>
              <td>{r.final === null ? "—" : formatValue(r.final)}</td>
              <td>{r.best === null ? "—" : formatValue(r.best)}</td>
              {fields.map((f) => <td key={f}>{r.config[f] === undefined || r.config[f] === null ? "—" : String(r.config[f])}</td>)}
            </tr>
          )))}
        </tbody>
      </table>
      </div>
    </>
  );
}
