// Rename, tags and note of a run or a seed group: shown as text, edited in place (PATCH).
import { useState } from "react";
import { errorMessage, fieldErrors } from "../api";
import type { RunPatch } from "../types";

export interface StudyFields {
  name: string;
  tags: string[];
  note: string;
}

/** Tags as typed: separated by commas or spaces, each once, in order. */
export function parseTags(text: string): string[] {
  return [...new Set(text.split(/[\s,]+/).filter(Boolean))];
}

interface Props {
  what: string;
  value: StudyFields;
  onSave: (patch: RunPatch) => Promise<unknown>;
  /** Shown as a heading-level title when the name is part of the block (a group's). */
  showName?: boolean;
  testId: string;
}

export default function StudyNotes({ what, value, onSave, showName = false, testId }: Props) {
  const [editing, setEditing] = useState(false);
  const [name, setName] = useState(value.name);
  const [tags, setTags] = useState(value.tags.join(", "));
  const [note, setNote] = useState(value.note);
  const [error, setError] = useState<string | null>(null);
  const [saving, setSaving] = useState(false);

  const start = () => {
    setName(value.name);
    setTags(value.tags.join(", "));
    setNote(value.note);
    setError(null);
    setEditing(true);
  };

  const save = async () => {
    setSaving(true);
    setError(null);
    try {
      await onSave({ name: name.trim(), tags: parseTags(tags), note });
      setEditing(false);
    } catch (err) {
      const fields = fieldErrors(err);
      const named = Object.entries(fields).filter(([k]) => k);
      setError(named.length ? named.map(([k, m]) => `${k}: ${m}`).join("; ") : errorMessage(err));
    } finally {
      setSaving(false);
    }
  };

  if (!editing) {
    return (
      <div className="study-notes" data-testid={testId}>
        {showName && <strong>{value.name}</strong>}
        <span className="tags">
          {value.tags.length ? value.tags.map((t) => <span key={t} className="tag">{t}</span>) : <span className="small muted">no tags</span>}
        </span>
        {value.note ? <p className="note">{value.note}</p> : <span className="small muted">no note</span>}
        <button type="button" className="small" onClick={start}>
          Edit {what}…
        </button>
      </div>
    );
  }
  return (
    <form
      className="study-notes editing"
      data-testid={testId}
      onSubmit={(e) => {
        e.preventDefault();
        void save();
      }}
    >
      <label>
        Name <input aria-label={`${what} name`} value={name} maxLength={128} onChange={(e) => setName(e.target.value)} />
      </label>
      <label>
        Tags <input aria-label={`${what} tags`} value={tags} placeholder="paper, baseline" onChange={(e) => setTags(e.target.value)} />
      </label>
      <label className="fact-wide">
        Note <textarea aria-label={`${what} note`} value={note} rows={3} maxLength={10000} onChange={(e) => setNote(e.target.value)} />
      </label>
      {error && <p className="field-error" role="alert">{error}</p>}
      <button type="submit" className="primary" disabled={saving}>
        Save
      </button>
      <button type="button" onClick={() => setEditing(false)}>
        Cancel
      </button>
    </form>
  );
}
