import { afterEach, describe, expect, it } from "vitest";
import { cleanup, fireEvent, render, screen, waitFor, within } from "@testing-library/react";
import { setAdminToken } from "../auth";
import { jsonResponse, mockFetch } from "../testUtils";
import type { Run } from "../types";
import RunsPage from "./Runs";

afterEach(() => {
  cleanup();
  setAdminToken(null);
  window.location.hash = "";
});

const running: Run = {
  id: 4, group_id: 2, name: "score-retrieval", task: "score", method: "retrieval", seed: 0,
  status: "running", scheduler: "local", scheduler_id: "1:2", config: { steps: 100000 }, prompt_version_id: 1,
  llm_url: null, llm_model: null, warm_start: false, env_steps: 20000, created_at: "2026-01-01T00:00:00",
  started_at: "2026-01-01T00:00:00", finished_at: null, exit_code: null, exit_reason: null,
  tags: ["paper"], note: "", archived_at: null,
  summary: { reward: { last: 1.5, step: 20000, best: 2.25 } }, labels: 7, fps: 180.4, group_tags: [], label_failures: 0, last_label_at: null,
};
const defaults = { tasks: ["score"], methods: ["retrieval"] };
const FIRST = "/api/runs?sort=created&order=desc&limit=100";

describe("RunsPage", () => {
  it("shows the error of a failed load", async () => {
    mockFetch({
      "/api/defaults": () => jsonResponse(defaults),
      [FIRST]: () => jsonResponse({ detail: "database locked" }, 503, "Service Unavailable"),
    });
    render(<RunsPage />);
    expect(screen.getByRole("status").textContent).toContain("Loading runs");
    expect((await screen.findByRole("alert")).textContent).toMatch(/Could not load runs.*503.*database locked/);
  });

  it("sends the admin token on cancel and says clearly when it is refused", async () => {
    setAdminToken("wrong-token");
    const fetchMock = mockFetch({
      "/api/defaults": () => jsonResponse(defaults),
      [FIRST]: () => jsonResponse({ items: [running], next_cursor: null }),
      "/api/runs/4/cancel": () => jsonResponse({ detail: "a valid API token is required" }, 401, "Unauthorized"),
    });
    render(<RunsPage />);
    const row = (await screen.findByText("#4 score-retrieval")).closest("tr") as HTMLElement;
    expect(within(row).getByText("20k")).toBeTruthy();
    fireEvent.click(within(row).getByRole("button", { name: "Cancel…" }));
    expect(fetchMock.mock.calls.some(([url]) => url === "/api/runs/4/cancel")).toBe(false); // asks first
    fireEvent.click(within(row).getByRole("button", { name: "Cancel run #4" }));
    const alert = await screen.findByRole("alert");
    expect(alert.textContent).toContain("Admin token required");
    const cancel = fetchMock.mock.calls.find(([url]) => url === "/api/runs/4/cancel") as unknown as [string, RequestInit];
    expect(cancel[1].method).toBe("POST");
    expect((cancel[1].headers as Record<string, string>).Authorization).toBe("Bearer wrong-token");
  });

  it("shows tags and summary metrics, and loads the next page from the cursor", async () => {
    const later = { ...running, id: 3, name: "older", tags: [], summary: {} };
    mockFetch({
      "/api/defaults": () => jsonResponse(defaults),
      [FIRST]: () => jsonResponse({ items: [running], next_cursor: "C1" }),
      [`${FIRST}&cursor=C1`]: () => jsonResponse({ items: [later], next_cursor: null }),
    });
    render(<RunsPage />);
    const row = (await screen.findByText("#4 score-retrieval")).closest("tr") as HTMLElement;
    expect(within(row).getByRole("button", { name: "paper" })).toBeTruthy();
    expect(row.querySelector('[data-col="reward_last"]')?.textContent).toBe("1.50");
    expect(row.querySelector('[data-col="progress"]')?.textContent).toBe("20%");
    // (100000 - 20000) steps at 180.4 steps/s
    expect(row.querySelector('[data-col="eta"]')?.textContent).toBe("7m 23s");
    fireEvent.click(screen.getByRole("button", { name: "Load more" }));
    expect(await screen.findByText("#3 older")).toBeTruthy();
    expect(screen.queryByRole("button", { name: "Load more" })).toBeNull();
  });

  it("shows the seed group's tags apart from the run's, and searches either", async () => {
    const grouped = { ...running, group_tags: ["sweep", "paper"] };
    mockFetch({
      "/api/defaults": () => jsonResponse(defaults),
      [FIRST]: () => jsonResponse({ items: [grouped], next_cursor: null }),
    });
    render(<RunsPage />);
    const row = (await screen.findByText("#4 score-retrieval")).closest("tr") as HTMLElement;
    const tags = within(row).getAllByRole("button").filter((b) => b.classList.contains("tag"));
    expect(tags.map((b) => [b.textContent, b.classList.contains("group-tag")])).toEqual([
      ["paper", false],
      ["sweep", true],
      ["paper", true],
    ]);
    expect(tags[1]?.title).toMatch(/seed group/);
    fireEvent.click(tags[1] as HTMLElement);
    await waitFor(() => expect(window.location.hash).toBe("#/runs?q=tag%3Asweep"));
  });

  it("sorts by ETA and % of target on the server, the sort and columns in the URL", async () => {
    const sorted = (sort: string, order: string) => `/api/runs?sort=${sort}&order=${order}&limit=100`;
    const page = () => jsonResponse({ items: [running], next_cursor: null });
    const fetchMock = mockFetch({
      "/api/defaults": () => jsonResponse(defaults),
      [FIRST]: page,
      [sorted("eta", "desc")]: page,
      [sorted("eta", "asc")]: page,
      [sorted("progress", "desc")]: page,
    });
    render(<RunsPage />);
    await screen.findByText("#4 score-retrieval");
    const fetched = () => fetchMock.mock.calls.map(([url]) => url);
    fireEvent.click(screen.getByRole("button", { name: "ETA" }));
    await waitFor(() => expect(window.location.hash).toBe("#/runs?sort=eta"));
    await waitFor(() => expect(fetched()).toContain(sorted("eta", "desc")));
    const eta = (await screen.findByRole("button", { name: "ETA ▼" })).closest("th") as HTMLElement;
    expect(eta.getAttribute("aria-sort")).toBe("descending");
    fireEvent.click(screen.getByRole("button", { name: "ETA ▼" }));
    await waitFor(() => expect(window.location.hash).toBe("#/runs?sort=eta&order=asc"));
    await waitFor(() => expect(fetched()).toContain(sorted("eta", "asc")));
    expect((await screen.findByRole("button", { name: "ETA ▲" })).closest("th")?.getAttribute("aria-sort")).toBe("ascending");
    fireEvent.click(screen.getByRole("button", { name: "% of target" }));
    await waitFor(() => expect(window.location.hash).toBe("#/runs?sort=progress"));
    await waitFor(() => expect(fetched()).toContain(sorted("progress", "desc")));
    // Both are columns to choose; hiding one names the rest in the URL.
    const picker = screen.getByTestId("column-picker");
    fireEvent.click(within(picker).getByRole("checkbox", { name: "ETA" }));
    await waitFor(() => expect(window.location.hash).toMatch(/^#\/runs\?sort=progress&cols=[^&]*progress/));
    expect(new URLSearchParams(window.location.hash.split("?")[1]).get("cols")?.split(",")).not.toContain("eta");
    await waitFor(() => expect(document.querySelector('[data-col="eta"]')).toBeNull());
    expect(document.querySelector('[data-col="progress"]')?.textContent).toBe("20%");
  });

  it("keeps the search in the URL and names a bad term", async () => {
    window.location.hash = "#/runs?q=colour%3Ared";
    mockFetch({
      "/api/defaults": () => jsonResponse(defaults),
      "/api/runs?q=colour%3Ared&sort=created&order=desc&limit=100": () =>
        jsonResponse({ detail: [{ loc: ["query", "q"], msg: "unknown field 'colour'", type: "value_error" }] }, 422, "Unprocessable Entity"),
    });
    render(<RunsPage />);
    expect((await screen.findByTestId("search-error")).textContent).toContain("unknown field 'colour'");
    const box = screen.getByRole("searchbox", { name: "Search runs" }) as HTMLInputElement;
    expect(box.value).toBe("colour:red");
    fireEvent.change(box, { target: { value: "tag:paper" } });
    fireEvent.submit(box.closest("form") as HTMLFormElement);
    await waitFor(() => expect(window.location.hash).toBe("#/runs?q=tag%3Apaper"));
  });
});
