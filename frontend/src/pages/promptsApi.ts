// Calls the shared client (api.ts) does not have: every prompt version at once, and trying a
// draft prompt against the configured LLM (POST /api/prompt-versions/try, nothing saved).
import { getJson, postJson } from "../api";
import type { LlmMode, PromptVersion } from "../types";

export function fetchAllPromptVersions(signal?: AbortSignal): Promise<PromptVersion[]> {
  return getJson<PromptVersion[]>("/api/prompt-versions", signal ? { signal } : {});
}

/** Make a version what launches of its goal and kind pin (an older one: a rollback). */
export function promoteVersion(id: number): Promise<PromptVersion> {
  return postJson<PromptVersion>(`/api/prompt-versions/${id}/promote`, undefined);
}

/** backend/schemas/prompts.py PromptTrialIn: `captions` or the `sample` most seen ones. */
export interface PromptTrialIn {
  goal: string;
  kind: "label";
  system_prompt: string;
  template: string;
  captions?: string[];
  sample?: number;
  mode?: LlmMode;
  max_tokens?: number;
  timeout_s?: number;
}

export type TrialStatus = "ok" | "parse_failure" | "rejected" | "no_answer";

export interface PromptTrialResult {
  caption: string;
  label: number | null;
  raw: string;
  parse_status: TrialStatus;
  latency_ms: number | null;
  seen: number | null;
  current_label: number | null;
  current_parse_status: string | null;
}

export interface PromptTrialOut {
  llm_url: string;
  model: string;
  mode: LlmMode;
  current_version_id: number | null;
  timed_out: boolean;
  /** The server was busy (a run annotating): the trial waited its turn. */
  server_busy: boolean;
  results: PromptTrialResult[];
}

export const MAX_TRIAL_CAPTIONS = 20;

export function tryPrompt(body: PromptTrialIn): Promise<PromptTrialOut> {
  return postJson<PromptTrialOut>("/api/prompt-versions/try", body);
}
