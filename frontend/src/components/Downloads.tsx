// Download links of the backend's full-resolution exports (GET /api/exports/..., docs/api.md):
// plain links, so the browser streams the file to disk instead of the page holding it.
import { queryString, type QueryValue } from "../api";

export type ExportTable = "metrics" | "episodes" | "labels" | "pairs" | "captions" | "caption-search";
export type ExportFormat = "csv" | "jsonl";
type Params = Record<string, QueryValue>;

const LABELS: Record<ExportTable, string> = {
  metrics: "Metrics (every point)",
  episodes: "Episodes",
  labels: "Labels (raw answers, overrides)",
  pairs: "Pair labels",
  captions: "Captions with counts",
  "caption-search": "These captions with their labels",
};
const FORMATS: readonly [ExportFormat, string][] = [["csv", "CSV"], ["jsonl", "JSON lines"]];

export function exportHref(table: ExportTable, params: Params, format: ExportFormat): string {
  return `/api/exports/${table}${queryString({ ...params, format })}`;
}

interface Props {
  tables: readonly ExportTable[];
  /** The selection: run and group ids, or the caption browser's filters. */
  params: Params;
}

/** A "Download" menu: each table as CSV and as JSON lines. */
export default function Downloads({ tables, params }: Props) {
  return (
    <details className="downloads" data-testid="downloads">
      <summary className="button">Download</summary>
      <ul className="downloads-menu">
        {tables.map((table) => (
          <li key={table}>
            <span>{LABELS[table]}</span>
            {FORMATS.map(([format, name]) => (
              <a key={format} href={exportHref(table, params, format)} download data-testid={`download-${table}-${format}`}>
                {name}
              </a>
            ))}
          </li>
        ))}
      </ul>
    </details>
  );
}
