// "Try it": the configured LLM labels sampled (most seen) or typed captions with the draft, as a
// run's annotator would, beside each caption's label under the newest saved version. Nothing is
// saved; the author saves the draft as a new version once the labels look right.
import { useState } from "react";
import { errorMessage, fieldErrors } from "../api";
import ErrorBanner from "../components/ErrorBanner";
import type { LlmMode } from "../types";
import LabelBadge from "./CaptionsLabel";
import { MAX_TRIAL_CAPTIONS, tryPrompt, type PromptTrialOut } from "./promptsApi";

interface Props {
  goal: string;
  systemPrompt: string;
  template: string;
  /** The placeholder check's verdict: a draft the backend would refuse is not sent. */
  invalid: boolean;
}

/** Non-empty lines, at most MAX_TRIAL_CAPTIONS. */
export function typedCaptions(text: string): string[] {
  return text
    .split("\n")
    .map((line) => line.trim())
    .filter(Boolean)
    .slice(0, MAX_TRIAL_CAPTIONS);
}

export default function PromptTry({ goal, systemPrompt, template, invalid }: Props) {
  const [sample, setSample] = useState(5);
  const [typed, setTyped] = useState("");
  const [mode, setMode] = useState<LlmMode>("generate");
  const [running, setRunning] = useState(false);
  const [result, setResult] = useState<PromptTrialOut | null>(null);
  const [error, setError] = useState<unknown>(null);
  const errors = fieldErrors(error);

  const run = async () => {
    setRunning(true);
    setError(null);
    setResult(null);
    const captions = typedCaptions(typed);
    try {
      setResult(
        await tryPrompt({
          goal, kind: "label", system_prompt: systemPrompt, template, mode,
          ...(captions.length > 0 ? { captions } : { sample }),
        }),
      );
    } catch (err) {
      setError(err);
    } finally {
      setRunning(false);
    }
  };

  return (
    <section className="prompt-try" aria-label="Try the draft">
      <h3>Try it</h3>
      <div className="try-options">
        <label>
          <span className="small">Most seen captions</span>
          <input
            type="number"
            aria-label="Sample size"
            min={1}
            max={MAX_TRIAL_CAPTIONS}
            value={sample}
            disabled={typed.trim() !== ""}
            onChange={(e) => setSample(Math.min(MAX_TRIAL_CAPTIONS, Math.max(1, Number(e.target.value) || 1)))}
          />
          {errors.sample && <span className="field-error">{errors.sample}</span>}
        </label>
        <label className="grow">
          <span className="small">…or these captions, one per line (at most {MAX_TRIAL_CAPTIONS})</span>
          <textarea aria-label="Trial captions" rows={2} value={typed} onChange={(e) => setTyped(e.target.value)} />
          {errors.captions && <span className="field-error">{errors.captions}</span>}
        </label>
        <label>
          <span className="small">Mode</span>
          <select aria-label="Trial mode" value={mode} onChange={(e) => setMode(e.target.value as LlmMode)}>
            <option value="generate">generate (reasoning, then label)</option>
            <option value="score">score (P(FOO), one pass)</option>
          </select>
        </label>
        <button type="button" onClick={run} disabled={running || invalid}>
          {running ? "Asking the LLM…" : "Try it"}
        </button>
      </div>
      {errors.template && <p className="field-error">{errors.template}</p>}
      <ErrorBanner message={error && !errors.template ? errorMessage(error) : null} />
      {running && <p className="muted">Asking the LLM (up to a minute; a server busy with a run's annotation answers when its turn comes)…</p>}
      {result && (
        <>
          <p className="muted small" data-testid="trial-summary">
            {result.results.length} captions · {result.model} at {result.llm_url} · {result.mode} mode
            {result.server_busy ? " · the server was busy with a run's annotation: the trial waited its turn" : ""}
            {result.timed_out ? " · the deadline cut the trial short" : ""} · nothing saved
          </p>
          <div className="table-scroll">
          <table className="table" aria-label="Trial labels">
            <thead>
              <tr>
                <th>Caption</th>
                <th>Draft</th>
                <th title="The label under the goal's newest saved version">Saved</th>
              </tr>
            </thead>
            <tbody>
              {result.results.map((r) => (
                <tr key={r.caption} data-testid="trial-row">
                  <td>
                    {r.caption}
                    <span className="muted small">
                      {r.seen !== null ? ` · seen ${r.seen.toLocaleString()}` : ""}
                      {r.latency_ms !== null ? ` · ${Math.round(r.latency_ms)} ms` : ""}
                    </span>
                    <details>
                      <summary className="small">raw answer</summary>
                      <pre className="code raw-answer">{r.raw || "(none)"}</pre>
                    </details>
                  </td>
                  <td>
                    <LabelBadge value={r.label} parseStatus={r.parse_status} />
                  </td>
                  <td>
                    {r.current_parse_status === null ? (
                      <span className="muted small">not labelled</span>
                    ) : (
                      <LabelBadge value={r.current_label} parseStatus={r.current_parse_status} />
                    )}
                  </td>
                </tr>
              ))}
            </tbody>
          </table>
          </div>
        </>
      )}
    </section>
  );
}
