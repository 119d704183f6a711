import { vi } from "vitest";

/** A Response-like JSON reply, as fetch would resolve with. */
export function jsonResponse(body: unknown, status = 200, statusText = "OK"): Response {
  return new Response(JSON.stringify(body), {
    status,
    statusText,
    headers: { "Content-Type": "application/json" },
  });
}

/** Replace global fetch with a router from URL path (+query) to a reply factory. */
export function mockFetch(routes: Record<string, () => Response | Promise<Response>>) {
  const fn = vi.fn(async (input: RequestInfo | URL) => {
    const url = typeof input === "string" ? input : input instanceof URL ? input.href : input.url;
    const route = routes[url];
    if (!route) return jsonResponse({ detail: `no mock for ${url}` }, 404, "Not Found");
    return route();
  });
  vi.stubGlobal("fetch", fn);
  return fn;
}
