// One line on a running run's page when its LLM has given no label for a while, saying why as far
// as the annotator's own counters tell (trainer/annotator/annotator.py, snapshot: the
// oni_annotator_* keys): a dead server, failing requests, a growing queue, slow generate mode.
import { parseTime } from "../components/format";
import type { MetricSeries, Run } from "../types";
import { latestValue } from "../plots/rewardModel";

/** Minutes without a label before the page says so. */
export const STALL_MINUTES = 3;

/** Keys the line reads beyond those the panels draw. */
export const STALL_KEYS = [
  "oni_annotator_sent", "oni_annotator_labelled", "oni_annotator_queue_size",
  "oni_annotator_server_failed_attempts", "oni_annotator_breaker_open", "oni_annotator_parse_failures",
] as const;

/** What to say, or null while labels come (or the run is not annotating with an LLM). */
export function labelStall(run: Run, series: Readonly<Record<string, MetricSeries | undefined>>, now: number): string | null {
  if (run.status !== "running" || run.config.label_source !== "llm") return null;
  const since = run.last_label_at ?? run.started_at;
  if (since === null) return null;
  const minutes = Math.floor((now - parseTime(since)) / 60_000);
  if (minutes < STALL_MINUTES) return null;
  const latest = (key: (typeof STALL_KEYS)[number]) => latestValue(series[key]);
  const why: string[] = [];
  if (latest("oni_annotator_breaker_open")) why.push("the LLM server stopped answering (the annotator's circuit breaker is open)");
  const failed = latest("oni_annotator_server_failed_attempts");
  if (failed) why.push(`${failed.toLocaleString("en-US")} requests to it failed`);
  const queued = latest("oni_annotator_queue_size");
  if (queued) why.push(`${queued.toLocaleString("en-US")} captions wait in the annotator's queue`);
  const parseFailures = latest("oni_annotator_parse_failures");
  if (parseFailures) why.push(`${parseFailures.toLocaleString("en-US")} answers gave no label (see the raw answers in Captions)`);
  if (run.config.llm_mode === "generate") {
    why.push("generate mode writes a reasoning before each label: on a CPU server, score mode keeps up");
  }
  if (latest("oni_annotator_sent") === undefined) why.push("the annotator has reported nothing yet");
  const what = run.last_label_at === null ? "No label yet" : "No new label";
  return `${what} for ${minutes} min${why.length ? `: ${why.join("; ")}` : ""}.`;
}
