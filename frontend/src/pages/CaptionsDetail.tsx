// One caption: every LLM answer (label, parse status, latency, the raw text) and the human
// override in force; an admin corrects the label of one prompt version with a note.
import { useState, type FormEvent } from "react";
import { createOverride, errorMessage, fetchCaption, fieldErrors } from "../api";
import { useAdminToken } from "../auth";
import ErrorBanner from "../components/ErrorBanner";
import type { Caption, PromptVersion } from "../types";
import LabelBadge, { versionName } from "./CaptionsLabel";

interface Props {
  caption: Caption;
  /** The browser's prompt-version filter: the version an override applies to by default. */
  scopeVersionId: number | null;
  /** Label prompt versions (overrides correct labels, never pair preferences). */
  versions: PromptVersion[];
  onChanged: (caption: Caption) => void;
}

export default function CaptionDetail({ caption, scopeVersionId, versions, onChanged }: Props) {
  const token = useAdminToken();
  const byId = new Map(versions.map((v) => [v.id, v]));
  const name = (id: number) => (byId.has(id) ? versionName(byId.get(id)!) : `version ${id}`);
  const initialVersion = scopeVersionId ?? caption.labels[0]?.prompt_version_id ?? versions[0]?.id ?? null;
  const [versionId, setVersionId] = useState<number | null>(initialVersion);
  const [value, setValue] = useState<number | null>(null);
  const [note, setNote] = useState("");
  const [saving, setSaving] = useState(false);
  const [error, setError] = useState<unknown>(null);
  const [saved, setSaved] = useState<string | null>(null);
  const errors = fieldErrors(error);

  const submit = async (e: FormEvent) => {
    e.preventDefault();
    if (versionId === null || value === null) return;
    setSaving(true);
    setError(null);
    setSaved(null);
    try {
      const override = await createOverride({ caption_id: caption.id, prompt_version_id: versionId, value, note });
      setSaved(`Override #${override.id} saved by ${override.author}.`);
      setNote("");
      onChanged(await fetchCaption(caption.id, scopeVersionId ?? undefined));
    } catch (err) {
      setError(err);
    } finally {
      setSaving(false);
    }
  };

  return (
    <article className="caption-detail" aria-label="Caption detail">
      <h2 className="caption-title">{caption.text}</h2>
      <p className="muted small">
        caption #{caption.id} · seen {caption.seen.toLocaleString()} times
      </p>
      {caption.override && (
        <p data-testid="override-in-force">
          <LabelBadge value={caption.override.value} prefix="override" /> by {caption.override.author} for{" "}
          {name(caption.override.prompt_version_id)}
          {caption.override.note ? ` — “${caption.override.note}”` : ""}
        </p>
      )}

      <h3>LLM answers</h3>
      {caption.labels.length === 0 ? (
        <p className="muted small">No LLM answer in this scope.</p>
      ) : (
        <ul className="answers">
          {caption.labels.map((l) => (
            <li key={l.id} data-testid="llm-answer">
              <div className="answer-head">
                <LabelBadge value={l.value} parseStatus={l.parse_status} />
                <span className="muted small">
                  {name(l.prompt_version_id)} · {l.model}
                  {l.mode ? ` · ${l.mode} mode` : ""}
                  {l.latency_ms !== null ? ` · ${Math.round(l.latency_ms)} ms` : ""}
                  {l.run_id !== null ? ` · run ${l.run_id}` : ""}
                </span>
              </div>
              {l.failure && <p className="small field-error" data-testid="label-failure">No label: {l.failure}</p>}
              <details>
                <summary className="small">raw answer</summary>
                <pre className="code raw-answer">{l.raw_response || "(empty)"}</pre>
              </details>
            </li>
          ))}
        </ul>
      )}

      <h3>Override the label</h3>
      <form className="override-form" onSubmit={submit} aria-label="Override label">
        <label>
          <span className="small">Prompt version</span>
          <select
            aria-label="Override prompt version"
            value={versionId ?? ""}
            onChange={(e) => setVersionId(e.target.value ? Number(e.target.value) : null)}
          >
            {versions.map((v) => (
              <option key={v.id} value={v.id}>
                {versionName(v)}
              </option>
            ))}
          </select>
          {errors.prompt_version_id && <span className="field-error">{errors.prompt_version_id}</span>}
        </label>
        <fieldset className="choice">
          <legend className="small">Label</legend>
          <label>
            <input type="radio" name="override-value" checked={value === 1} onChange={() => setValue(1)} /> helpful (FOO)
          </label>
          <label>
            <input type="radio" name="override-value" checked={value === 0} onChange={() => setValue(0)} /> unhelpful (BAR)
          </label>
          {errors.value && <span className="field-error">{errors.value}</span>}
        </fieldset>
        <label>
          <span className="small">Note</span>
          <textarea
            aria-label="Override note"
            value={note}
            maxLength={2000}
            rows={2}
            placeholder="why the LLM's label is wrong"
            onChange={(e) => setNote(e.target.value)}
          />
          {errors.note && <span className="field-error">{errors.note}</span>}
        </label>
        {!token && <p className="muted small">Overrides need an admin token (top right).</p>}
        <button type="submit" disabled={saving || versionId === null || value === null}>
          {saving ? "Saving…" : "Save override"}
        </button>
      </form>
      <ErrorBanner message={error ? errorMessage(error) : null} />
      {saved && (
        <p className="ok-note" role="status">
          {saved}
        </p>
      )}
    </article>
  );
}
