import { afterEach, describe, expect, it, vi } from "vitest";
import { cleanup, fireEvent, render, screen, within } from "@testing-library/react";
import CaptionsPage, { captionParams, captionQuery, filtersFromParams, matchesLabelFilter } from "./Captions";
import { setAdminToken } from "../auth";
import { promptVersion } from "../fixtures";
import { jsonResponse } from "../testUtils";
import type { Caption } from "../types";

afterEach(() => {
  cleanup();
  setAdminToken(null);
  window.history.replaceState(null, "", "#/captions"); // the page keeps its filters in the link
});

const label = (overrides: Partial<Caption["labels"][number]> = {}) => ({
  id: 1, prompt_version_id: 3, model: "m", value: 1, parse_status: "ok",
  raw_response: "<script>window.__x = 1</script><label>FOO</label>", latency_ms: 12, run_id: 4,
  created_at: "2026-12-14T18:00:00Z", mode: "generate", failure: null, ...overrides,
});
const newt: Caption = { id: 7, text: "You kill the newt!", seen: 120, labels: [label()], override: null };
const wall: Caption = { id: 8, text: "It's a wall.", seen: 300, labels: [], override: null };

interface Call { url: string; method: string; body: unknown; auth: string | undefined }

/** fetch by "METHOD url"; records every call. */
function routes(table: Record<string, (body: unknown) => Response>): Call[] {
  const calls: Call[] = [];
  vi.stubGlobal("fetch", vi.fn(async (url: string, init: RequestInit = {}) => {
    const method = init.method ?? "GET";
    const body = init.body ? JSON.parse(String(init.body)) : undefined;
    const headers = (init.headers ?? {}) as Record<string, string>;
    calls.push({ url, method, body, auth: headers.Authorization });
    const route = table[`${method} ${url}`];
    return route ? route(body) : jsonResponse({ detail: `no route ${method} ${url}` }, 404, "Not Found");
  }));
  return calls;
}

const VERSIONS = () => jsonResponse([promptVersion({ id: 3, version: 1 }), promptVersion({ id: 4, kind: "pair" })]);

describe("captionQuery", () => {
  it("leaves blank filters out and sends the run id only when it is a number", () => {
    const filters = { q: "  newt ", promptVersionId: 3, model: "", runId: "12", label: "" as const, parseStatus: "parse_failure" as const, sort: "text" as const };
    expect(captionQuery(filters, "c1")).toEqual({
      q: "newt", prompt_version_id: 3, model: undefined, run_id: 12, label: undefined,
      parse_status: "parse_failure", sort: "text", limit: 50, cursor: "c1",
    });
    expect(captionQuery({ ...filters, runId: "" }).run_id).toBeUndefined();
  });
});

describe("filtersFromParams", () => {
  it("reads a link's filters and ignores values the API would refuse", () => {
    const filters = filtersFromParams(new URLSearchParams("run_id=4&label=helpful&q=newt&sort=text"));
    expect(captionQuery(filters)).toMatchObject({ run_id: 4, label: "helpful", q: "newt", sort: "text" });
    const bad = filtersFromParams(new URLSearchParams("run_id=x&label=nope&prompt_version_id=-1&sort=z"));
    expect(captionQuery(bad)).toEqual(captionQuery(filtersFromParams(new URLSearchParams())));
  });
});

describe("captionParams", () => {
  it("writes the link filtersFromParams reads back, defaults left out", () => {
    const params = new URLSearchParams("run_id=4&label=unlabelled&q=newt&sort=text&model=SmolLM2&prompt_version_id=3");
    const filters = filtersFromParams(params);
    expect(filtersFromParams(new URLSearchParams(captionParams(filters)))).toEqual(filters);
    expect(captionParams(filtersFromParams(new URLSearchParams()))).toEqual({});
  });
});

describe("matchesLabelFilter", () => {
  it("says when an override moved a caption out of the filter the server chose it by", () => {
    const override = (value: number) => ({ ...newt, override: { id: 1, caption_id: 7, prompt_version_id: 3, value, author: "a", note: "", created_at: "" } });
    expect(matchesLabelFilter(override(0), "helpful")).toBe(false);
    expect(matchesLabelFilter(override(1), "helpful")).toBe(true);
    expect(matchesLabelFilter(override(1), "unlabelled")).toBe(false);
    expect(matchesLabelFilter(newt, "helpful")).toBe(true);
    expect(matchesLabelFilter(override(0), "")).toBe(true);
  });
});

describe("CaptionsPage", () => {
  it("searches, shows the raw answer as text, and overrides a label with a note", async () => {
    setAdminToken("secret");
    const overridden = { ...newt, override: { id: 9, caption_id: 7, prompt_version_id: 3, value: 0, author: "ann", note: "no", created_at: "" } };
    const calls = routes({
      "GET /api/prompt-versions": VERSIONS,
      "GET /api/captions?sort=seen&limit=50": () => jsonResponse({ items: [wall, newt], next_cursor: null }),
      "GET /api/captions?q=newt&sort=seen&limit=50": () => jsonResponse({ items: [newt], next_cursor: null }),
      "POST /api/overrides": () => jsonResponse(overridden.override, 201),
      "GET /api/captions/7": () => jsonResponse(overridden),
    });
    const { container } = render(<CaptionsPage />);
    expect(await screen.findByText("It's a wall.")).toBeTruthy();
    // Pair versions have no labels to filter by.
    const scope = screen.getByLabelText("Prompt version");
    expect(within(scope).getAllByRole("option").map((o) => o.textContent)).toEqual(["all prompt versions", "default · label v1"]);

    fireEvent.change(screen.getByLabelText("Search captions"), { target: { value: "newt" } });
    fireEvent.click(screen.getByRole("button", { name: "Search" }));
    await vi.waitFor(() => expect(screen.getAllByTestId("caption-row")).toHaveLength(1));
    expect(screen.queryByText("It's a wall.")).toBeNull();

    fireEvent.click(screen.getByRole("button", { name: "You kill the newt!" }));
    const detail = screen.getByRole("article", { name: "Caption detail" });
    expect(within(detail).getByText(/<script>window.__x = 1<\/script>/).tagName).toBe("PRE");
    expect(container.querySelector("script")).toBeNull();

    fireEvent.click(within(detail).getByLabelText(/unhelpful \(BAR\)/));
    fireEvent.change(within(detail).getByLabelText("Override note"), { target: { value: "no" } });
    fireEvent.click(within(detail).getByRole("button", { name: "Save override" }));
    expect((await screen.findByRole("status")).textContent).toBe("Override #9 saved by ann.");
    const post = calls.find((c) => c.method === "POST")!;
    expect(post.body).toEqual({ caption_id: 7, prompt_version_id: 3, value: 0, note: "no" });
    expect(post.auth).toBe("Bearer secret");
    expect(screen.getByTestId("caption-row").textContent).toContain("override: unhelpful");
    expect(window.location.hash).toBe("#/captions?q=newt");
  });

  it("says what to do when the override is refused for want of a token", async () => {
    routes({
      "GET /api/prompt-versions": VERSIONS,
      "GET /api/captions?sort=seen&limit=50": () => jsonResponse({ items: [newt], next_cursor: null }),
      "POST /api/overrides": () => jsonResponse({ detail: "a valid API token is required" }, 401, "Unauthorized"),
    });
    render(<CaptionsPage />);
    fireEvent.click(await screen.findByRole("button", { name: "You kill the newt!" }));
    expect(screen.getByText(/Overrides need an admin token/)).toBeTruthy();
    fireEvent.click(screen.getByLabelText(/helpful \(FOO\)/));
    fireEvent.click(screen.getByRole("button", { name: "Save override" }));
    const alert = await screen.findByRole("alert");
    expect(alert.textContent).toContain("Admin token required");
    expect(alert.textContent).toContain("a valid API token is required");
  });

  it("shows loading, then the error of a failed page", async () => {
    routes({
      "GET /api/prompt-versions": VERSIONS,
      "GET /api/captions?sort=seen&limit=50": () => jsonResponse({ detail: "database locked" }, 503, "Service Unavailable"),
    });
    render(<CaptionsPage />);
    expect(screen.getByText("Loading captions…")).toBeTruthy();
    expect((await screen.findByRole("alert")).textContent).toContain("database locked");
  });
});
