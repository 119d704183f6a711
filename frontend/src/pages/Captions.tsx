// The caption browser: search and filter the captions agents saw, most seen first (or A–Z),
// with the LLM's labels and raw answers, and correct a label with a note (CaptionsDetail).
import { useEffect, useState, type FormEvent } from "react";
import { errorMessage, fetchCaptions } from "../api";
import Downloads from "../components/Downloads";
import ErrorBanner from "../components/ErrorBanner";
import { href, useRoute } from "../components/route";
import type { Caption, CaptionQuery, CaptionSort, LabelClass, ParseStatus, PromptVersion } from "../types";
import { useApi } from "../useApi";
import CaptionDetail from "./CaptionsDetail";
import LabelBadge, { versionName } from "./CaptionsLabel";
import { fetchAllPromptVersions } from "./promptsApi";
import "./Captions.css";

export const PAGE_SIZE = 50;

export interface CaptionFilters {
  q: string;
  promptVersionId: number | null;
  model: string;
  runId: string;
  label: LabelClass | "";
  parseStatus: ParseStatus | "";
  sort: CaptionSort;
}

const NO_FILTERS: CaptionFilters = {
  q: "", promptVersionId: null, model: "", runId: "", label: "", parseStatus: "", sort: "seen",
};

const LABELS: readonly string[] = ["helpful", "unhelpful", "unlabelled"];

/** Filters from a link such as `#/captions?run_id=4&label=helpful` (unknown values ignored). */
export function filtersFromParams(params: URLSearchParams): CaptionFilters {
  const version = Number(params.get("prompt_version_id"));
  const label = params.get("label") ?? "";
  const parseStatus = params.get("parse_status") ?? "";
  return {
    ...NO_FILTERS,
    q: params.get("q") ?? "",
    promptVersionId: Number.isInteger(version) && version > 0 ? version : null,
    model: params.get("model") ?? "",
    runId: (params.get("run_id") ?? "").replace(/\D/g, ""),
    label: LABELS.includes(label) ? (label as LabelClass) : "",
    parseStatus: parseStatus === "ok" || parseStatus === "parse_failure" ? parseStatus : "",
    sort: params.get("sort") === "text" ? "text" : "seen",
  };
}

/** The link of the filters (`#/captions?...`), defaults left out: what filtersFromParams reads. */
export function captionParams(filters: CaptionFilters): Record<string, string> {
  const query = captionQuery(filters);
  const out: Record<string, string> = {};
  for (const key of ["q", "prompt_version_id", "model", "run_id", "label", "parse_status"] as const) {
    const value = query[key];
    if (value !== undefined) out[key] = String(value);
  }
  if (filters.sort !== "seen") out.sort = filters.sort;
  return out;
}

/** Whether a caption still belongs under the label filter once a human override was saved on
 * this page (the server chose it by its LLM labels): shown marked, not silently kept. */
export function matchesLabelFilter(caption: Caption, label: CaptionFilters["label"]): boolean {
  if (!label || !caption.override) return true;
  if (label === "unlabelled") return false;
  return (caption.override.value >= 0.5 ? "helpful" : "unhelpful") === label;
}

/** The API query of the filters; blank fields are left out (queryString drops them). */
export function captionQuery(filters: CaptionFilters, cursor?: string): CaptionQuery {
  const runId = Number(filters.runId);
  return {
    q: filters.q.trim() || undefined,
    prompt_version_id: filters.promptVersionId ?? undefined,
    model: filters.model.trim() || undefined,
    run_id: filters.runId.trim() && Number.isInteger(runId) && runId > 0 ? runId : undefined,
    label: filters.label || undefined,
    parse_status: filters.parseStatus || undefined,
    sort: filters.sort,
    limit: PAGE_SIZE,
    cursor,
  };
}

interface Listing {
  items: Caption[];
  nextCursor: string | null;
  loading: boolean;
  error: string | null;
}

export default function CaptionsPage() {
  const route = useRoute();
  const [filters, setFilters] = useState<CaptionFilters>(() => filtersFromParams(route.params));
  const [search, setSearch] = useState(filters.q);
  const [listing, setListing] = useState<Listing>({ items: [], nextCursor: null, loading: true, error: null });
  const [selectedId, setSelectedId] = useState<number | null>(null);
  const versions = useApi("all-prompt-versions", fetchAllPromptVersions);
  const labelVersions = (versions.data ?? []).filter((v) => v.kind === "label");
  const filterKey = JSON.stringify(filters);

  useEffect(() => {
    const controller = new AbortController();
    setListing({ items: [], nextCursor: null, loading: true, error: null });
    fetchCaptions(captionQuery(filters), controller.signal).then(
      (page) => setListing({ items: page.items, nextCursor: page.next_cursor, loading: false, error: null }),
      (err: unknown) => {
        if (!controller.signal.aborted) {
          setListing({ items: [], nextCursor: null, loading: false, error: errorMessage(err) });
        }
      },
    );
    // The filters stay in the link, so a view can be shared or reloaded (no new history entry).
    window.history.replaceState(null, "", href("captions", captionParams(filters)));
    return () => controller.abort();
    // filterKey stands for filters: a new object with the same values must not refetch.
    // eslint-disable-next-line react-hooks/exhaustive-deps -- see above
  }, [filterKey]);

  const loadMore = () => {
    const cursor = listing.nextCursor;
    if (!cursor) return;
    setListing((l) => ({ ...l, loading: true, error: null }));
    fetchCaptions(captionQuery(filters, cursor)).then(
      (page) =>
        setListing((l) => ({ items: [...l.items, ...page.items], nextCursor: page.next_cursor, loading: false, error: null })),
      (err: unknown) => setListing((l) => ({ ...l, loading: false, error: errorMessage(err) })),
    );
  };

  const update = (patch: Partial<CaptionFilters>) => setFilters((f) => ({ ...f, ...patch }));
  const submitSearch = (e: FormEvent) => {
    e.preventDefault();
    update({ q: search });
  };
  const replaceCaption = (caption: Caption) =>
    setListing((l) => ({ ...l, items: l.items.map((c) => (c.id === caption.id ? caption : c)) }));

  const selected = listing.items.find((c) => c.id === selectedId) ?? null;
  const versionById = new Map((versions.data ?? []).map((v) => [v.id, v]));

  return (
    <section className="captions-page">
      <form className="filter-bar" role="search" onSubmit={submitSearch}>
        <input
          type="search"
          aria-label="Search captions"
          placeholder="Search caption text…"
          value={search}
          maxLength={256}
          onChange={(e) => setSearch(e.target.value)}
        />
        <button type="submit">Search</button>
        <select
          aria-label="Prompt version"
          value={filters.promptVersionId ?? ""}
          onChange={(e) => update({ promptVersionId: e.target.value ? Number(e.target.value) : null })}
        >
          <option value="">all prompt versions</option>
          {labelVersions.map((v) => (
            <option key={v.id} value={v.id}>
              {versionName(v)}
            </option>
          ))}
        </select>
        <select aria-label="Label filter" value={filters.label} onChange={(e) => update({ label: e.target.value as LabelClass | "" })}>
          <option value="">any label</option>
          <option value="helpful">helpful</option>
          <option value="unhelpful">unhelpful</option>
          <option value="unlabelled">unlabelled</option>
        </select>
        <select
          aria-label="Parse status"
          value={filters.parseStatus}
          onChange={(e) => update({ parseStatus: e.target.value as ParseStatus | "" })}
        >
          <option value="">any parse status</option>
          <option value="ok">parsed</option>
          <option value="parse_failure">parse failure</option>
        </select>
        <input
          aria-label="Model"
          placeholder="model"
          value={filters.model}
          onChange={(e) => update({ model: e.target.value })}
          className="narrow"
        />
        <input
          aria-label="Run id"
          placeholder="run id"
          inputMode="numeric"
          value={filters.runId}
          onChange={(e) => update({ runId: e.target.value.replace(/\D/g, "") })}
          className="narrow"
        />
        <select aria-label="Sort" value={filters.sort} onChange={(e) => update({ sort: e.target.value as CaptionSort })}>
          <option value="seen">most seen first</option>
          <option value="text">A–Z</option>
        </select>
      </form>
      <Downloads tables={["caption-search"]} params={{ ...captionQuery(filters) }} />
      <ErrorBanner message={versions.error && `Could not load prompt versions — ${versions.error}`} />
      <ErrorBanner message={listing.error && `Could not load captions — ${listing.error}`} />

      <div className="captions-layout">
        <div className="column captions-list">
          <table className="table" aria-label="Captions">
            <thead>
              <tr>
                <th>Caption</th>
                <th className="num">Seen</th>
                <th>Label</th>
              </tr>
            </thead>
            <tbody>
              {listing.items.map((c) => (
                <tr
                  key={c.id}
                  className={[c.id === selectedId ? "row-selected" : "", matchesLabelFilter(c, filters.label) ? "" : "archived"].join(" ").trim() || undefined}
                  data-testid="caption-row"
                >
                  <td>
                    <button type="button" className="link-button caption-text" onClick={() => setSelectedId(c.id)}>
                      {c.text}
                    </button>
                  </td>
                  <td className="num">{c.seen.toLocaleString()}</td>
                  <td>
                    <CaptionLabels caption={c} versionById={versionById} />
                    {!matchesLabelFilter(c, filters.label) && (
                      <span className="small muted" data-testid="left-filter"> · the override moved it out of “{filters.label}”</span>
                    )}
                  </td>
                </tr>
              ))}
            </tbody>
          </table>
          {listing.loading && <p className="muted">Loading captions…</p>}
          {!listing.loading && !listing.error && listing.items.length === 0 && (
            <p className="muted">No captions match these filters.</p>
          )}
          {listing.nextCursor && !listing.loading && (
            <button type="button" onClick={loadMore}>
              Load more
            </button>
          )}
          <p className="muted small">
            {listing.items.length} shown{listing.nextCursor ? " · more available" : ""}
          </p>
        </div>
        <div className="column captions-detail">
          {selected ? (
            <CaptionDetail
              key={selected.id}
              caption={selected}
              scopeVersionId={filters.promptVersionId}
              versions={labelVersions}
              onChanged={replaceCaption}
            />
          ) : (
            <p className="muted">Select a caption to see the LLM's answers and override its label.</p>
          )}
        </div>
      </div>
    </section>
  );
}

/** The override in force, else each LLM label (version · model) in the page's scope. */
function CaptionLabels({ caption, versionById }: { caption: Caption; versionById: Map<number, PromptVersion> }) {
  if (caption.override) return <LabelBadge value={caption.override.value} prefix="override" />;
  if (caption.labels.length === 0) return <span className="muted small">not labelled</span>;
  return (
    <span className="label-list">
      {caption.labels.map((l) => {
        const v = versionById.get(l.prompt_version_id);
        return (
          <span key={l.id} title={`${v ? versionName(v) : `version ${l.prompt_version_id}`} · ${l.model}${l.failure ? ` · no label: ${l.failure}` : ""}`}>
            <LabelBadge value={l.value} parseStatus={l.parse_status} />
          </span>
        );
      })}
    </span>
  );
}
