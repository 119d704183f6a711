// Edit a prompt version into a new one: placeholders checked as you type (the backend's rules),
// server validation shown at the field, and "try it" on the draft before saving.
import { useState, type FormEvent } from "react";
import { createPromptVersion, errorMessage, fieldErrors } from "../api";
import { useAdminToken } from "../auth";
import ErrorBanner from "../components/ErrorBanner";
import { checkTemplate, REQUIRED_PLACEHOLDERS } from "../components/PlaceholderCheck";
import type { PromptVersion } from "../types";
import PromptTry from "./PromptsTry";

interface Props {
  base: PromptVersion;
  onSaved: (version: PromptVersion) => void;
  onCancel: () => void;
}

export default function PromptEditor({ base, onSaved, onCancel }: Props) {
  const token = useAdminToken();
  const [systemPrompt, setSystemPrompt] = useState(base.system_prompt);
  const [template, setTemplate] = useState(base.template);
  const [note, setNote] = useState("");
  const [saving, setSaving] = useState(false);
  const [error, setError] = useState<unknown>(null);
  const check = checkTemplate(template, base.kind);
  const errors = fieldErrors(error);
  const unchanged = systemPrompt === base.system_prompt && template === base.template;

  const save = async (e: FormEvent) => {
    e.preventDefault();
    setSaving(true);
    setError(null);
    try {
      onSaved(
        await createPromptVersion({ parent_id: base.id, system_prompt: systemPrompt, template, note }),
      );
    } catch (err) {
      setError(err);
    } finally {
      setSaving(false);
    }
  };

  const templateError = check.error ?? errors.template ?? null;
  const bodyError = errors[""] ?? errors.parent_id ?? null;
  const required = REQUIRED_PLACEHOLDERS[base.kind].map((n) => `{${n}}`).join(", ");

  return (
    <div className="prompt-editor">
      <form onSubmit={save} aria-label="Edit prompt">
        <p className="muted small">
          New version of {base.goal} · {base.kind} v{base.version} (parent #{base.id}). Placeholders: {required}.
        </p>
        <label className="field">
          <span className="small">System prompt</span>
          <textarea
            aria-label="System prompt"
            rows={4}
            value={systemPrompt}
            maxLength={20000}
            onChange={(e) => setSystemPrompt(e.target.value)}
          />
          {errors.system_prompt && <span className="field-error">{errors.system_prompt}</span>}
        </label>
        <label className="field">
          <span className="small">Template</span>
          <textarea
            aria-label="Template"
            rows={12}
            value={template}
            maxLength={20000}
            aria-invalid={templateError !== null}
            onChange={(e) => setTemplate(e.target.value)}
          />
          {templateError ? (
            <span className="field-error" data-testid="template-error">
              {templateError}
            </span>
          ) : (
            <span className="field-ok small" data-testid="template-ok">
              placeholders ok: {check.found.map((n) => `{${n}}`).join(" ")}
            </span>
          )}
        </label>
        <label className="field">
          <span className="small">Note (what changed and why)</span>
          <input aria-label="Version note" value={note} maxLength={2000} onChange={(e) => setNote(e.target.value)} />
          {errors.note && <span className="field-error">{errors.note}</span>}
        </label>
        {bodyError && <p className="field-error">{bodyError}</p>}
        <ErrorBanner
          message={error && Object.keys(errors).length === 0 ? errorMessage(error) : null}
        />
        {!token && <p className="muted small">Saving needs an admin token (top right).</p>}
        <div className="actions">
          <button type="submit" disabled={saving || check.error !== null || unchanged}>
            {saving ? "Saving…" : "Save as new version"}
          </button>
          <button type="button" className="secondary" onClick={onCancel}>
            Cancel
          </button>
          {unchanged && <span className="muted small">No change yet.</span>}
        </div>
      </form>
      {base.kind === "label" ? (
        <PromptTry goal={base.goal} systemPrompt={systemPrompt} template={template} invalid={check.error !== null} />
      ) : (
        <p className="muted small">Try it labels single captions; pair prompts are tried in a run.</p>
      )}
    </div>
  );
}
