// The run page's episode viewer: pick a recorded episode (latest, best, worst, by death cause),
// play it back frame by frame or at speed, with each step's captions, N(c), r_int and total
// reward beside the terminal and a strip chart of the rewards under it. Each caption links to
// its row in the caption browser. Traces are the run's own data: reading them needs a token.
import { useEffect, useMemo, useState } from "react";
import { errorMessage, fetchEpisode, fetchEpisodeFrames, fetchEpisodes } from "../api";
import { useAdminToken } from "../auth";
import type { EpisodeFrame, EpisodeSteps, EpisodeSummary } from "../types";
import { episodeLabel, pickEpisode, screenRuns, type EpisodePick } from "./episodes";
import ErrorBanner from "./ErrorBanner";
import Plot from "./Plot";
import { href } from "./route";
import "./EpisodeViewer.css";

const CHUNK = 100; // frames per request
const SPEEDS = [1, 4, 10, 30] as const; // frames per second

function useEpisodeList(runId: number, token: string | null) {
  const [episodes, setEpisodes] = useState<EpisodeSummary[] | null>(null);
  const [error, setError] = useState<string | null>(null);
  const [reload, setReload] = useState(0);
  useEffect(() => {
    if (!token) return;
    const controller = new AbortController();
    fetchEpisodes(runId, controller.signal).then(
      (list) => setEpisodes(list.episodes),
      (err: unknown) => !controller.signal.aborted && setError(`Could not list the episodes — ${errorMessage(err)}`),
    );
    return () => controller.abort();
  }, [runId, token, reload]);
  return { episodes, error, refresh: () => setReload((n) => n + 1) };
}

/** Frames of one episode, fetched a chunk at a time around the frame shown. */
function useFrames(runId: number, episode: string | null, frame: number) {
  const [chunks, setChunks] = useState<Map<number, EpisodeFrame[]>>(new Map());
  const [error, setError] = useState<string | null>(null);
  useEffect(() => setChunks(new Map()), [episode]);
  const chunk = Math.floor(frame / CHUNK);
  const have = chunks.has(chunk);
  useEffect(() => {
    if (episode === null || have) return;
    const controller = new AbortController();
    fetchEpisodeFrames(runId, episode, chunk * CHUNK, CHUNK, controller.signal).then(
      (page) => setChunks((current) => new Map(current).set(chunk, page.frames)),
      (err: unknown) => !controller.signal.aborted && setError(`Could not load frames — ${errorMessage(err)}`),
    );
    return () => controller.abort();
  }, [runId, episode, chunk, have]);
  return { screen: chunks.get(chunk)?.[frame - chunk * CHUNK] ?? null, error };
}

function Screen({ frame }: { frame: EpisodeFrame | null }) {
  if (!frame) return <pre className="tty" data-testid="episode-screen">loading…</pre>;
  return (
    <pre className="tty" data-testid="episode-screen">
      {frame.rows.map((row, r) => (
        <div key={r}>
          {screenRuns(row, frame.colors[r] ?? []).map((run, i) => (
            <span key={i} className={`tty-c${run.color}`}>{run.text}</span>
          ))}
        </div>
      ))}
    </pre>
  );
}

function formatReward(value: number | null | undefined): string {
  return value === null || value === undefined ? "—" : value.toFixed(4);
}

function StepPanel({ steps, frame, runId }: { steps: EpisodeSteps; frame: number; runId: number }) {
  const captions = steps.captions[frame] ?? [];
  return (
    <div className="episode-step small" data-testid="episode-step">
      <p>
        <strong>Frame {frame}</strong> of {steps.frames - 1}
        {frame > 0 && <> · action <code>{steps.actions[frame]}</code></>}
      </p>
      <ul className="episode-captions">
        {captions.filter(Boolean).map((caption, i) => (
          <li key={i}>
            <a href={href("captions", { q: caption, run_id: runId })}>{caption}</a>
          </li>
        ))}
        {!captions.some(Boolean) && <li className="muted">(no message)</li>}
      </ul>
      {frame > 0 && (
        <table className="table small">
          <tbody>
            <tr><th>N(c)</th><td className="num">{steps.counts[frame] ?? "—"}</td></tr>
            <tr><th>r_env</th><td className="num">{formatReward(steps.r_env[frame])}</td></tr>
            <tr><th>r_int</th><td className="num" data-testid="episode-r-int">{formatReward(steps.r_int[frame])}</td></tr>
            <tr><th>total</th><td className="num">{formatReward(steps.total[frame])}</td></tr>
          </tbody>
        </table>
      )}
    </div>
  );
}

export default function EpisodeViewer({ runId }: { runId: number }) {
  const token = useAdminToken();
  const list = useEpisodeList(runId, token);
  const [chosen, setChosen] = useState<string | null>(null);
  const [cause, setCause] = useState("");
  const [steps, setSteps] = useState<EpisodeSteps | null>(null);
  const [frame, setFrame] = useState(0);
  const [speed, setSpeed] = useState<number | null>(null); // null: paused
  const [error, setError] = useState<string | null>(null);

  const episodes = useMemo(
    () => (list.episodes ?? []).filter((e) => !cause || e.death_cause === cause),
    [list.episodes, cause],
  );
  const causes = [...new Set((list.episodes ?? []).map((e) => e.death_cause).filter((c): c is string => !!c))];
  const current = chosen ?? episodes[0]?.id ?? null;

  useEffect(() => {
    if (current === null) return;
    const controller = new AbortController();
    setSteps(null);
    setFrame(0);
    setSpeed(null);
    fetchEpisode(runId, current, controller.signal).then(setSteps, (err: unknown) => {
      if (!controller.signal.aborted) setError(`Could not load episode ${current} — ${errorMessage(err)}`);
    });
    return () => controller.abort();
  }, [runId, current]);

  const last = steps ? steps.frames - 1 : 0;
  useEffect(() => {
    if (speed === null) return;
    const timer = window.setInterval(() => setFrame((f) => (f >= last ? f : f + 1)), 1000 / speed);
    return () => window.clearInterval(timer);
  }, [speed, last]);
  useEffect(() => {
    if (frame >= last) setSpeed(null);
  }, [frame, last]);

  const frames = useFrames(runId, steps ? current : null, frame);
  const chart = useMemo(() => {
    if (!steps) return [];
    const x = steps.r_env.map((_, i) => i);
    return [
      { x, y: steps.r_env, name: "r_env", mode: "lines" as const },
      { x, y: steps.r_int, name: "r_int", mode: "lines" as const },
      { x, y: steps.total, name: "total", mode: "lines" as const },
    ];
  }, [steps]);

  const pick = (how: EpisodePick) => setChosen(pickEpisode(episodes, how)?.id ?? null);

  return (
    <div className="panel episode-viewer" data-testid="episode-viewer">
      <h3>Episodes</h3>
      {!token && <p className="small muted">Enter the admin token in the header to watch the run's recorded episodes.</p>}
      <ErrorBanner message={list.error ?? error ?? frames.error} />
      {list.episodes && list.episodes.length === 0 && (
        <p className="small muted">No episode recorded yet: the trainer writes one when a traced episode ends.</p>
      )}
      {list.episodes && list.episodes.length > 0 && (
        <div className="episode-pickers small">
          <label>
            Episode{" "}
            <select aria-label="Episode" value={current ?? ""} onChange={(e) => setChosen(e.target.value)}>
              {episodes.map((e) => (
                <option key={e.id} value={e.id}>{episodeLabel(e)}</option>
              ))}
            </select>
          </label>
          <button type="button" className="small" onClick={() => pick("latest")}>Latest</button>
          <button type="button" className="small" onClick={() => pick("best")}>Best</button>
          <button type="button" className="small" onClick={() => pick("worst")}>Worst</button>
          <label>
            Death cause{" "}
            <select aria-label="Death cause" value={cause} onChange={(e) => { setCause(e.target.value); setChosen(null); }}>
              <option value="">any</option>
              {causes.map((c) => <option key={c} value={c}>{c}</option>)}
            </select>
          </label>
          <button type="button" className="small" onClick={list.refresh}>Refresh</button>
        </div>
      )}
      {steps && (
        <>
          <p className="small" data-testid="episode-summary">
            {steps.id} ({steps.source}): {steps.steps} steps, {steps.end}
            {steps.death_cause && <> — {steps.death_cause}</>}, return {steps.return_env.toFixed(2)}
            {Object.keys(steps.stats).length > 0 && <>, {steps.stats.kills ?? 0} kills, {steps.stats.gold ?? 0} gold</>}
          </p>
          <div className="episode-controls small">
            <button type="button" className="small" onClick={() => setFrame(0)} aria-label="First frame">First</button>
            <button type="button" className="small" onClick={() => setFrame((f) => Math.max(0, f - 1))} aria-label="Previous frame">◀</button>
            <button type="button" className="small" onClick={() => setSpeed(speed === null ? SPEEDS[1] : null)}>
              {speed === null ? "Play" : "Pause"}
            </button>
            <button type="button" className="small" onClick={() => setFrame((f) => Math.min(last, f + 1))} aria-label="Next frame">▶</button>
            <input type="range" aria-label="Frame" min={0} max={last} value={frame} onChange={(e) => setFrame(Number(e.target.value))} />
            <label>
              Speed{" "}
              <select aria-label="Speed" value={speed ?? SPEEDS[1]} onChange={(e) => setSpeed(Number(e.target.value))}>
                {SPEEDS.map((s) => <option key={s} value={s}>{s} frames/s</option>)}
              </select>
            </label>
          </div>
          <div className="episode-body">
            <Screen frame={frames.screen} />
            <StepPanel steps={steps} frame={frame} runId={runId} />
          </div>
          <Plot traces={chart} xTitle="frame" yTitle="reward" height={180} markerX={frame} testId="episode-rewards" />
        </>
      )}
    </div>
  );
}
