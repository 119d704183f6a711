// Any two versions of a goal compared: unified diffs of the system prompt and the template, and
// the captions whose label class flipped between them (same model, most seen first).
import { fetchChangedLabels, fetchPromptDiff } from "../api";
import DiffView from "../components/DiffView";
import ErrorBanner from "../components/ErrorBanner";
import type { PromptVersion } from "../types";
import { useApi } from "../useApi";
import LabelBadge, { versionName } from "./CaptionsLabel";

const CHANGED_PAGE = 50;

interface Props {
  versions: PromptVersion[];
  fromId: number | null;
  toId: number | null;
  onPick: (fromId: number | null, toId: number | null) => void;
}

export default function PromptDiffPanel({ versions, fromId, toId, onPick }: Props) {
  const ready = fromId !== null && toId !== null && fromId !== toId;
  const key = ready ? `${fromId}->${toId}` : null;
  const diff = useApi(key, (signal) => fetchPromptDiff(toId ?? 0, fromId ?? 0, signal));
  const changed = useApi(key, (signal) =>
    fetchChangedLabels(toId ?? 0, { against: fromId ?? 0, limit: CHANGED_PAGE }, signal),
  );

  const picker = (label: string, value: number | null, pick: (id: number | null) => void) => (
    <label>
      <span className="small">{label}</span>
      <select aria-label={label} value={value ?? ""} onChange={(e) => pick(e.target.value ? Number(e.target.value) : null)}>
        <option value="">choose…</option>
        {versions.map((v) => (
          <option key={v.id} value={v.id}>
            {versionName(v)} (#{v.id})
          </option>
        ))}
      </select>
    </label>
  );

  return (
    <div className="prompt-diff">
      <div className="diff-pickers">
        {picker("From version", fromId, (id) => onPick(id, toId))}
        <span aria-hidden="true">→</span>
        {picker("To version", toId, (id) => onPick(fromId, id))}
      </div>
      {!ready && <p className="muted">Choose two different versions to compare.</p>}
      {diff.loading && <p className="muted">Loading diff…</p>}
      <ErrorBanner message={diff.error && `Could not load the diff — ${diff.error}`} />
      {diff.data && (
        <>
          {!diff.data.same_kind && (
            <p className="warning small">These versions are of different kinds ({diff.data.against.kind} → {diff.data.version.kind}).</p>
          )}
          <h3>System prompt</h3>
          <DiffView lines={diff.data.system_prompt_diff} title="System prompt" />
          <h3>Template</h3>
          <DiffView lines={diff.data.template_diff} title="Template" />
        </>
      )}
      {ready && (
        <>
          <h3>Captions whose label changed</h3>
          {changed.loading && <p className="muted">Loading changed labels…</p>}
          <ErrorBanner message={changed.error && `Could not load changed labels — ${changed.error}`} />
          {changed.data && changed.data.items.length === 0 && (
            <p className="muted small">
              No caption labelled under both versions by the same model has a different label.
            </p>
          )}
          {changed.data && changed.data.items.length > 0 && (
            <table className="table" aria-label="Changed labels">
              <thead>
                <tr>
                  <th>Caption</th>
                  <th className="num">Seen</th>
                  <th>Model</th>
                  <th>From</th>
                  <th>To</th>
                </tr>
              </thead>
              <tbody>
                {changed.data.items.flatMap((c) =>
                  c.changes.map((change) => (
                    <tr key={`${c.id}:${change.model}`} data-testid="changed-row">
                      <td>{c.text}</td>
                      <td className="num">{c.seen.toLocaleString()}</td>
                      <td className="small">{change.model}</td>
                      <td>
                        <LabelBadge value={change.against_label.value} parseStatus={change.against_label.parse_status} />
                      </td>
                      <td>
                        <LabelBadge value={change.label.value} parseStatus={change.label.parse_status} />
                      </td>
                    </tr>
                  )),
                )}
              </tbody>
            </table>
          )}
          {changed.data?.next_cursor && <p className="muted small">Showing the {CHANGED_PAGE} most seen.</p>}
        </>
      )}
    </div>
  );
}
