// A run's files on its page: the run directory, the line that opens its TensorBoard logs, and
// each file (config, log, checkpoints, summaries, the trainer's records) to download. Listing and
// downloading need a token, as every read of a run's own data would in a shared deployment.
import { useEffect, useState } from "react";
import { downloadRunFile, errorMessage, fetchRunFiles } from "../api";
import { useAdminToken } from "../auth";
import type { RunFiles } from "../types";
import ErrorBanner from "./ErrorBanner";
import { formatBytes, formatTime } from "./format";

export default function RunFilesPanel({ runId }: { runId: number }) {
  const token = useAdminToken();
  const [files, setFiles] = useState<RunFiles | null>(null);
  const [error, setError] = useState<string | null>(null);

  useEffect(() => {
    if (!token) return;
    const controller = new AbortController();
    fetchRunFiles(runId, controller.signal).then(setFiles, (err: unknown) => {
      if (!controller.signal.aborted) setError(`Could not list the run's files — ${errorMessage(err)}`);
    });
    return () => controller.abort();
  }, [runId, token]);

  const download = (path: string) => {
    setError(null);
    downloadRunFile(runId, path).catch((err: unknown) => setError(`Could not download ${path} — ${errorMessage(err)}`));
  };

  return (
    <div className="panel" data-testid="run-files">
      <h3>Files</h3>
      {!token && <p className="small muted">Enter the admin token in the header to list and download the run's files.</p>}
      <ErrorBanner message={error} />
      {files && (
        <>
          <p className="small">
            Run directory: <code>{files.run_dir ?? "—"}</code>
            {files.tensorboard && (
              <>
                <br />
                TensorBoard: <code data-testid="tensorboard">{files.tensorboard}</code>
              </>
            )}
          </p>
          {files.files.length === 0 ? (
            <p className="small muted">No files yet.</p>
          ) : (
            <table className="table small">
              <thead>
                <tr>
                  <th>File</th>
                  <th>Kind</th>
                  <th className="num">Size</th>
                  <th>Modified</th>
                  <th />
                </tr>
              </thead>
              <tbody>
                {files.files.map((f) => (
                  <tr key={f.path}>
                    <td><code>{f.path}</code></td>
                    <td>{f.kind}</td>
                    <td className="num">{formatBytes(f.size)}</td>
                    <td>{formatTime(f.modified)}</td>
                    <td>
                      <button type="button" className="small" onClick={() => download(f.path)}>
                        Download
                      </button>
                    </td>
                  </tr>
                ))}
              </tbody>
            </table>
          )}
          {files.truncated && <p className="small muted">More files than a listing shows (2,000).</p>}
        </>
      )}
    </div>
  );
}
