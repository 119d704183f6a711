import { afterEach, describe, expect, it } from "vitest";
import { cleanup, fireEvent, render, screen, within } from "@testing-library/react";
import { setAdminToken } from "../auth";
import { jsonResponse, mockFetch } from "../testUtils";
import type { Run } from "../types";
import RunsPage from "./Runs";

afterEach(() => {
  cleanup();
  setAdminToken(null);
});

const running: Run = {
  id: 4, group_id: 2, name: "score-retrieval", task: "score", method: "retrieval", seed: 0,
  status: "running", scheduler: "local", scheduler_id: "1:2", config: {}, prompt_version_id: 1,
  llm_url: null, llm_model: null, warm_start: false, env_steps: 20000, created_at: "2026-01-01T00:00:00",
  started_at: "2026-01-01T00:00:00", finished_at: null, exit_code: null, exit_reason: null, labels: 7, fps: 180.4,
};
const defaults = { tasks: ["score"], methods: ["retrieval"] };

describe("RunsPage", () => {
  it("shows the error of a failed load", async () => {
    mockFetch({
      "/api/defaults": () => jsonResponse(defaults),
      "/api/runs?sort=created&order=desc": () => jsonResponse({ detail: "database locked" }, 503, "Service Unavailable"),
    });
    render(<RunsPage />);
    expect(screen.getByRole("status").textContent).toContain("Loading runs");
    expect((await screen.findByRole("alert")).textContent).toMatch(/Could not load runs.*503.*database locked/);
  });

  it("sends the admin token on cancel and says clearly when it is refused", async () => {
    setAdminToken("wrong-token");
    const fetchMock = mockFetch({
      "/api/defaults": () => jsonResponse(defaults),
      "/api/runs?sort=created&order=desc": () => jsonResponse([running]),
      "/api/runs/4/cancel": () => jsonResponse({ detail: "a valid API token is required" }, 401, "Unauthorized"),
    });
    render(<RunsPage />);
    const row = (await screen.findByText("#4 score-retrieval")).closest("tr") as HTMLElement;
    expect(within(row).getByText("20k")).toBeTruthy();
    fireEvent.click(within(row).getByRole("button", { name: "Cancel" }));
    const alert = await screen.findByRole("alert");
    expect(alert.textContent).toContain("Admin token required");
    const cancel = fetchMock.mock.calls.find(([url]) => url === "/api/runs/4/cancel") as unknown as [string, RequestInit];
    expect(cancel[1].method).toBe("POST");
    expect((cancel[1].headers as Record<string, string>).Authorization).toBe("Bearer wrong-token");
  });
});
