import { describe, expect, it } from "vitest";
import type { MetricSeries, Run } from "../types";
import { labelStall } from "./labelStall";

const START = Date.parse("2026-12-17T10:00:00Z");
const run = (patch: Partial<Run> = {}): Run => ({
  id: 1, group_id: null, name: "r", task: "score", method: "retrieval", seed: 0, status: "running",
  scheduler: "local", scheduler_id: null, config: { label_source: "llm", llm_mode: "generate" },
  prompt_version_id: 1, llm_url: null, llm_model: null, warm_start: false, env_steps: 17000,
  created_at: "2026-12-17T10:00:00Z", started_at: "2026-12-17T10:00:00Z", finished_at: null, exit_code: null,
  exit_reason: null, tags: [], note: "", archived_at: null, summary: {}, labels: 0, label_failures: 0,
  last_label_at: null, fps: 100, group_tags: [], ...patch,
});
const latest = (values: Record<string, number>): Record<string, MetricSeries> =>
  Object.fromEntries(Object.entries(values).map(([key, v]) => [key, { key, wall_time: null, stored: 1, shown: 1, env_step: [1], value: [v], min: [v], max: [v] }]));

describe("labelStall", () => {
  it("says nothing while labels come, or for a run without an LLM", () => {
    expect(labelStall(run(), {}, START + 2 * 60_000)).toBeNull();
    expect(labelStall(run({ last_label_at: "2026-12-17T10:09:00Z" }), {}, START + 10 * 60_000)).toBeNull();
    expect(labelStall(run({ config: { label_source: "scripted" } }), {}, START + 60 * 60_000)).toBeNull();
    expect(labelStall(run({ status: "succeeded" }), {}, START + 60 * 60_000)).toBeNull();
  });

  it("names the new user's case: generate mode on a CPU server with a growing queue", () => {
    const said = labelStall(run(), latest({ oni_annotator_sent: 3, oni_annotator_queue_size: 700 }), START + 3 * 60_000 + 5_000);
    expect(said).toBe(
      "No label yet for 3 min: 700 captions wait in the annotator's queue; generate mode writes a reasoning " +
        "before each label: on a CPU server, score mode keeps up.",
    );
  });

  it("names a dead server and failed requests after labels stopped", () => {
    const stopped = run({ last_label_at: "2026-12-17T10:00:00Z", config: { label_source: "llm", llm_mode: "score" } });
    const series = latest({ oni_annotator_sent: 40, oni_annotator_breaker_open: 1, oni_annotator_server_failed_attempts: 12 });
    expect(labelStall(stopped, series, START + 7 * 60_000)).toBe(
      "No new label for 7 min: the LLM server stopped answering (the annotator's circuit breaker is open); 12 requests to it failed.",
    );
  });
});
