import { afterEach, describe, expect, it, vi } from "vitest";
import { cleanup, render, screen, within } from "@testing-library/react";
import type { Trace } from "plotly.js-dist-min";
import { jsonResponse } from "../testUtils";
import type { MetricSeries, RunDetail } from "../types";
import RunDetailPage from "./RunDetail";

// Plotly does not draw in jsdom: the page's traces are written out for the assertions instead.
vi.mock("../components/Plot", () => ({
  default: ({ traces, yRange, testId }: { traces: Trace[]; yRange?: readonly [number, number]; testId?: string }) => (
    <div
      data-testid={testId}
      data-names={traces.map((t) => t.name).join("|")}
      data-dashed={traces.filter((t) => t.line?.dash === "dash").map((t) => `${t.name}@${String(t.y[0])}`).join("|")}
      data-y-range={yRange?.join(",") ?? ""}
    />
  ),
}));

afterEach(cleanup);

const finished = (method: string): RunDetail => ({
  id: 9, group_id: null, name: `score-${method}`, task: "score", method, seed: 1, status: "succeeded",
  scheduler: "local", scheduler_id: null, config: {}, prompt_version_id: 1, llm_url: null, llm_model: null,
  warm_start: false, env_steps: 300000, created_at: "2026-01-01T00:00:00", started_at: "2026-01-01T00:00:00",
  finished_at: "2026-01-01T01:00:00", exit_code: 0, exit_reason: null, labels: 500, fps: 100, group_tags: [], label_failures: 0, last_label_at: null, script: null,
  tags: [], note: "", archived_at: null, summary: {},
});

/** A run page's backend: the run, its metric keys with the given newest values (two points each). */
function serve(run: RunDetail, latest: Record<string, number>) {
  const asked: string[][] = [];
  const fn = vi.fn(async (input: RequestInfo | URL) => {
    const url = new URL(typeof input === "string" ? input : input instanceof URL ? input.href : input.url, "http://x");
    const path = url.pathname;
    if (path === "/api/runs/9") return jsonResponse(run);
    if (path === "/api/runs/9/metric-keys") return jsonResponse(Object.keys(latest).map((key) => ({ key, count: 2 })));
    if (path === "/api/runs/9/metrics") {
      const keys = url.searchParams.getAll("key");
      asked.push(keys);
      const series: MetricSeries[] = keys.map((key) => ({
        key, wall_time: null, stored: 2, shown: 2, env_step: [100000, 300000], value: [0.5, latest[key]],
        min: [0.5, latest[key]], max: [0.5, latest[key]],
      }));
      return jsonResponse({ run_id: 9, series });
    }
    if (path === "/api/runs/9/events") return jsonResponse([]);
    if (path === "/api/runs/9/log") return jsonResponse({ run_id: 9, path: null, lines: [], truncated: false });
    if (path === "/api/captions") return jsonResponse({ items: [], next_cursor: null });
    return jsonResponse({ detail: `no mock for ${path}` }, 404, "Not Found");
  });
  vi.stubGlobal("fetch", fn);
  return asked;
}

const classifierKeys = {
  reward: 1, oni_rm_loss: 0.2, oni_rm_val_loss: 0.25, oni_rm_val_accuracy: 0.95, oni_rm_val_recall: 0,
  oni_rm_val_balanced_accuracy: 0.5, oni_rm_val_decided: 212, oni_rm_learned: 1, oni_rm_updates: 90,
};

describe("RunDetailPage: the reward model", () => {
  it("draws a ranking run's losses against ln 2 and its held-out accuracy, and says it learned", async () => {
    const asked = serve(finished("ranking"), {
      oni_rm_loss: 0.4, oni_rm_val_loss: 0.45, oni_rm_val_accuracy: 0.93, oni_rm_val_precision: 0.9,
      oni_rm_val_recall: 0.95, oni_rm_val_balanced_accuracy: 0.93, oni_rm_val_decided: 212, oni_rm_learned: 1,
    });
    render(<RunDetailPage runId={9} />);
    expect((await screen.findByTestId("rm-status")).textContent).toBe("reward model: learned (held-out accuracy 0.93 on 212 pairs)");
    const loss = screen.getByTestId("plot-rm_loss");
    expect(loss.dataset.names).toBe("training|validation|chance (ranking), ln 2");
    expect(loss.dataset.dashed).toBe(`chance (ranking), ln 2@${Math.LN2}`);
    const quality = screen.getByTestId("plot-rm_quality");
    expect(quality.dataset.names).toBe("held-out accuracy");
    expect(quality.dataset.yRange).toBe("0,1");
    expect(asked.flat()).toEqual(expect.arrayContaining(["oni_rm_val_loss", "oni_rm_learned", "oni_rm_val_decided"]));
  });

  it("says a ranking model at chance pays nothing yet", async () => {
    serve(finished("ranking"), { oni_rm_loss: 0.693, oni_rm_val_accuracy: 0.51, oni_rm_val_decided: 212, oni_rm_learned: 0 });
    render(<RunDetailPage runId={9} />);
    expect((await screen.findByTestId("rm-status")).textContent).toBe(
      "reward model: not better than chance yet — ranking pays no intrinsic reward until it is (held-out accuracy 0.51 on 212 pairs)",
    );
  });

  it("shows a classifier's precision, recall and balanced accuracy, and calls out zero recall", async () => {
    serve(finished("classification"), classifierKeys);
    render(<RunDetailPage runId={9} />);
    const status = await screen.findByTestId("rm-status");
    expect(status.textContent).toBe(
      "reward model: recall 0.00 on the positives: the model answers 'unhelpful' to all of them (held-out accuracy 0.95 on 212 captions)",
    );
    expect(status.className).toContain("error-text");
    expect(screen.getByTestId("plot-rm_loss").dataset.names).toBe("training|validation"); // ln 2 is not its chance
    expect(screen.getByTestId("plot-rm_quality").dataset.names).toBe("held-out accuracy|recall|balanced accuracy");
    const panel = screen.getByTestId("panel-rm_quality");
    expect(within(panel).getByText("Reward-model quality")).toBeTruthy();
  });

  it("asks for every curve and the status keys within the API's 20 keys a request, and says nothing without a reward model", async () => {
    const many = Object.fromEntries(
      ["reward", "success", "experience_level", "dungeon_level", "gold", "scout", "fps", "oni_annotator_labelled",
        "oni_annotator_queue_size", "oni_annotator_parse_failures", "oni_intrinsic_reward_mean", "oni_label_coverage",
        "oni_rm_val_precision", ...Object.keys(classifierKeys)].map((k) => [k, 1]),
    );
    const asked = serve(finished("retrieval"), many);
    render(<RunDetailPage runId={9} />);
    await screen.findByTestId("plot-rm_quality");
    expect(new Set(asked.flat()).size).toBe(20); // 18 curves of 14 panels, oni_rm_learned, oni_rm_val_decided
    expect(asked.flat()).not.toContain("oni_rm_updates");
    expect(asked.every((keys) => keys.length <= 20)).toBe(true);
    expect(screen.queryByTestId("rm-status")).toBeNull();
  });
});

describe("RunDetailPage: what the run trained with", () => {
  it("shows the resolved prompt version, β, mode, both label counts and the trainer's own failure", async () => {
    const failed: RunDetail = {
      ...finished("classification"), status: "failed", exit_code: 1, labels: 40, label_failures: 3,
      exit_reason: "ValueError: no such task: lava (exit code 1)",
      config: { beta: 0.4, ext_coeff: 0, llm_mode: "generate", llm_max_tokens: 512 },
    };
    serve(failed, { reward: 1 });
    render(<RunDetailPage runId={9} />);
    expect((await screen.findByTestId("detail-labels")).textContent).toBe("40 (+3 unparsed)");
    expect(screen.getByText("version 1")).toBeTruthy();
    expect(screen.getByText("0.4 / 0")).toBeTruthy();
    expect(screen.getByText("generate, ≤ 512 tokens")).toBeTruthy();
    expect(screen.getByTestId("exit-reason").textContent).toBe("ValueError: no such task: lava (exit code 1)");
  });
});
