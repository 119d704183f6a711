// Shapes of the backend's JSON: generated from its OpenAPI schema (src/generated/openapi.ts, from the
// pydantic schemas in backend/schemas/; `make api-types` regenerates it), under the names the
// dashboard uses, plus what only the dashboard needs.
import type { components, operations } from "./generated/openapi";

type Schemas = components["schemas"];
/** The query parameters of an endpoint, by its OpenAPI operation id. */
type Query<Op extends keyof operations> = NonNullable<operations[Op]["parameters"]["query"]>;

export type Health = Schemas["Health"];

export type Goal = Schemas["GoalOut"];

export type GoalCreate = Schemas["GoalCreate"];

export type PromptKind = Schemas["PromptVersionOut"]["kind"];

export type PromptVersion = Schemas["PromptVersionOut"];

/** An edit (parent_id) inherits what it leaves out; a first version names goal and kind. */
export type PromptVersionCreate = Schemas["PromptVersionCreate"];

export type PromptDiff = Schemas["PromptDiff"];

// ---- runs -------------------------------------------------------------------------------------

export type RunStatus = Schemas["RunOut"]["status"];
export const RUN_STATUSES: readonly RunStatus[] = [
  "queued", "starting", "running", "succeeded", "failed", "cancelled",
];
export const FINAL_STATUSES: ReadonlySet<RunStatus> = new Set(["succeeded", "failed", "cancelled"]);
export type SchedulerName = Schemas["RunOut"]["scheduler"];
export type LabelSource = NonNullable<Schemas["RunCreate"]["label_source"]>;
export type LlmMode = NonNullable<Schemas["RunCreate"]["llm_mode"]>;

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

export type RunSort = NonNullable<RunQuery["sort"]>;
export type ArchivedFilter = NonNullable<RunQuery["archived"]>;

export type RunQuery = Query<"list_runs_api_runs_get">;

export type GroupQuery = Query<"list_groups_api_groups_get">;

/** GET /api/defaults: what the launch form offers and the paper's defaults. */
export type Defaults = Schemas["Defaults"];
/** A trainer option a launch may set per run: the form renders a field of it from this. */
export type LaunchOption = Schemas["LaunchOption"];

// ---- metrics ----------------------------------------------------------------------------------

export type MetricSeries = Schemas["MetricSeries"];

export type RunMetrics = Schemas["RunMetrics"];

export type MetricKey = Schemas["MetricKey"];

/** Env steps; seconds since each run's first point; the clock (Unix seconds). */
export type Axis = NonNullable<CompareQuery["axis"]>;

/** 95% t interval of the mean, standard error, standard deviation, min–max, IQM + bootstrap. */
export type BandKind = NonNullable<CompareQuery["band"]>;

/** One value per run (final or best) summarised as the band is. */
export type Stat = Schemas["Stat"];

export type CompareRun = Schemas["CompareRun"];

export type CompareSeries = Schemas["CompareSeries"];

export type Compare = Schemas["Compare"];

export type CompareQuery = Query<"compare_api_compare_get">;

// ---- live (SSE) -------------------------------------------------------------------------------

export type MetricPoint = Schemas["MetricPoint"];

export interface LabelPoint {
  id: number;
  caption_id: number;
  value: number | null;
  parse_status: string;
}

// ---- captions, labels, overrides --------------------------------------------------------------

export type LabelClass = NonNullable<CaptionQuery["label"]>;
export type ParseStatus = NonNullable<CaptionQuery["parse_status"]>;
export type CaptionSort = NonNullable<CaptionQuery["sort"]>;

export type Label = Schemas["LabelOut"];

export type Override = Schemas["OverrideOut"];

export type OverrideCreate = Schemas["OverrideIn"];

export type OverrideQuery = Query<"list__api_overrides_get">;

export type Caption = Schemas["CaptionOut"];

export type CaptionPage = Schemas["CaptionPage"];

export type CaptionQuery = Query<"search_api_captions_get">;

export type LabelChange = Schemas["LabelChange"];

export type ChangedCaption = Schemas["ChangedCaption"];

export type ChangedLabelsPage = Schemas["ChangedLabelsPage"];

export type ChangedLabelsQuery = Query<"changed_api_prompt_versions__version_id__changed_labels_get">;

// ---- tokens -----------------------------------------------------------------------------------

export type Role = "admin" | "automation";

export type TokenCreated = Schemas["TokenCreated"];

/** A token as listed: never its secret. */
export type ApiToken = Schemas["TokenOut"];

// ---- a run's files --------------------------------------------------------------------------

export type RunFile = Schemas["RunFileOut"];

export type RunFiles = Schemas["RunFiles"];

export type EpisodeList = Schemas["EpisodeList"];

export type EpisodeSummary = Schemas["EpisodeSummary"];

export type EpisodeSteps = Schemas["EpisodeSteps"];

export type EpisodeFrames = Schemas["EpisodeFrames"];

export type EpisodeFrame = Schemas["Frame"];
