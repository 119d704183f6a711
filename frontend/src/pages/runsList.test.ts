import { describe, expect, it } from "vitest";
import type { Run } from "../types";
import { etaSeconds, mergeRuns, parseView, progress, viewParams, viewQuery, withTag } from "./runsList";

function run(id: number, patch: Partial<Run> = {}): Run {
  return {
    id, group_id: 1, name: `r${id}`, task: "score", method: "retrieval", seed: 0, status: "running",
    scheduler: "local", scheduler_id: null, config: {}, prompt_version_id: 1, llm_url: null,
    llm_model: null, warm_start: false, env_steps: 0, created_at: "2026-01-01T00:00:00",
    started_at: null, finished_at: null, exit_code: null, exit_reason: null, tags: [], note: "",
    archived_at: null, summary: {}, labels: 0, fps: null, group_tags: [], label_failures: 0, last_label_at: null, ...patch,
  };
}

describe("mergeRuns", () => {
  it("replaces changed runs in place, keeping the server's order", () => {
    const { runs, stale } = mergeRuns([run(3), run(2), run(1)], [run(2, { env_steps: 500 })], {});
    expect(runs.map((r) => [r.id, r.env_steps])).toEqual([[3, 0], [2, 500], [1, 0]]);
    expect(stale).toBe(false);
  });

  it("drops a run that no longer matches the status filter", () => {
    const { runs } = mergeRuns([run(2), run(1)], [run(2, { status: "cancelled" })], { status: ["running"] });
    expect(runs.map((r) => r.id)).toEqual([1]);
  });

  it("asks for a refetch when a new matching run appears, not for one that does not match", () => {
    expect(mergeRuns([run(1)], [run(9)], {}).stale).toBe(true);
    expect(mergeRuns([run(1)], [run(9, { task: "oracle" })], { task: "score" }).stale).toBe(false);
  });
});

describe("the runs view", () => {
  it("round-trips through the URL, leaving the defaults out", () => {
    const plain = parseView(new URLSearchParams());
    expect(viewParams(plain)).toEqual({});
    const view = { ...plain, q: "tag:paper beta>0.1", sort: "reward_best" as const, order: "asc" as const, archived: "include" as const, columns: ["status", "note"] };
    const params = new URLSearchParams(viewParams(view));
    expect(parseView(params)).toEqual(view);
    expect(viewQuery(view)).toMatchObject({ q: "tag:paper beta>0.1", sort: "reward_best", order: "asc", archived: "include" });
  });

  it("keeps an ETA or % of target sort and those columns in the URL", () => {
    for (const sort of ["eta", "progress"] as const) {
      const view = { ...parseView(new URLSearchParams()), sort, order: "asc" as const, columns: ["eta", "progress"] };
      expect(viewParams(view)).toEqual({ sort, order: "asc", cols: "eta,progress" });
      expect(parseView(new URLSearchParams(viewParams(view)))).toEqual(view);
      expect(viewQuery(view)).toMatchObject({ sort, order: "asc" });
    }
  });

  it("ignores what it does not know", () => {
    const view = parseView(new URLSearchParams("sort=colour&status=bogus&cols=status,nope&archived=x"));
    expect([view.sort, view.status, view.columns, view.archived]).toEqual(["created", "", ["status"], "hide"]);
  });

  it("adds a clicked tag to the search once", () => {
    expect(withTag("", "paper")).toBe("tag:paper");
    expect(withTag("beta>0.1 tag:paper", "paper")).toBe("beta>0.1 tag:paper");
  });

  it("derives % of target steps and the ETA from the current FPS", () => {
    const r = run(1, { config: { steps: 1000 }, env_steps: 250, fps: 50 });
    expect(progress(r)).toBe(0.25);
    expect(etaSeconds(r)).toBe(15);
    expect(etaSeconds({ ...r, status: "succeeded" })).toBeNull();
    expect(progress(run(2))).toBeNull();
  });

  it("keeps archived runs out unless asked, and leaves a search's new runs to the server", () => {
    const archived = run(5, { archived_at: "2026-01-02T00:00:00" });
    expect(mergeRuns([run(1)], [archived], {}).stale).toBe(false);
    expect(mergeRuns([run(1)], [archived], { archived: "include" }).stale).toBe(true);
    expect(mergeRuns([run(5)], [archived], {}).runs).toEqual([]);
    expect(mergeRuns([run(1)], [run(9)], { q: "tag:paper" }).stale).toBe(false);
    expect(mergeRuns([run(1)], [run(1, { env_steps: 9 })], { q: "tag:paper" }).runs[0]?.env_steps).toBe(9);
  });

  it("counts the seed group's tags as the run's under a tag filter", () => {
    expect(mergeRuns([], [run(4, { group_tags: ["paper"] })], { tag: ["paper"] }).stale).toBe(true);
    expect(mergeRuns([], [run(4, { tags: ["other"] })], { tag: ["paper"] }).stale).toBe(false);
  });
});
