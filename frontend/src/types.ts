// Shapes of the backend's JSON (the pydantic schemas in backend/schemas/ are the source of truth).

export interface Health {
  status: string;
  version: string;
  database: string;
  /** The LLM server the annotators of launched runs talk to; null when none is configured. */
  llm_url: string | null;
  /** The LLM server asked now: busy means no answer in time (llama.cpp answers between requests). */
  llm: { state: "ok" | "busy" | "down"; models: string[]; detail: string } | null;
}

export interface Goal {
  id: number;
  name: string;
  description: string;
  created_at: string;
}

export interface GoalCreate {
  name: string;
  description: string;
}

export type PromptKind = "label" | "pair";

export interface PromptVersion {
  id: number;
  goal: string;
  kind: PromptKind;
  version: number;
  system_prompt: string;
  template: string;
  parser: string;
  parent_id: number | null;
  author: string;
  note: string;
  created_at: string;
  /** What launches of its goal and kind pin when they name no version (until another is promoted). */
  production: boolean;
}

/** An edit (parent_id) inherits what it leaves out; a first version names goal and kind. */
export interface PromptVersionCreate {
  parent_id?: number | null;
  goal?: string | null;
  kind?: PromptKind | null;
  template?: string | null;
  system_prompt?: string | null;
  note?: string;
}

export interface PromptDiff {
  version: PromptVersion;
  against: PromptVersion;
  same_goal: boolean;
  same_kind: boolean;
  /** difflib.unified_diff lines from `against` to `version`. */
  system_prompt_diff: string[];
  template_diff: string[];
}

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
export interface RunCreate {
  name?: string;
  task?: string;
  method?: string;
  goal?: string;
  prompt_version_id?: number | null;
  seeds?: number[];
  steps?: number;
  preset?: string;
  workers?: number | null;
  device?: "cpu" | "gpu";
  beta?: number | null;
  /** The paper's reward-free agent: the Score task with ext_coeff 0 (β: the sparse tasks'). */
  reward_free?: boolean;
  /** Extrinsic reward coefficient; left out, the task's (0.1 Score, 10 the sparse tasks). */
  ext_coeff?: number | null;
  eta?: number;
  threshold?: boolean;
  nu_quantile?: number;
  label_source?: LabelSource;
  llm_url?: string | null;
  llm_model?: string | null;
  /** Left out: what the run's LLM server serves well (Defaults.llm_mode for the backend's). */
  llm_mode?: LlmMode;
  /** Generate mode: the longest answer asked for (the trainer's default: 4096 tokens). */
  llm_max_tokens?: number;
  /** method motif: the reward model `oni motif train` wrote (a path on the trainer's host). */
  motif_model?: string;
  /** Sample Factory's own flags by name ({gamma: "0.995"}), checked by its parser at launch. */
  sf_args?: Record<string, string | number | boolean>;
  warm_start?: boolean;
  scheduler?: SchedulerName;
  max_episode_steps?: number | null;
}

export interface Run {
  id: number;
  group_id: number | null;
  name: string;
  task: string;
  method: string;
  seed: number;
  status: RunStatus;
  scheduler: SchedulerName;
  scheduler_id: string | null;
  config: Record<string, unknown>;
  prompt_version_id: number | null;
  llm_url: string | null;
  llm_model: string | null;
  warm_start: boolean;
  env_steps: number;
  created_at: string;
  started_at: string | null;
  finished_at: string | null;
  exit_code: number | null;
  exit_reason: string | null;
  tags: string[];
  note: string;
  archived_at: string | null;
  /** Per headline metric (reward, success, fps): the last value, its env step, the best. */
  summary: Partial<Record<"reward" | "success" | "fps", SummaryValue>>;
  /** LLM labels stored that parsed, and answers that gave none. */
  labels: number;
  label_failures: number;
  /** When the newest of them was made; null before the first. */
  last_label_at: string | null;
  fps: number | null;
  /** The seed group's tags: a tag search finds the run through them too. */
  group_tags: string[];
}

export interface SummaryValue {
  last: number;
  step: number;
  best: number;
}

/** One keyset page, as the captions' and the runs' list endpoints answer. */
export interface Page<T> {
  items: T[];
  next_cursor: string | null;
}

/** PATCH /api/runs/{id} (and /api/groups/{id}, without `archived`): fields left out are kept. */
export interface RunPatch {
  name?: string;
  tags?: string[];
  note?: string;
  archived?: boolean;
}

/** DELETE /api/runs/{id}: what was removed, and what became of the run's directory. */
export interface RunDeleted {
  run_id: number;
  rows: Record<string, number>;
  labels_kept: number;
  group_deleted: boolean;
  files: "deleted" | "kept" | "none";
  run_dir: string | null;
}

export interface RunDetail extends Run {
  /** The Slurm batch script, for Slurm runs. */
  script: string | null;
}

export interface RunGroup {
  id: number;
  name: string;
  config: Record<string, unknown>;
  created_at: string;
  tags: string[];
  note: string;
  run_ids: number[];
  statuses: Record<string, number>;
}

export interface RunsLaunched {
  group: RunGroup;
  runs: Run[];
}

export interface RunEvent {
  id: number;
  run_id: number | null;
  kind: string;
  message: string;
  payload: Record<string, unknown>;
  created_at: string;
}

export interface LogTail {
  run_id: number;
  path: string | null;
  lines: string[];
  truncated: boolean;
}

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
export interface Defaults {
  tasks: string[];
  methods: string[];
  presets: string[];
  schedulers: SchedulerName[];
  llm_modes: LlmMode[];
  /** The mode a run on the backend's LLM server gets by default, and why (shown by the field). */
  llm_mode: LlmMode;
  llm_mode_why: string;
  /** β per method, then per task (the paper's appendix A). */
  paper_beta: Record<string, Record<string, number>>;
  /** β per method for a reward-free run (Score with ext_coeff 0): the sparse tasks'. */
  paper_beta_reward_free: Record<string, number>;
  /** Extrinsic coefficient per task (0 for a reward-free run). */
  ext_coeff: Record<string, number>;
  eta: number;
  nu_quantile: number;
  steps: number;
  seeds: number[];
  task: string;
  method: string;
  preset: string;
  goal: string;
}

// ---- metrics ----------------------------------------------------------------------------------

export interface MetricSeries {
  key: string;
  /** Points stored for (run, key). */
  stored: number;
  /** Points in this response (buckets). */
  shown: number;
  env_step: number[];
  value: (number | null)[];
  min: (number | null)[];
  max: (number | null)[];
  /** Mean Unix time of each bucket, when asked for (wall_time=true). */
  wall_time?: number[] | null;
}

export interface RunMetrics {
  run_id: number;
  series: MetricSeries[];
}

export interface MetricKey {
  key: string;
  count: number;
}

/** Env steps; seconds since each run's first point; the clock (Unix seconds). */
export type Axis = "env_step" | "relative_time" | "wall_time";

/** 95% t interval of the mean, standard error, standard deviation, min–max, IQM + bootstrap. */
export type BandKind = "ci95" | "se" | "sd" | "minmax" | "iqm";

/** One value per run (final or best) summarised as the band is. */
export interface Stat {
  value: number | null;
  lo: number | null;
  hi: number | null;
}

export interface CompareRun {
  run_id: number;
  name: string;
  seed: number;
  status: RunStatus;
  /** Its points of the key; 0: it reported none. */
  stored: number;
  x_last: number | null;
  final: number | null;
  best: number | null;
  /** On the series' grid; null outside the run's own range. */
  y: (number | null)[];
  /** Its values of the fields in which the compared runs differ. */
  config: Record<string, unknown>;
}

export interface CompareSeries {
  label: string;
  run_ids: number[];
  /** Runs that have the key. */
  n: number;
  x: number[];
  /** The centre: the mean, or the interquartile mean with band "iqm". */
  mean: (number | null)[];
  lo: (number | null)[];
  hi: (number | null)[];
  /** Runs present at each x. */
  count: number[];
  final: Stat | null;
  best: Stat | null;
  runs: CompareRun[];
}

export interface Compare {
  key: string;
  axis: Axis;
  band: BandKind;
  by: string[];
  differing: string[];
  series: CompareSeries[];
  points_stored: number;
  points_shown: number;
}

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

export interface MetricPoint {
  key: string;
  env_step: number;
  wall_time: number;
  value: number;
}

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

export interface Label {
  id: number;
  prompt_version_id: number;
  model: string;
  value: number | null;
  parse_status: string;
  raw_response: string;
  latency_ms: number | null;
  run_id: number | null;
  created_at: string;
  /** generate or score; null for labels stored before the backend kept it. */
  mode: string | null;
  /** Why an answer gave no label (null for a label). */
  failure: string | null;
}

export interface Override {
  id: number;
  caption_id: number;
  prompt_version_id: number;
  value: number;
  author: string;
  note: string;
  created_at: string;
}

export interface OverrideCreate {
  caption_id: number;
  prompt_version_id: number;
  value: number;
  note?: string;
}

export interface OverrideQuery {
  caption_id?: number;
  prompt_version_id?: number;
  limit?: number;
}

export interface Caption {
  id: number;
  text: string;
  seen: number;
  labels: Label[];
  override: Override | null;
}

export interface CaptionPage {
  items: Caption[];
  next_cursor: string | null;
}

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

export interface LabelChange {
  model: string;
  label: Label;
  against_label: Label;
}

export interface ChangedCaption {
  id: number;
  text: string;
  seen: number;
  changes: LabelChange[];
}

export interface ChangedLabelsPage {
  items: ChangedCaption[];
  next_cursor: string | null;
}

export interface ChangedLabelsQuery {
  against: number;
  model?: string;
  limit?: number;
  cursor?: string;
}

// ---- tokens -----------------------------------------------------------------------------------

export type Role = "admin" | "automation";

export interface TokenCreated {
  id: number;
  name: string;
  role: Role;
  token: string;
}

/** A token as listed: never its secret. */
export interface ApiToken {
  id: number;
  name: string;
  role: Role | "run";
  run_id: number | null;
  created_at: string;
  revoked_at: string | null;
}

// ---- a run's files --------------------------------------------------------------------------

export interface RunFile {
  /** Relative to the run directory. */
  path: string;
  size: number;
  modified: string;
  kind: "checkpoint" | "tensorboard" | "records" | "log" | "config" | "other";
}

export interface RunFiles {
  run_id: number;
  run_dir: string | null;
  /** The command that opens the run's TensorBoard summaries. */
  tensorboard: string | null;
  files: RunFile[];
  truncated: boolean;
}
