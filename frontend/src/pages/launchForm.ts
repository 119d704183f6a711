// The launch form's state and its translation to POST /api/runs, kept apart from the page so the
// rules (paper defaults follow task, method and reward-free until edited; seeds parse) are testable.
import type { Defaults, LaunchOption, RunCreate } from "../types";

export interface LaunchForm {
  name: string;
  task: string;
  method: string;
  goal: string;
  /** "" = the goal's production prompt of the kind the method needs. */
  promptVersionId: string;
  /** The paper's reward-free agent: the Score task with extrinsic coefficient 0. */
  rewardFree: boolean;
  beta: string;
  /** False until the user edits β: until then it follows the paper's default for the setting. */
  betaEdited: boolean;
  /** The method's knobs (GET /api/defaults' options) by name: text as typed ("" = the trainer's
   * default), a checkbox's state, or a select's choice. */
  options: Record<string, string | boolean>;
  steps: string;
  seeds: string;
  preset: string;
  scheduler: string;
  llmUrl: string;
  llmModel: string;
  llmMode: string;
  /** False until the user picks a mode: until then it follows the server's (and the method's). */
  llmModeEdited: boolean;
  llmMaxTokens: string;
  sfFlags: string;
  motifModel: string;
  warmStart: boolean;
}

/** The paper's β for a method on a task, or on the reward-free agent (the sparse tasks'). */
export function paperBeta(defaults: Defaults, method: string, task: string, rewardFree = false): number | null {
  if (rewardFree) return defaults.paper_beta_reward_free[method] ?? null;
  return defaults.paper_beta[method]?.[task] ?? null;
}

/** Reward-free is a setting of the Score task: its environment reward weighted 0. */
export function allowsRewardFree(task: string): boolean {
  return task === "score";
}

/** The extrinsic coefficient a run of the form gets: 0 reward-free, else the task's. */
export function extCoeff(defaults: Defaults, form: Pick<LaunchForm, "task" | "rewardFree">): number | null {
  return form.rewardFree ? 0 : (defaults.ext_coeff[form.task] ?? null);
}

/** The default run name, as the backend makes it. */
export function defaultName(form: Pick<LaunchForm, "task" | "method" | "rewardFree">): string {
  return `${form.rewardFree ? "reward_free" : form.task}-${form.method}`;
}

export function initialForm(defaults: Defaults): LaunchForm {
  const beta = paperBeta(defaults, defaults.method, defaults.task);
  return {
    name: "", task: defaults.task, method: defaults.method, goal: defaults.goal, promptVersionId: "",
    rewardFree: false, beta: beta === null ? "" : String(beta), betaEdited: false,
    options: Object.fromEntries(defaults.options.map((o) => [o.name, initialValue(o)])), steps: String(defaults.steps),
    seeds: defaults.seeds.join(", "), preset: defaults.preset, scheduler: defaults.schedulers[0] ?? "local",
    llmUrl: "", llmModel: "", llmMode: defaults.llm_mode, llmModeEdited: false, llmMaxTokens: "", sfFlags: "", motifModel: "", warmStart: false,
  };
}

/** A checkbox starts at the trainer's default, a select at its default choice, text blank (the
 * trainer's default, shown as the placeholder). */
function initialValue(option: LaunchOption): string | boolean {
  if (option.type === "bool") return option.default === true;
  return option.choices ? String(option.default ?? option.choices[0] ?? "") : "";
}

/**
 * Apply one field change; a new task, method or reward-free choice resets β to the paper's unless
 * β was edited. A task other than Score turns reward-free off.
 */
export function updateForm(defaults: Defaults, form: LaunchForm, patch: Partial<LaunchForm>): LaunchForm {
  const next = { ...form, ...patch };
  if ("beta" in patch) next.betaEdited = true;
  if ("llmMode" in patch) next.llmModeEdited = true;
  if ("method" in patch && !next.llmModeEdited) next.llmMode = defaults.llm_mode;
  // A method's labels allow some modes only (ranking's pairs: generate): the form keeps to them.
  const modes = defaults.method_specs[next.method]?.llm_modes ?? [];
  if (modes.length && !modes.includes(next.llmMode)) next.llmMode = modes[0] ?? next.llmMode;
  if (!allowsRewardFree(next.task)) next.rewardFree = false;
  if (("task" in patch || "method" in patch || "rewardFree" in patch) && !next.betaEdited) {
    const beta = paperBeta(defaults, next.method, next.task, next.rewardFree);
    next.beta = beta === null ? "" : String(beta);
  }
  // The prompt kind depends on the method (pairs for ranking): a pinned version may no longer fit.
  if ("method" in patch || "goal" in patch) next.promptVersionId = "";
  return next;
}

/** The knobs a method's runs read (the registry's, via GET /api/defaults), in the form's order. */
export function optionsFor(defaults: Defaults, method: string): LaunchOption[] {
  return defaults.options.filter((o) => o.methods.includes(method));
}
/** An option every method reads is the env's (NetHack's clock), shown with the experiment. */
export function isEnvOption(defaults: Defaults, option: LaunchOption): boolean {
  return defaults.methods.every((m) => option.methods.includes(m));
}
export function promptKindFor(defaults: Defaults, method: string): "label" | "pair" {
  return defaults.method_specs[method]?.prompt_kind ?? "label";
}

/** "above 0", "at most 1": why a value is outside an option's bounds, or null. */
export function outOfBounds(option: LaunchOption, n: number): string | null {
  if (option.gt !== null && !(n > option.gt)) return `above ${option.gt}`;
  if (option.ge !== null && !(n >= option.ge)) return `at least ${option.ge}`;
  if (option.lt !== null && !(n < option.lt)) return `below ${option.lt}`;
  if (option.le !== null && !(n <= option.le)) return `at most ${option.le}`;
  return null;
}

/** The knobs' part of the request: what the method reads, blanks left to the trainer. */
function optionValues(defaults: Defaults, form: LaunchForm, errors: Record<string, string>): Record<string, number | string | boolean> {
  const values: Record<string, number | string | boolean> = {};
  for (const option of optionsFor(defaults, form.method)) {
    const value = form.options[option.name];
    if (typeof value === "boolean" || option.type === "str") {
      if (value !== undefined && value !== "") values[option.name] = value;
      continue;
    }
    const n = number(value ?? "", option.name, errors);
    if (n === undefined || errors[option.name]) continue;
    const why = option.type === "int" && !Number.isInteger(n) ? "a whole number" : outOfBounds(option, n);
    if (why) errors[option.name] = why;
    else values[option.name] = n;
  }
  return values;
}

/** "--gamma 0.995 --with_wandb=True" -> {gamma: "0.995", with_wandb: "True"}: Sample Factory's own
 * flags as the API's sf_args (its parser checks names and values at launch). */
export function parseSfFlags(text: string): Record<string, string> | string {
  const tokens = text.split(/\s+/).filter(Boolean);
  const flags: Record<string, string> = {};
  for (let i = 0; i < tokens.length; i++) {
    const match = /^--([A-Za-z][A-Za-z0-9_]*)(?:=(.*))?$/.exec(tokens[i] ?? "");
    if (!match) return `not a --flag: ${tokens[i]}`;
    const [, name = "", inline] = match;
    const next = tokens[i + 1];
    if (inline !== undefined) flags[name] = inline;
    else if (next !== undefined && !next.startsWith("--")) flags[name] = tokens[++i] ?? "";
    else return `give --${name} a value (Sample Factory's flags take one: --${name} True)`;
  }
  return flags;
}

/** "0, 1 2" -> [0, 1, 2]; a token that is not a whole number is an error at the field. */
export function parseSeeds(text: string): number[] | string {
  const parts = text.split(/[\s,]+/).filter(Boolean);
  if (parts.length === 0) return "give at least one seed";
  const seeds = parts.map(Number);
  const bad = parts.find((p, i) => !/^\d+$/.test(p) || !Number.isSafeInteger(seeds[i]));
  return bad === undefined ? seeds : `not a seed: ${bad}`;
}

function number(text: string, field: string, errors: Record<string, string>): number | undefined {
  if (text.trim() === "") return undefined;
  const n = Number(text);
  if (!Number.isFinite(n)) errors[field] = "not a number";
  return n;
}

/**
 * The request body, or the errors found before sending (named by the API's field names, so
 * local and server errors show at the same place). Blank optional fields are left out: the
 * backend then applies its own defaults.
 */
export function toRequest(defaults: Defaults, form: LaunchForm): { body: RunCreate; errors: Record<string, string> } {
  const errors: Record<string, string> = {};
  const seeds = parseSeeds(form.seeds);
  if (typeof seeds === "string") errors.seeds = seeds;
  const steps = number(form.steps, "steps", errors);
  if (steps === undefined) errors.steps = "required";
  else if (!errors.steps && !Number.isInteger(steps)) errors.steps = "a whole number of env steps";
  const body: RunCreate = {
    // The form's choices are the server's own lists (GET /api/defaults), so these narrow safely.
    task: form.task as RunCreate["task"], method: form.method as RunCreate["method"], goal: form.goal,
    preset: form.preset as RunCreate["preset"],
    scheduler: form.scheduler as RunCreate["scheduler"], llm_mode: form.llmMode as RunCreate["llm_mode"],
    warm_start: form.warmStart, seeds: typeof seeds === "string" ? [] : seeds, steps,
  };
  if (form.name.trim()) body.name = form.name.trim();
  if (form.promptVersionId) body.prompt_version_id = Number(form.promptVersionId);
  if (form.rewardFree) body.reward_free = true;
  const beta = number(form.beta, "beta", errors);
  if (beta !== undefined) body.beta = beta;
  Object.assign(body, optionValues(defaults, form, errors));
  if (form.llmUrl.trim()) body.llm_url = form.llmUrl.trim();
  if (form.llmModel.trim()) body.llm_model = form.llmModel.trim();
  if (form.llmMode === "generate") {
    const maxTokens = number(form.llmMaxTokens, "llm_max_tokens", errors);
    if (maxTokens !== undefined && !errors.llm_max_tokens && !Number.isInteger(maxTokens)) errors.llm_max_tokens = "a whole number of tokens";
    body.llm_max_tokens = maxTokens;
  }
  if (form.method === "motif") {
    if (form.motifModel.trim()) body.motif_model = form.motifModel.trim();
    else errors.motif_model = "required: the reward model `oni motif train` wrote";
  }
  const sf = parseSfFlags(form.sfFlags);
  if (typeof sf === "string") errors.sf_args = sf;
  else if (Object.keys(sf).length) body.sf_args = sf;
  for (const key of Object.keys(body) as (keyof RunCreate)[]) {
    if (body[key] === undefined) delete body[key];
  }
  return { body, errors };
}
