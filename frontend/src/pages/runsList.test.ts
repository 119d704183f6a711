import { describe, expect, it } from "vitest";
import type { Run } from "../types";
import { mergeRuns } from "./runsList";

function run(id: number, patch: Partial<Run> = {}): Run {
  return {
    id, group_id: 1, name: `r${id}`, task: "score", method: "retrieval", seed: 0, status: "running",
    scheduler: "local", scheduler_id: null, config: {}, prompt_version_id: 1, llm_url: null,
    llm_model: null, warm_start: false, env_steps: 0, created_at: "2026-01-01T00:00:00",
    started_at: null, finished_at: null, exit_code: null, exit_reason: null, labels: 0, fps: null, ...patch,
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
