// The run page's study block: the run's name, tags and note, its seed group's, archive, and
// delete (admin only; asks first and says what became of the rows and the files).
import { useState } from "react";
import { deleteRun, errorMessage, fetchGroup, patchGroup, patchRun } from "../api";
import { FINAL_STATUSES, type Run, type RunDeleted, type RunGroup } from "../types";
import { useApi } from "../useApi";
import ErrorBanner from "./ErrorBanner";
import { href } from "./route";
import StudyNotes from "./StudyNotes";

interface Props {
  run: Run;
  onChange: (run: Run) => void;
}

export function deletedText(d: RunDeleted): string {
  const rows = Object.entries(d.rows).filter(([, n]) => n > 0).map(([table, n]) => `${n.toLocaleString("en-US")} ${table}`);
  const files =
    d.files === "deleted" ? `its directory ${d.run_dir} was deleted` :
    d.files === "kept" ? `its directory ${d.run_dir} was left on disk` : "it had no directory";
  const labels = d.labels_kept ? `; its ${d.labels_kept.toLocaleString("en-US")} labels were kept, without a run` : "";
  return `Run ${d.run_id} deleted (rows removed: ${rows.join(", ")})${labels}${d.group_deleted ? "; its seed group went with it (its last run)" : ""}; ${files}.`;
}

export default function RunStudy({ run, onChange }: Props) {
  const [group, setGroup] = useState<RunGroup | null>(null);
  const loaded = useApi(run.group_id === null ? null : `group-${run.group_id}`, (signal) => fetchGroup(run.group_id ?? 0, signal));
  const shownGroup = group ?? loaded.data;
  const [error, setError] = useState<string | null>(null);
  const [confirming, setConfirming] = useState(false);
  const [withFiles, setWithFiles] = useState(false);
  const [deleted, setDeleted] = useState<RunDeleted | null>(null);

  const archive = async () => {
    setError(null);
    try {
      onChange(await patchRun(run.id, { archived: !run.archived_at }));
    } catch (err) {
      setError(`Could not ${run.archived_at ? "unarchive" : "archive"} — ${errorMessage(err)}`);
    }
  };

  const remove = async () => {
    setError(null);
    try {
      setDeleted(await deleteRun(run.id, withFiles ? "delete" : "keep"));
      setConfirming(false);
    } catch (err) {
      setError(`Could not delete — ${errorMessage(err)}`);
    }
  };

  if (deleted) {
    return (
      <div className="panel" data-testid="run-deleted">
        <p>{deletedText(deleted)}</p>
        <a href={href("runs")}>Back to the runs</a>
      </div>
    );
  }
  return (
    <div className="panel run-study">
      <StudyNotes what="run" testId="run-notes" value={run} onSave={async (patch) => onChange(await patchRun(run.id, patch))} />
      {shownGroup && (
        <div className="small">
          Seed group #{shownGroup.id}:{" "}
          <StudyNotes
            what="group" testId="group-notes" showName value={shownGroup}
            onSave={async (patch) => setGroup(await patchGroup(shownGroup.id, patch))}
          />
        </div>
      )}
      <div className="toolbar">
        {run.archived_at && <span className="small muted">Archived: hidden from the runs table.</span>}
        <button type="button" onClick={() => void archive()}>
          {run.archived_at ? "Unarchive" : "Archive"}
        </button>
        {FINAL_STATUSES.has(run.status) && !confirming && (
          <button type="button" className="danger" onClick={() => setConfirming(true)} title="Admin token needed">
            Delete…
          </button>
        )}
        {confirming && (
          <span className="delete-confirm" role="group" aria-label="Confirm delete">
            Delete run #{run.id} with its metrics, events and caption counts? Its labels stay.{" "}
            <label>
              <input type="checkbox" checked={withFiles} onChange={(e) => setWithFiles(e.target.checked)} /> also delete its run directory
            </label>{" "}
            <button type="button" className="danger" onClick={() => void remove()}>
              Delete run #{run.id}
            </button>
            <button type="button" onClick={() => setConfirming(false)}>
              Keep it
            </button>
          </span>
        )}
      </div>
      <ErrorBanner message={error} />
    </div>
  );
}
