import { afterEach, describe, expect, it, vi } from "vitest";
import { act, cleanup, fireEvent, render, screen, within } from "@testing-library/react";
import App from "./App";
import { setAdminToken } from "./auth";
import { goals, health, promptVersion } from "./fixtures";
import { jsonResponse, mockFetch } from "./testUtils";

afterEach(() => {
  cleanup();
  window.location.hash = "";
  setAdminToken(null);
});

const defaultVersions = [
  promptVersion({ id: 3, kind: "label", version: 1, template: "Old: {caption}", production: true }),
  promptVersion({ id: 5, kind: "label", version: 2, template: "New: {caption}", production: false }),
  promptVersion({ id: 4, kind: "pair", version: 1, template: "A: {caption_a} B: {caption_b}" }),
];

describe("App", () => {
  it("shows backend health, goals, and the newest label template", async () => {
    mockFetch({
      "/api/health": () => jsonResponse(health),
      "/api/goals": () => jsonResponse(goals),
      "/api/prompt-versions?goal=default": () => jsonResponse(defaultVersions),
    });
    window.location.hash = "#/prompts";
    render(<App />);

    expect(await screen.findByText(/backend ok · sqlite/)).toBeTruthy();
    expect(screen.getByTestId("health").textContent).toContain("LLM http://127.0.0.1:8081/v1");
    expect(screen.getByTestId("health").textContent).not.toContain("(busy)");
    expect(await screen.findByText("Prefer agents that survive")).toBeTruthy();

    const template = await screen.findByTestId("template");
    expect(template.tagName).toBe("PRE");
    expect(template.textContent).toBe("New: {caption}");

    const labelGroup = screen.getByTestId("kind-label");
    const labelButtons = within(labelGroup).getAllByRole("button").map((b) => b.textContent ?? "");
    expect(labelButtons[0]).toMatch(/^v2/);
    expect(labelButtons[1]).toMatch(/^v1/);

    fireEvent.click(within(screen.getByTestId("kind-pair")).getByRole("button"));
    expect(screen.getByTestId("template").textContent).toBe("A: {caption_a} B: {caption_b}");
  });

  it("makes a saved version production only when asked, and says which one launches use", async () => {
    setAdminToken("oni_admin");
    let versions = defaultVersions;
    const fetchMock = mockFetch({
      "/api/health": () => jsonResponse(health),
      "/api/goals": () => jsonResponse(goals),
      "/api/prompt-versions?goal=default": () => jsonResponse(versions),
      "/api/prompt-versions/5/promote": () => {
        versions = versions.map((v) => ({ ...v, production: v.id === 5 || (v.kind === "pair" && v.production) }));
        return jsonResponse(versions[1]);
      },
    });
    window.location.hash = "#/prompts";
    render(<App />);
    expect((await screen.findByTestId("not-production")).textContent).toContain("do not use this version");
    const labelButtons = within(screen.getByTestId("kind-label")).getAllByRole("button");
    expect(labelButtons[1]?.textContent).toContain("production");
    fireEvent.click(screen.getByRole("button", { name: "Make production…" }));
    expect(fetchMock.mock.calls.some(([url]) => String(url).endsWith("/promote"))).toBe(false);
    fireEvent.click(screen.getByRole("button", { name: "Make v2 production" }));
    await vi.waitFor(() => expect(screen.queryByTestId("not-production")).toBeNull());
    const promote = fetchMock.mock.calls.find(([url]) => String(url).endsWith("/promote")) as unknown as [string, RequestInit];
    expect(promote[1].method).toBe("POST");
  });

  it("shows an error banner with status and detail when a request fails", async () => {
    mockFetch({
      "/api/health": () => jsonResponse(health),
      "/api/goals": () => jsonResponse({ detail: "database locked" }, 503, "Service Unavailable"),
    });
    window.location.hash = "#/prompts";
    render(<App />);
    const alert = await screen.findByRole("alert");
    expect(alert.textContent).toContain("503");
    expect(alert.textContent).toContain("database locked");
  });

  it("shows the health failure rather than swallowing it", async () => {
    mockFetch({
      "/api/health": () => {
        throw new TypeError("Failed to fetch");
      },
      "/api/goals": () => jsonResponse([]),
    });
    window.location.hash = "#/prompts";
    render(<App />);
    expect(await screen.findByText("backend unreachable")).toBeTruthy();
    expect((await screen.findByRole("alert")).textContent).toContain("Failed to fetch");
  });

  it("says when the LLM server is down, and marks the health bad", async () => {
    const llm = { state: "down" as const, models: [], detail: "connection refused" };
    mockFetch({ "/api/health": () => jsonResponse({ ...health, llm }), "/api/goals": () => jsonResponse([]) });
    window.location.hash = "#/prompts";
    render(<App />);
    const shown = await screen.findByText(/LLM http:\/\/127.0.0.1:8081\/v1 \(down\)/);
    expect(shown.className).toContain("health-bad");
  });

  it("routes by the location hash and marks the active tab", async () => {
    mockFetch({
      "/api/health": () => jsonResponse(health),
      "/api/goals": () => jsonResponse(goals),
      "/api/prompt-versions?goal=default": () => jsonResponse(defaultVersions),
    });
    window.location.hash = "#/prompts";
    render(<App />);
    expect(screen.getByRole("tab", { name: "Prompts" }).getAttribute("aria-selected")).toBe("true");
    await act(async () => {
      window.location.hash = "#/captions";
      window.dispatchEvent(new HashChangeEvent("hashchange"));
    });
    expect(screen.getByRole("tab", { name: "Captions" }).getAttribute("aria-selected")).toBe("true");
    expect(screen.getByRole("tab", { name: "Prompts" }).getAttribute("aria-selected")).toBe("false");
    await act(async () => {
      window.location.hash = "#/runs/7";
      window.dispatchEvent(new HashChangeEvent("hashchange"));
    });
    // A run's page lives under the Runs tab.
    expect(screen.getByRole("tab", { name: "Runs" }).getAttribute("aria-selected")).toBe("true");
  });
});
