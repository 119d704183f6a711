// The launch form's state and its translation to POST /api/runs, kept apart from the page so the
// rules (paper defaults follow task and method until edited; seeds parse) are testable.
import type { Defaults, RunCreate } from "../types";

export interface LaunchForm {
  name: string;
  task: string;
  method: string;
  goal: string;
  /** "" = the goal's newest prompt of the kind the method needs. */
  promptVersionId: string;
  beta: string;
  /** False until the user edits β: until then it follows the paper's default for task and method. */
  betaEdited: boolean;
  eta: string;
  nuQuantile: string;
  steps: string;
  seeds: string;
  preset: string;
  scheduler: string;
  llmUrl: string;
  llmModel: string;
  llmMode: string;
  warmStart: boolean;
}

export function paperBeta(defaults: Defaults, method: string, task: string): number | null {
  return defaults.paper_beta[method]?.[task] ?? null;
}

export function initialForm(defaults: Defaults): LaunchForm {
  const beta = paperBeta(defaults, defaults.method, defaults.task);
  return {
    name: "", task: defaults.task, method: defaults.method, goal: defaults.goal, promptVersionId: "",
    beta: beta === null ? "" : String(beta), betaEdited: false, eta: String(defaults.eta),
    nuQuantile: String(defaults.nu_quantile), steps: String(defaults.steps),
    seeds: defaults.seeds.join(", "), preset: defaults.preset, scheduler: defaults.schedulers[0] ?? "local",
    llmUrl: "", llmModel: "", llmMode: defaults.llm_modes[0] ?? "generate", warmStart: false,
  };
}

/** Apply one field change; a new task or method resets β to the paper's unless β was edited. */
export function updateForm(defaults: Defaults, form: LaunchForm, patch: Partial<LaunchForm>): LaunchForm {
  const next = { ...form, ...patch };
  if ("beta" in patch) next.betaEdited = true;
  if (("task" in patch || "method" in patch) && !next.betaEdited) {
    const beta = paperBeta(defaults, next.method, next.task);
    next.beta = beta === null ? "" : String(beta);
  }
  // The prompt kind depends on the method (pairs for ranking): a pinned version may no longer fit.
  if ("method" in patch || "goal" in patch) next.promptVersionId = "";
  return next;
}

/** Which knobs a method reads: η thresholds classification, ν the ranking model. */
export function usesEta(method: string): boolean {
  return method === "classification";
}
export function usesNu(method: string): boolean {
  return method === "ranking";
}
export function promptKindFor(method: string): "label" | "pair" {
  return method === "ranking" ? "pair" : "label";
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
export function toRequest(form: LaunchForm): { body: RunCreate; errors: Record<string, string> } {
  const errors: Record<string, string> = {};
  const seeds = parseSeeds(form.seeds);
  if (typeof seeds === "string") errors.seeds = seeds;
  const steps = number(form.steps, "steps", errors);
  if (steps === undefined) errors.steps = "required";
  else if (!errors.steps && !Number.isInteger(steps)) errors.steps = "a whole number of env steps";
  const body: RunCreate = {
    task: form.task, method: form.method, goal: form.goal, preset: form.preset,
    scheduler: form.scheduler as RunCreate["scheduler"], llm_mode: form.llmMode as RunCreate["llm_mode"],
    warm_start: form.warmStart, seeds: typeof seeds === "string" ? [] : seeds, steps,
  };
  if (form.name.trim()) body.name = form.name.trim();
  if (form.promptVersionId) body.prompt_version_id = Number(form.promptVersionId);
  const beta = number(form.beta, "beta", errors);
  if (beta !== undefined) body.beta = beta;
  if (usesEta(form.method)) body.eta = number(form.eta, "eta", errors);
  if (usesNu(form.method)) body.nu_quantile = number(form.nuQuantile, "nu_quantile", errors);
  if (form.llmUrl.trim()) body.llm_url = form.llmUrl.trim();
  if (form.llmModel.trim()) body.llm_model = form.llmModel.trim();
  for (const key of Object.keys(body) as (keyof RunCreate)[]) {
    if (body[key] === undefined) delete body[key];
  }
  return { body, errors };
}
