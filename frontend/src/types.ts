// Shapes of the backend's JSON: generated from its OpenAPI schema (src/generated/openapi.ts, from the
// pydantic schemas in backend/schemas/; `make api-types` regenerates it), under the names the
// dashboard uses, plus what only the dashboard needs.
import type { components } from "./generated/openapi";

type Schemas = components["schemas"];

export type Health = Schemas["Health"];

export type Goal = Schemas["GoalOut"];

export type GoalCreate = Schemas["GoalCreate"];

export type PromptKind = "label" | "pair";

export type PromptVersion = Schemas["PromptVersionOut"];

/** An edit (parent_id) inherits what it leaves out; a first version names goal and kind. */
export type PromptVersionCreate = Schemas["PromptVersionCreate"];

export type PromptDiff = Schemas["PromptDiff"];

// ---- runs -------------------------------------------------------------------------------------

export type RunStatus = "queued" | "starting" | "running" | "succeeded" | "failed" | "cancelled";
export const RUN_STATUSES: readonly RunStatus[] = [
  "queued", "starting", "running", "succeeded", "failed", "cancelled",
];
export const FINAL_STATUSES: ReadonlySet<RunStatus> = new Set(["succeeded", "failed", "cancelled"]);
export type SchedulerName = "local" | "slurm";
export type LabelSource = "llm" | "scripted" | "none";
export type LlmMode = "generate" | "score";

/** POST /api/runs: one config, trained once per seed (a seed group). */
export type RunCreate = Schemas["RunCreate"];

export type Run = Schemas["RunOut"];

export type SummaryValue = Schemas["SummaryValue"];

/** One keyset page, as the captions' and the runs' list endpoints answer. */
export interface Page<T> {
  items: T[];
  next_cursor: string | null;
}

/** PATCH /api/runs/{id} (and /api/groups/{id}, without `archived`): fields left out are kept. */
export type RunPatch = Schemas["RunPatch"];

/** DELETE /api/runs/{id}: what was removed, and what became of the run's directory. */
export type RunDeleted = Schemas["RunDeleted"];

export type RunDetail = Schemas["RunDetail"];

export type RunGroup = Schemas["RunGroupOut"];

export type RunsLaunched = Schemas["RunsLaunched"];

export type RunEvent = Schemas["EventOut"];

export type LogTail = Schemas["LogTail"];

export type RunSort =
  | "created" | "name" | "status" | "task" | "method" | "env_steps" | "progress"
  | "reward_last" | "reward_best" | "success_last" | "fps" | "eta";
export type ArchivedFilter = "hide" | "include" | "only";

export interface RunQuery {
  /** Search terms (name, tag:, task:, method:, status:, prompt:, model:, beta>0.1, ...). */
  q?: string;
  status?: RunStatus[];
  group_id?: number;
  task?: string;
  method?: string;
  tag?: string[];
  archived?: ArchivedFilter;
  sort?: RunSort;
  order?: "asc" | "desc";
  limit?: number;
  cursor?: string;
}

export interface GroupQuery {
  q?: string;
  limit?: number;
  cursor?: string;
}

/** GET /api/defaults: what the launch form offers and the paper's defaults. */
export type Defaults = Schemas["Defaults"];

// ---- metrics ----------------------------------------------------------------------------------

export type MetricSeries = Schemas["MetricSeries"];

export type RunMetrics = Schemas["RunMetrics"];

export type MetricKey = Schemas["MetricKey"];

/** Env steps; seconds since each run's first point; the clock (Unix seconds). */
export type Axis = "env_step" | "relative_time" | "wall_time";

/** 95% t interval of the mean, standard error, standard deviation, min–max, IQM + bootstrap. */
export type BandKind = "ci95" | "se" | "sd" | "minmax" | "iqm";

/** One value per run (final or best) summarised as the band is. */
export type Stat = Schemas["Stat"];

export type CompareRun = Schemas["CompareRun"];

export type CompareSeries = Schemas["CompareSeries"];

export type Compare = Schemas["Compare"];

export interface CompareQuery {
  key: string;
  runs?: number[];
  groups?: number[];
  axis?: Axis;
  grid?: number;
  smooth?: number;
  band?: BandKind;
  by?: string[];
  best?: "max" | "min";
}

// ---- live (SSE) -------------------------------------------------------------------------------

export type MetricPoint = Schemas["MetricPoint"];

export interface LabelPoint {
  id: number;
  caption_id: number;
  value: number | null;
  parse_status: string;
}

// ---- captions, labels, overrides --------------------------------------------------------------

export type LabelClass = "helpful" | "unhelpful" | "unlabelled";
export type ParseStatus = "ok" | "parse_failure";
export type CaptionSort = "seen" | "text";

export type Label = Schemas["LabelOut"];

export type Override = Schemas["OverrideOut"];

export type OverrideCreate = Schemas["OverrideIn"];

export interface OverrideQuery {
  caption_id?: number;
  prompt_version_id?: number;
  limit?: number;
}

export type Caption = Schemas["CaptionOut"];

export type CaptionPage = Schemas["CaptionPage"];

export interface CaptionQuery {
  q?: string;
  prompt_version_id?: number;
  model?: string;
  run_id?: number;
  label?: LabelClass;
  parse_status?: ParseStatus;
  sort?: CaptionSort;
  limit?: number;
  cursor?: string;
}

export type LabelChange = Schemas["LabelChange"];

export type ChangedCaption = Schemas["ChangedCaption"];

export type ChangedLabelsPage = Schemas["ChangedLabelsPage"];

export interface ChangedLabelsQuery {
  against: number;
  model?: string;
  limit?: number;
  cursor?: string;
}

// ---- tokens -----------------------------------------------------------------------------------

export type Role = "admin" | "automation";

export type TokenCreated = Schemas["TokenCreated"];

/** A token as listed: never its secret. */
export type ApiToken = Schemas["TokenOut"];

// ---- a run's files --------------------------------------------------------------------------

export type RunFile = Schemas["RunFileOut"];

export type RunFiles = Schemas["RunFiles"];
