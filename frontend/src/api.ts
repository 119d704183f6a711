// Typed client for the backend's REST API and its Server-Sent Event streams.
import { getAdminToken } from "./auth";
import type {
  CaptionPage, CaptionQuery, Caption, ChangedLabelsPage, ChangedLabelsQuery, Compare, CompareQuery,
  Defaults, EpisodeFrames, EpisodeList, EpisodeSteps, Goal, GoalCreate, GroupQuery, Health, LabelPoint, LogTail, MetricKey, MetricPoint,
  Override, OverrideCreate, OverrideQuery, Page, PromptDiff, PromptKind, PromptVersion,
  PromptVersionCreate, Role, Run, RunCreate, RunDeleted, RunDetail, RunEvent, RunGroup, RunMetrics,
  RunFiles, RunPatch, RunQuery, RunsLaunched, ApiToken, TokenCreated,
} from "./types";

/** One FastAPI validation error: where (`loc`, e.g. ["body", "beta"]) and why. */
export interface FieldIssue {
  loc: (string | number)[];
  msg: string;
}

/** Error raised for any non-2xx response from the backend. */
export class ApiError extends Error {
  readonly status: number;
  readonly detail: string | null;
  /** The validation errors of a 4xx that named fields (FastAPI's list-shaped detail). */
  readonly issues: FieldIssue[];

  constructor(
    status: number,
    statusText: string,
    detail: string | null,
    path: string,
    method = "GET",
    issues: FieldIssue[] = [],
  ) {
    const reason = detail ?? statusText;
    super(`HTTP ${status}${reason ? `: ${reason}` : ""} (${method} ${path})`);
    this.name = "ApiError";
    this.status = status;
    this.detail = detail;
    this.issues = issues;
  }

  /** 401/403: the action needs a (different) admin token. */
  get isAuth(): boolean {
    return this.status === 401 || this.status === 403;
  }
}

function asIssues(detail: unknown): FieldIssue[] {
  if (!Array.isArray(detail)) return [];
  return detail.flatMap((d: unknown) => {
    if (!d || typeof d !== "object") return [];
    const { loc, msg } = d as { loc?: unknown; msg?: unknown };
    return Array.isArray(loc) && typeof msg === "string" ? [{ loc, msg }] : [];
  });
}

/** FastAPI's `detail` may be a string or a list of validation errors. */
async function readDetail(response: Response): Promise<{ detail: string | null; issues: FieldIssue[] }> {
  let body: unknown;
  try {
    body = await response.json();
  } catch {
    return { detail: null, issues: [] };
  }
  if (body && typeof body === "object" && "detail" in body) {
    const detail = (body as { detail: unknown }).detail;
    if (typeof detail === "string") return { detail, issues: [] };
    const issues = asIssues(detail);
    return { detail: JSON.stringify(detail), issues };
  }
  return { detail: null, issues: [] };
}

/**
 * Messages of the validation errors per body field (the first loc element after "body", or after
 * "query"), for showing them next to the form field at fault. Errors of the whole body (a model
 * validator) come under "".
 */
export function fieldErrors(err: unknown): Record<string, string> {
  if (!(err instanceof ApiError)) return {};
  const out: Record<string, string> = {};
  for (const issue of err.issues) {
    const [where, field] = issue.loc;
    const name = (where === "body" || where === "query") && field !== undefined ? String(field) : "";
    out[name] = out[name] ? `${out[name]}; ${issue.msg}` : issue.msg;
  }
  return out;
}

/** A readable one-line message for any error; auth failures say what to do. */
export function errorMessage(err: unknown): string {
  if (err instanceof ApiError && err.isAuth) {
    const why = err.detail ?? (err.status === 401 ? "token missing or invalid" : "forbidden");
    return `${err.status === 401 ? "Admin token required" : "Not allowed"} — ${why}. Enter an admin token at the top right.`;
  }
  // A refusal that names its field (e.g. a resume without a checkpoint): its reasons, not JSON.
  if (err instanceof ApiError && err.issues.length) return `${err.issues.map((i) => i.msg).join("; ")} (HTTP ${err.status})`;
  return err instanceof Error ? err.message : String(err);
}

async function request<T>(method: string, path: string, body?: unknown, init?: RequestInit): Promise<T> {
  const headers: Record<string, string> = { Accept: "application/json" };
  if (body !== undefined) headers["Content-Type"] = "application/json";
  if (method !== "GET") {
    const token = getAdminToken();
    if (token) headers.Authorization = `Bearer ${token}`;
  }
  const response = await fetch(path, {
    ...init,
    method,
    headers: { ...headers, ...(init?.headers as Record<string, string> | undefined) },
    ...(body !== undefined ? { body: JSON.stringify(body) } : {}),
  });
  if (!response.ok) {
    const { detail, issues } = await readDetail(response);
    throw new ApiError(response.status, response.statusText, detail, path, method, issues);
  }
  return (await response.json()) as T;
}

/** GET a JSON resource under /api; resolves to the parsed body or throws ApiError. */
export function getJson<T>(path: string, init?: RequestInit): Promise<T> {
  return request<T>("GET", path, undefined, init);
}

/** POST JSON with the admin token; resolves to the parsed body or throws ApiError. */
export function postJson<T>(path: string, body: unknown, init?: RequestInit): Promise<T> {
  return request<T>("POST", path, body, init);
}

export type QueryValue = string | number | boolean | null | undefined | readonly (string | number)[];

/** `?a=1&b=x&b=y` from an object; undefined, null and "" are left out, arrays repeat the key. */
export function queryString(params: Record<string, QueryValue>): string {
  const query = new URLSearchParams();
  for (const [key, value] of Object.entries(params)) {
    if (value === undefined || value === null || value === "") continue;
    if (Array.isArray(value)) value.forEach((v) => query.append(key, String(v)));
    else query.append(key, String(value));
  }
  const text = query.toString();
  return text ? `?${text}` : "";
}

const opts = (signal?: AbortSignal): RequestInit => (signal ? { signal } : {});

// ---- health, defaults, goals, prompts ---------------------------------------------------------

export function fetchHealth(signal?: AbortSignal): Promise<Health> {
  return getJson<Health>("/api/health", { signal });
}

export function fetchDefaults(signal?: AbortSignal): Promise<Defaults> {
  return getJson<Defaults>("/api/defaults", opts(signal));
}

export function fetchGoals(signal?: AbortSignal): Promise<Goal[]> {
  return getJson<Goal[]>("/api/goals", { signal });
}

export function createGoal(body: GoalCreate): Promise<Goal> {
  return postJson<Goal>("/api/goals", body);
}

export function fetchPromptVersions(
  goal: string,
  signal?: AbortSignal,
  kind?: PromptKind,
): Promise<PromptVersion[]> {
  const query = new URLSearchParams({ goal });
  if (kind) query.set("kind", kind);
  return getJson<PromptVersion[]>(`/api/prompt-versions?${query}`, { signal });
}

export function fetchPromptVersion(id: number, signal?: AbortSignal): Promise<PromptVersion> {
  return getJson<PromptVersion>(`/api/prompt-versions/${id}`, opts(signal));
}

export function createPromptVersion(body: PromptVersionCreate): Promise<PromptVersion> {
  return postJson<PromptVersion>("/api/prompt-versions", body);
}

/** Diff from `against` (default: the parent) to `id`. */
export function fetchPromptDiff(id: number, against?: number, signal?: AbortSignal): Promise<PromptDiff> {
  return getJson<PromptDiff>(`/api/prompt-versions/${id}/diff${queryString({ against })}`, opts(signal));
}

export function fetchChangedLabels(
  id: number,
  query: ChangedLabelsQuery,
  signal?: AbortSignal,
): Promise<ChangedLabelsPage> {
  return getJson<ChangedLabelsPage>(
    `/api/prompt-versions/${id}/changed-labels${queryString({ ...query })}`,
    opts(signal),
  );
}

// ---- captions and overrides -------------------------------------------------------------------

export function fetchCaptions(query: CaptionQuery, signal?: AbortSignal): Promise<CaptionPage> {
  return getJson<CaptionPage>(`/api/captions${queryString({ ...query })}`, opts(signal));
}

export function fetchCaption(id: number, promptVersionId?: number, signal?: AbortSignal): Promise<Caption> {
  const query = queryString({ prompt_version_id: promptVersionId });
  return getJson<Caption>(`/api/captions/${id}${query}`, opts(signal));
}

export function createOverride(body: OverrideCreate): Promise<Override> {
  return postJson<Override>("/api/overrides", body);
}

export function fetchOverrides(query: OverrideQuery, signal?: AbortSignal): Promise<Override[]> {
  return getJson<Override[]>(`/api/overrides${queryString({ ...query })}`, opts(signal));
}

// ---- runs -------------------------------------------------------------------------------------

export function fetchRuns(query: RunQuery = {}, signal?: AbortSignal): Promise<Page<Run>> {
  return getJson<Page<Run>>(`/api/runs${queryString({ ...query })}`, opts(signal));
}

export function patchRun(id: number, patch: RunPatch): Promise<Run> {
  return request<Run>("PATCH", `/api/runs/${id}`, patch);
}

/** Admin only; a finished run. `files`: keep or delete its run directory. */
export function deleteRun(id: number, files: "keep" | "delete"): Promise<RunDeleted> {
  return request<RunDeleted>("DELETE", `/api/runs/${id}${queryString({ files })}`);
}

export function fetchRun(id: number, signal?: AbortSignal): Promise<RunDetail> {
  return getJson<RunDetail>(`/api/runs/${id}`, opts(signal));
}

export function launchRuns(body: RunCreate): Promise<RunsLaunched> {
  return postJson<RunsLaunched>("/api/runs", body);
}

export function cancelRun(id: number): Promise<Run> {
  return postJson<Run>(`/api/runs/${id}/cancel`, undefined);
}

/** Queue a failed or cancelled run again; it continues from its checkpoint. */
export function resumeRun(id: number): Promise<Run> {
  return postJson<Run>(`/api/runs/${id}/resume`, undefined);
}

export function fetchRunEvents(id: number, after = 0, signal?: AbortSignal): Promise<RunEvent[]> {
  return getJson<RunEvent[]>(`/api/runs/${id}/events${queryString({ after })}`, opts(signal));
}

export function fetchRunLog(id: number, lines = 200, signal?: AbortSignal): Promise<LogTail> {
  return getJson<LogTail>(`/api/runs/${id}/log${queryString({ lines })}`, opts(signal));
}

export function fetchGroups(query: GroupQuery = {}, signal?: AbortSignal): Promise<Page<RunGroup>> {
  return getJson<Page<RunGroup>>(`/api/groups${queryString({ ...query })}`, opts(signal));
}

export function patchGroup(id: number, patch: Omit<RunPatch, "archived">): Promise<RunGroup> {
  return request<RunGroup>("PATCH", `/api/groups/${id}`, patch);
}

export function fetchGroup(id: number, signal?: AbortSignal): Promise<RunGroup> {
  return getJson<RunGroup>(`/api/groups/${id}`, opts(signal));
}

export function createToken(name: string, role: Role): Promise<TokenCreated> {
  return postJson<TokenCreated>("/api/tokens", { name, role });
}

// ---- metrics ----------------------------------------------------------------------------------

export function fetchMetricKeys(runId: number, signal?: AbortSignal): Promise<MetricKey[]> {
  return getJson<MetricKey[]>(`/api/runs/${runId}/metric-keys`, opts(signal));
}

export function fetchRunMetrics(
  runId: number,
  keys: readonly string[],
  maxPoints?: number,
  signal?: AbortSignal,
  wallTime = false,
): Promise<RunMetrics> {
  const query = queryString({ key: keys, max_points: maxPoints, wall_time: wallTime || undefined });
  return getJson<RunMetrics>(`/api/runs/${runId}/metrics${query}`, opts(signal));
}

export function fetchCompare(query: CompareQuery, signal?: AbortSignal): Promise<Compare> {
  return getJson<Compare>(`/api/compare${queryString(query)}`, opts(signal));
}

// ---- live streams (Server-Sent Events) --------------------------------------------------------

export interface RunStreamHandlers {
  /** A fresh stream's first message: the points of each key stored where it starts
   * (plots/liveMerge.ts). A reconnect resumes after the last message instead (Last-Event-ID). */
  position?: (position: { counts: Record<string, number> }) => void;
  status?: (run: Run) => void;
  metrics?: (points: MetricPoint[]) => void;
  labels?: (labels: LabelPoint[]) => void;
  events?: (events: RunEvent[]) => void;
  /** The connection dropped (EventSource retries by itself unless the run ended, sending the
   * last message's id so the stream resumes right after it). */
  error?: () => void;
  open?: () => void;
}

/** EventSource is absent in some environments (jsdom): live updates are then simply off. */
function openStream(
  path: string,
  handlers: Record<string, ((data: never) => void) | undefined>,
  onError?: () => void,
  onOpen?: () => void,
): () => void {
  if (typeof EventSource === "undefined") return () => undefined;
  const source = new EventSource(path);
  for (const [event, handler] of Object.entries(handlers)) {
    if (!handler) continue;
    source.addEventListener(event, (message: MessageEvent<string>) => {
      handler(JSON.parse(message.data) as never);
    });
  }
  source.onerror = () => onError?.();
  source.onopen = () => onOpen?.();
  return () => source.close();
}

/**
 * Follow one run: `status`, `metrics`, `labels`, `events` as they land. The server ends the
 * stream after the final status; the returned function closes it (call it then, or EventSource
 * reconnects).
 */
export function openRunStream(runId: number, handlers: RunStreamHandlers): () => void {
  const { error, open, ...events } = handlers;
  return openStream(`/api/runs/${runId}/stream`, events, error, open);
}

/** Follow the run list: `runs` carries the runs whose status or progress changed. */
export function openRunsStream(
  onRuns: (runs: Run[]) => void,
  onError?: () => void,
  onOpen?: () => void,
): () => void {
  return openStream("/api/stream/runs", { runs: onRuns }, onError, onOpen);
}

/** A GET that needs a token (tokens, a run's files): the admin token goes with it. */
function withToken(signal?: AbortSignal): RequestInit {
  const token = getAdminToken();
  return { signal, headers: token ? { Authorization: `Bearer ${token}` } : {} };
}

/** The API tokens (admin only); never their secrets. */
export function fetchTokens(signal?: AbortSignal): Promise<ApiToken[]> {
  return getJson<ApiToken[]>("/api/tokens", withToken(signal));
}

/** A run's files (config, log, checkpoints, TensorBoard summaries); needs a token. */
export function fetchRunFiles(runId: number, signal?: AbortSignal): Promise<RunFiles> {
  return getJson<RunFiles>(`/api/runs/${runId}/files`, withToken(signal));
}

/** A run's recorded episodes, newest first; needs a token like its files. */
export function fetchEpisodes(runId: number, signal?: AbortSignal): Promise<EpisodeList> {
  return getJson<EpisodeList>(`/api/runs/${runId}/episodes`, withToken(signal));
}

/** One episode's per-step captions, actions and rewards (no frames). */
export function fetchEpisode(runId: number, episode: string, signal?: AbortSignal): Promise<EpisodeSteps> {
  return getJson<EpisodeSteps>(`/api/runs/${runId}/episodes/${encodeURIComponent(episode)}`, withToken(signal));
}

/** Frames start .. start + count - 1 of an episode: each terminal screen and its colours. */
export function fetchEpisodeFrames(
  runId: number, episode: string, start: number, count: number, signal?: AbortSignal,
): Promise<EpisodeFrames> {
  const path = `/api/runs/${runId}/episodes/${encodeURIComponent(episode)}/frames${queryString({ start, count })}`;
  return getJson<EpisodeFrames>(path, withToken(signal));
}

/** One of them as a download: fetched with the token (a plain link could not send it). */
export async function downloadRunFile(runId: number, path: string): Promise<void> {
  const url = `/api/runs/${runId}/files/${path.split("/").map(encodeURIComponent).join("/")}`;
  const response = await fetch(url, withToken());
  if (!response.ok) {
    const { detail, issues } = await readDetail(response);
    throw new ApiError(response.status, response.statusText, detail, url, "GET", issues);
  }
  const link = document.createElement("a");
  link.href = URL.createObjectURL(await response.blob());
  link.download = path.split("/").pop() ?? "file";
  link.click();
  URL.revokeObjectURL(link.href);
}

/** Revoke a token: the backend refuses it from its next request on. */
export function revokeToken(id: number): Promise<ApiToken> {
  return request<ApiToken>("DELETE", `/api/tokens/${id}`);
}
