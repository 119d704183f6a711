import { useEffect, useMemo, useState } from "react";
import { fetchCompare, fetchGroup, fetchMetricKeys } from "../api";
import { GroupPicker, RunPicker } from "../components/ComparePickers";
import Downloads, { type ExportTable } from "../components/Downloads";
import ErrorBanner from "../components/ErrorBanner";
import Loading from "../components/Loading";
import Plot from "../components/Plot";
import { navigate, href } from "../components/route";
import { bandTraces } from "../plots/bands";
import { colorAt } from "../plots/colors";
import { pointsShownText } from "../plots/downsample";
import type { Axis } from "../types";
import { useApi } from "../useApi";

/** Every point and episode of the compared runs, at full resolution. */
const COMPARE_TABLES: readonly ExportTable[] = ["metrics", "episodes"];
const KEY_SUGGESTIONS = ["reward", "success", "true_objective", "experience_level", "dungeon_level", "scout", "gold", "fps"];

function ids(params: URLSearchParams, name: string): number[] {
  return params.getAll(name).map(Number).filter((n) => Number.isInteger(n) && n > 0);
}

/** The selection lives in the URL (#/compare?group=1&group=2&key=reward), so a view is a link. */
export default function ComparePage({ params }: { params: URLSearchParams }) {
  const runs = ids(params, "run");
  const groups = ids(params, "group");
  const key = params.get("key") || "reward";
  const axis: Axis = params.get("axis") === "wall_time" ? "wall_time" : "env_step";
  const smooth = Math.min(0.99, Math.max(0, Number(params.get("smooth") ?? 0) || 0));

  const update = (patch: { run?: number[]; group?: number[]; key?: string; axis?: Axis; smooth?: number }) => {
    const next = { run: runs, group: groups, key, axis, smooth, ...patch };
    navigate(href("compare", { run: next.run, group: next.group, key: next.key, axis: next.axis, smooth: next.smooth }));
  };
  const toggle = (list: number[], id: number) => (list.includes(id) ? list.filter((x) => x !== id) : [...list, id]);

  const firstGroup = useApi(runs.length || !groups.length ? null : `group-${groups[0]}`, (signal) => fetchGroup(groups[0] ?? 0, signal));
  const firstRun = runs[0] ?? firstGroup.data?.run_ids[0] ?? null;
  const keys = useApi(firstRun === null ? null : `keys-${firstRun}`, (signal) => fetchMetricKeys(firstRun ?? 0, signal));
  const selection = runs.length + groups.length;
  const compareKey = selection ? JSON.stringify({ runs, groups, key, axis, smooth }) : null;
  const result = useApi(compareKey, (signal) => fetchCompare({ key, runs, groups, axis, smooth, grid: 200 }, signal));

  const traces = useMemo(
    () => result.data?.series.flatMap((s, i) => bandTraces(s, colorAt(i))) ?? [],
    [result.data],
  );
  const keyOptions = [...new Set([...KEY_SUGGESTIONS, ...(keys.data?.map((k) => k.key) ?? []), key])];
  const [smoothDraft, setSmoothDraft] = useState(smooth);
  useEffect(() => setSmoothDraft(smooth), [smooth]);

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
              Metric{" "}
              <select aria-label="Metric" value={key} onChange={(e) => update({ key: e.target.value })}>
                {keyOptions.map((k) => <option key={k}>{k}</option>)}
              </select>
            </label>
            <label>
              Axis{" "}
              <select aria-label="Axis" value={axis} onChange={(e) => update({ axis: e.target.value as Axis })}>
                <option value="env_step">env steps</option>
                <option value="wall_time">wall time (s)</option>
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
            <span className="spacer" />
            {selection > 0 && <Downloads tables={COMPARE_TABLES} params={{ run: runs, group: groups }} />}
            {result.data && (
              <span className="small muted" data-testid="compare-points">
                {pointsShownText(result.data.points_shown, result.data.points_stored)}
              </span>
            )}
          </div>
          {selection === 0 && <p className="muted">Pick seed groups or runs on the left: each becomes a mean curve with its 95% confidence band.</p>}
          <ErrorBanner message={result.error && `Could not compare — ${result.error}`} />
          {result.loading && <Loading what="comparison" />}
          {result.data && result.data.series.length === 0 && <p className="muted">None of the selected runs reported “{key}”.</p>}
          {result.data && result.data.series.length > 0 && (
            <>
              <Plot traces={traces} xTitle={axis === "env_step" ? "env steps" : "wall time (s)"} yTitle={key} height={440} testId="compare-plot" />
              <table className="table small" data-testid="compare-legend">
                <thead>
                  <tr><th>Series</th><th>Runs</th><th>n</th></tr>
                </thead>
                <tbody>
                  {result.data.series.map((s, i) => (
                    <tr key={s.label}>
                      <td><span className="swatch" style={{ background: colorAt(i) }} /> {s.label}</td>
                      <td>{s.run_ids.join(", ")}</td>
                      <td>{s.n}</td>
                    </tr>
                  ))}
                </tbody>
              </table>
              <p className="small muted">Mean over the runs of each selection on a common grid of 200 points (linear interpolation, clipped to the range every run covers); the band is the 95% Student-t interval of the mean.</p>
            </>
          )}
        </div>
      </div>
    </section>
  );
}
