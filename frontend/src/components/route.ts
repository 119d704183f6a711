// Hash routes (`#/runs/12`, `#/compare?group=1&group=2`): the dashboard is static files served
// by the backend at `/`, so the path itself must stay `/` for every page and reload.
import { useSyncExternalStore } from "react";

export type PageId = "runs" | "launch" | "run" | "compare" | "captions" | "prompts" | "tokens";

export interface Route {
  page: PageId;
  /** The run id of `#/runs/<id>`. */
  runId: number | null;
  params: URLSearchParams;
}

const PAGES: Record<string, PageId> = {
  runs: "runs", launch: "launch", compare: "compare", captions: "captions", prompts: "prompts",
  tokens: "tokens",
};

export function parseRoute(hash: string): Route {
  const [path, search = ""] = hash.replace(/^#\/?/, "").split("?", 2);
  const parts = path.split("/").filter(Boolean);
  const params = new URLSearchParams(search);
  if (parts[0] === "runs" && parts[1] && /^\d+$/.test(parts[1])) {
    return { page: "run", runId: Number(parts[1]), params };
  }
  return { page: PAGES[parts[0] ?? ""] ?? "runs", runId: null, params };
}

/** The hash of a page, e.g. href("compare", {group: [1, 2]}) -> "#/compare?group=1&group=2". */
export function href(page: Exclude<PageId, "run">, params: Record<string, (string | number)[] | string | number> = {}): string {
  const query = new URLSearchParams();
  for (const [key, value] of Object.entries(params)) {
    (Array.isArray(value) ? value : [value]).forEach((v) => query.append(key, String(v)));
  }
  const text = query.toString();
  return `#/${page}${text ? `?${text}` : ""}`;
}

export function runHref(id: number): string {
  return `#/runs/${id}`;
}

/** Listeners of useRoute, told at once by navigate: the browser's hashchange event comes a task
 * later, and a controlled input (a picker's checkbox) would meanwhile snap back to the old state. */
const listeners = new Set<() => void>();

export function navigate(hash: string): void {
  window.location.hash = hash;
  listeners.forEach((listener) => listener());
}

function subscribe(listener: () => void): () => void {
  listeners.add(listener);
  window.addEventListener("hashchange", listener);
  return () => {
    listeners.delete(listener);
    window.removeEventListener("hashchange", listener);
  };
}

const currentHash = () => window.location.hash;

export function useRoute(): Route {
  const hash = useSyncExternalStore(subscribe, currentHash, currentHash);
  return parseRoute(hash);
}
