import type { Goal, Health, PromptVersion } from "./types";

/** Error raised for any non-2xx response from the backend. */
export class ApiError extends Error {
  readonly status: number;
  readonly detail: string | null;

  constructor(status: number, statusText: string, detail: string | null, path: string) {
    const reason = detail ?? statusText;
    super(`HTTP ${status}${reason ? `: ${reason}` : ""} (GET ${path})`);
    this.name = "ApiError";
    this.status = status;
    this.detail = detail;
  }
}

/** Pull FastAPI's `detail` out of an error body; it may be a string or a list of validation errors. */
async function readDetail(response: Response): Promise<string | null> {
  let body: unknown;
  try {
    body = await response.json();
  } catch {
    return null;
  }
  if (body && typeof body === "object" && "detail" in body) {
    const detail = (body as { detail: unknown }).detail;
    return typeof detail === "string" ? detail : JSON.stringify(detail);
  }
  return null;
}

/** GET a JSON resource under /api; resolves to the parsed body or throws ApiError. */
export async function getJson<T>(path: string, init?: RequestInit): Promise<T> {
  const response = await fetch(path, {
    ...init,
    headers: { Accept: "application/json", ...init?.headers },
  });
  if (!response.ok) {
    throw new ApiError(response.status, response.statusText, await readDetail(response), path);
  }
  return (await response.json()) as T;
}

export function fetchHealth(signal?: AbortSignal): Promise<Health> {
  return getJson<Health>("/api/health", { signal });
}

export function fetchGoals(signal?: AbortSignal): Promise<Goal[]> {
  return getJson<Goal[]>("/api/goals", { signal });
}

export function fetchPromptVersions(goal: string, signal?: AbortSignal): Promise<PromptVersion[]> {
  const query = new URLSearchParams({ goal });
  return getJson<PromptVersion[]>(`/api/prompt-versions?${query}`, { signal });
}
