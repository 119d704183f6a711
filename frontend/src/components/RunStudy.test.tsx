import { afterEach, describe, expect, it, vi } from "vitest";
import { cleanup, fireEvent, render, screen, waitFor } from "@testing-library/react";
import { setAdminToken } from "../auth";
import { jsonResponse, mockFetch } from "../testUtils";
import type { Run } from "../types";
import RunStudy from "./RunStudy";
import { parseTags } from "./StudyNotes";

afterEach(() => {
  cleanup();
  setAdminToken(null);
});

const run: Run = {
  id: 7, group_id: null, name: "score-none", task: "score", method: "none", seed: 0, status: "succeeded",
  scheduler: "local", scheduler_id: null, config: {}, prompt_version_id: 1, llm_url: null, llm_model: null,
  warm_start: false, env_steps: 10, created_at: "2026-01-01T00:00:00", started_at: null, finished_at: null,
  exit_code: 0, exit_reason: null, tags: ["old"], note: "", archived_at: null, summary: {}, labels: 0, fps: null, group_tags: [], label_failures: 0, last_label_at: null,
};

describe("RunStudy", () => {
  it("reads tags as typed: commas or spaces, each once", () => {
    expect(parseTags(" paper, fig3  paper,,lr:1e-4 ")).toEqual(["paper", "fig3", "lr:1e-4"]);
  });

  it("saves name, tags and note with PATCH and shows a refused field", async () => {
    setAdminToken("t");
    let reply = jsonResponse({ detail: [{ loc: ["body", "tags", 0], msg: "String should match pattern", type: "x" }] }, 422, "Unprocessable Entity");
    const fetchMock = mockFetch({ "/api/runs/7": () => reply });
    const onChange = vi.fn();
    render(<RunStudy run={run} onChange={onChange} />);
    fireEvent.click(screen.getByRole("button", { name: "Edit run…" }));
    fireEvent.change(screen.getByLabelText("run name"), { target: { value: "baseline" } });
    fireEvent.change(screen.getByLabelText("run tags"), { target: { value: "paper, fig3" } });
    fireEvent.change(screen.getByLabelText("run note"), { target: { value: "β as in §A" } });
    fireEvent.click(screen.getByRole("button", { name: "Save" }));
    expect((await screen.findByRole("alert")).textContent).toContain("tags: String should match pattern");
    const [, init] = fetchMock.mock.calls[0] as unknown as [string, RequestInit];
    expect(init.method).toBe("PATCH");
    expect(JSON.parse(init.body as string)).toEqual({ name: "baseline", tags: ["paper", "fig3"], note: "β as in §A" });
    reply = jsonResponse({ ...run, name: "baseline", tags: ["paper", "fig3"], note: "β as in §A" });
    fireEvent.click(screen.getByRole("button", { name: "Save" }));
    await waitFor(() => expect(onChange).toHaveBeenCalledWith(expect.objectContaining({ name: "baseline" })));
  });

  it("asks before deleting and says what became of the rows and the files", async () => {
    setAdminToken("t");
    const deleted = {
      run_id: 7, rows: { metrics: 1200, events: 3, caption_stats: 0, runs: 1 }, labels_kept: 40,
      group_deleted: false, files: "kept", run_dir: "/data/runs/7",
    };
    const fetchMock = mockFetch({ "/api/runs/7?files=delete": () => jsonResponse(deleted) });
    render(<RunStudy run={run} onChange={() => undefined} />);
    fireEvent.click(screen.getByRole("button", { name: "Delete…" }));
    expect(fetchMock).not.toHaveBeenCalled();
    fireEvent.click(screen.getByLabelText("also delete its run directory"));
    fireEvent.click(screen.getByRole("button", { name: "Delete run #7" }));
    const text = (await screen.findByTestId("run-deleted")).textContent ?? "";
    expect(text).toContain("rows removed: 1,200 metrics, 3 events, 1 runs)");
    expect(text).toContain("its 40 labels were kept");
    expect(text).toContain("/data/runs/7 was left on disk");
    const [, init] = fetchMock.mock.calls[0] as unknown as [string, RequestInit];
    expect(init.method).toBe("DELETE");
  });
});
