import { useEffect, useState, type FormEvent } from "react";
import { ApiError, errorMessage, fetchDefaults, fetchGoals, fetchHealth, fetchPromptVersions, fieldErrors, launchRuns } from "../api";
import { useAdminToken } from "../auth";
import ErrorBanner from "../components/ErrorBanner";
import Field from "../components/Field";
import Loading from "../components/Loading";
import { href, navigate, runHref } from "../components/route";
import type { Defaults, LaunchOption } from "../types";
import { useApi } from "../useApi";
import {
  allowsRewardFree, defaultName, extCoeff, initialForm, isEnvOption, optionsFor, paperBeta, promptKindFor, toRequest,
  updateForm,
  type LaunchForm,
} from "./launchForm";

export default function LaunchPage() {
  const defaults = useApi("defaults", fetchDefaults);
  return (
    <section className="launch-page">
      <h2>Launch runs</h2>
      <ErrorBanner message={defaults.error && `Could not load the launch defaults — ${defaults.error}`} />
      {defaults.loading && <Loading what="defaults" />}
      {defaults.data && <LaunchFormView defaults={defaults.data} />}
    </section>
  );
}

function LaunchFormView({ defaults }: { defaults: Defaults }) {
  const [form, setForm] = useState<LaunchForm>(() => initialForm(defaults));
  const [errors, setErrors] = useState<Record<string, string>>({});
  const [failure, setFailure] = useState<string | null>(null);
  const [submitting, setSubmitting] = useState(false);
  const token = useAdminToken();
  const goals = useApi("goals", fetchGoals);
  const health = useApi("health", fetchHealth);
  const kind = promptKindFor(defaults, form.method);
  const versions = useApi(`${form.goal}/${kind}`, (signal) => fetchPromptVersions(form.goal, signal, kind));

  // A goal that no longer exists (or the default one, before goals arrive) falls back to the first.
  useEffect(() => {
    if (goals.data?.length && !goals.data.some((g) => g.name === form.goal)) {
      setForm((f) => updateForm(defaults, f, { goal: goals.data?.[0].name ?? f.goal }));
    }
  }, [goals.data, form.goal, defaults]);

  const set = (patch: Partial<LaunchForm>) => setForm((f) => updateForm(defaults, f, patch));
  const paper = paperBeta(defaults, form.method, form.task, form.rewardFree);
  const ext = extCoeff(defaults, form);
  const setting = form.rewardFree ? "reward-free" : form.task;
  const modes = defaults.method_specs[form.method]?.llm_modes ?? defaults.llm_modes;

  const submit = async (e: FormEvent) => {
    e.preventDefault();
    setFailure(null);
    const { body, errors: local } = toRequest(defaults, form);
    setErrors(local);
    if (Object.keys(local).length) return;
    setSubmitting(true);
    try {
      const launched = await launchRuns(body);
      const first = launched.runs[0];
      navigate(launched.runs.length === 1 && first ? runHref(first.id) : href("runs"));
    } catch (err) {
      const byField = fieldErrors(err);
      setErrors(byField);
      const general = byField[""];
      const unplaced = Object.keys(byField).filter((k) => k && !FIELDS.has(k) && !defaults.options.some((o) => o.name === k));
      if (!(err instanceof ApiError) || err.isAuth || !err.issues.length) setFailure(`Launch failed — ${errorMessage(err)}`);
      else if (general || unplaced.length) {
        setFailure(`Launch refused — ${[general, ...unplaced.map((k) => `${k}: ${byField[k]}`)].filter(Boolean).join("; ")}`);
      }
    } finally {
      setSubmitting(false);
    }
  };

  const input = (id: keyof LaunchForm & string, apiField: string, props: Record<string, unknown> = {}) => (
    <input
      id={id}
      name={apiField}
      value={String(form[id])}
      aria-invalid={Boolean(errors[apiField])}
      aria-describedby={errors[apiField] ? `${id}-error` : undefined}
      onChange={(e) => set({ [id]: e.target.value } as Partial<LaunchForm>)}
      {...props}
    />
  );

  const optionFields = (env: boolean) =>
    optionsFor(defaults, form.method)
      .filter((option) => isEnvOption(defaults, option) === env)
      .map((option) => (
        <OptionField
          key={option.name} option={option} value={form.options[option.name]} error={errors[option.name]}
          onChange={(value) => set({ options: { ...form.options, [option.name]: value } })}
        />
      ));

  return (
    <form className="form" onSubmit={(e) => void submit(e)} noValidate>
      {!token && <p className="notice small">Launching needs an admin token: enter it at the top right.</p>}
      <ErrorBanner message={failure} />
      <fieldset>
        <legend>Experiment</legend>
        <div className="form-grid">
          <Field id="task" label="Task" error={errors.task}>
            <select id="task" value={form.task} onChange={(e) => set({ task: e.target.value })}>
              {defaults.tasks.map((t) => <option key={t}>{t}</option>)}
            </select>
          </Field>
          <Field id="method" label="Method" error={errors.method}>
            <select id="method" value={form.method} onChange={(e) => set({ method: e.target.value })}>
              {defaults.methods.map((m) => <option key={m}>{m}</option>)}
            </select>
          </Field>
          <Field
            id="rewardFree"
            label="Reward-free (extrinsic coefficient 0)"
            error={errors.reward_free ?? errors.ext_coeff}
            hint={
              !allowsRewardFree(form.task)
                ? `score only; extrinsic coefficient ${ext ?? "—"} (${form.task}'s)`
                : form.rewardFree
                  ? "the paper's reward-free agent: score's reward weighted 0"
                  : `extrinsic coefficient ${ext ?? "—"} (score's)`
            }
          >
            <input
              id="rewardFree"
              type="checkbox"
              checked={form.rewardFree}
              disabled={!allowsRewardFree(form.task)}
              onChange={(e) => set({ rewardFree: e.target.checked })}
            />
          </Field>
          <Field id="name" label="Name" error={errors.name} hint={`default: ${defaultName(form)}`}>
            {input("name", "name", { placeholder: defaultName(form), maxLength: 100 })}
          </Field>
          <Field id="steps" label="Env steps" error={errors.steps}>
            {input("steps", "steps", { inputMode: "numeric" })}
          </Field>
          <Field id="seeds" label="Seeds" error={errors.seeds} hint="one run per seed, e.g. 0, 1, 2">
            {input("seeds", "seeds")}
          </Field>
          <Field id="preset" label="Network preset" error={errors.preset}>
            <select id="preset" value={form.preset} onChange={(e) => set({ preset: e.target.value })}>
              {defaults.presets.map((p) => <option key={p}>{p}</option>)}
            </select>
          </Field>
          {optionFields(true)}
        </div>
      </fieldset>
      <fieldset>
        <legend>Intrinsic reward</legend>
        <div className="form-grid">
          <Field
            id="beta"
            label="β (intrinsic reward scale)"
            error={errors.beta}
            hint={
              <>
                paper: {paper ?? "—"} for {form.method} on {setting}
                {form.betaEdited && paper !== null && (
                  <button type="button" className="link-button" onClick={() => setForm({ ...form, beta: String(paper), betaEdited: false })}>
                    reset
                  </button>
                )}
              </>
            }
          >
            {input("beta", "beta", { inputMode: "decimal" })}
          </Field>
          {optionFields(false)}
          <Field id="goal" label="Goal" error={errors.goal}>
            <select id="goal" value={form.goal} onChange={(e) => set({ goal: e.target.value })}>
              {!goals.data?.some((g) => g.name === form.goal) && <option>{form.goal}</option>}
              {goals.data?.map((g) => <option key={g.id}>{g.name}</option>)}
            </select>
          </Field>
          <Field id="promptVersionId" label={`Prompt version (${kind})`} error={errors.prompt_version_id} hint={versions.error ? `could not load versions — ${versions.error}` : undefined}>
            <select id="promptVersionId" value={form.promptVersionId} onChange={(e) => set({ promptVersionId: e.target.value })}>
              <option value="">production{(() => { const p = versions.data?.find((v) => v.production); return p ? ` (v${p.version})` : ""; })()}</option>
              {versions.data?.map((v) => (
                <option key={v.id} value={v.id}>
                  v{v.version} (#{v.id}){v.production ? " · production" : ""}{v.note ? ` — ${v.note}` : ""}
                </option>
              ))}
            </select>
          </Field>
          <Field id="warmStart" label="Warm start" error={errors.warm_start} hint="start from stored labels of this prompt and model (off reproduces the paper)">
            <input id="warmStart" type="checkbox" checked={form.warmStart} onChange={(e) => set({ warmStart: e.target.checked })} />
          </Field>
        </div>
      </fieldset>
      <fieldset>
        <legend>Where it runs</legend>
        <div className="form-grid">
          <Field id="scheduler" label="Scheduler" error={errors.scheduler}>
            <select id="scheduler" value={form.scheduler} onChange={(e) => set({ scheduler: e.target.value })}>
              {defaults.schedulers.map((s) => <option key={s}>{s}</option>)}
            </select>
          </Field>
          <Field id="llmUrl" label="LLM endpoint" error={errors.llm_url} hint={`default: ${health.data?.llm_url ?? "the backend's LLM server"}`}>
            {input("llmUrl", "llm_url", { placeholder: health.data?.llm_url ?? "http://host:8000/v1", type: "url" })}
          </Field>
          <Field id="llmModel" label="LLM model" error={errors.llm_model} hint="default: the backend's">
            {input("llmModel", "llm_model")}
          </Field>
          <Field
            id="llmMode" label="Annotation mode" error={errors.llm_mode}
            hint={modes.length < defaults.llm_modes.length ? `${form.method}: ${modes.join(" or ")} (score mode rates one caption, not a pair)` : `default ${defaults.llm_mode}: ${defaults.llm_mode_why}`}
          >
            <select id="llmMode" value={form.llmMode} onChange={(e) => set({ llmMode: e.target.value })}>
              {defaults.llm_modes.map((m) => <option key={m} disabled={!modes.includes(m)}>{m}</option>)}
            </select>
          </Field>
          {form.method === "motif" && (
            <Field id="motifModel" label="Motif reward model" error={errors.motif_model} hint="the file `oni motif train` wrote, on the trainer's host">
              {input("motifModel", "motif_model", { placeholder: "/data/motif/score.pt" })}
            </Field>
          )}
          <Field id="sfFlags" label="Sample Factory flags" error={errors.sf_args} hint="any of its own, e.g. --with_wandb True --wandb_project oni --gamma 0.995">
            {input("sfFlags", "sf_args", { placeholder: "--with_wandb True" })}
          </Field>
          {form.llmMode === "generate" && (
            <Field id="llmMaxTokens" label="Longest answer (tokens)" error={errors.llm_max_tokens} hint="default 4096, the paper's; fewer keeps a CPU server up with the agent">
              {input("llmMaxTokens", "llm_max_tokens", { inputMode: "numeric", placeholder: "4096" })}
            </Field>
          )}
        </div>
      </fieldset>
      <div className="form-actions">
        <button type="submit" className="primary" disabled={submitting}>
          {submitting ? "Launching…" : "Launch"}
        </button>
      </div>
    </form>
  );
}

/** A trainer option's field, rendered from its declaration: a checkbox, a select of its choices, or
 * a number (blank: the trainer's default). */
function OptionField({ option, value, error, onChange }: {
  option: LaunchOption; value: string | boolean | undefined; error?: string; onChange: (value: string | boolean) => void;
}) {
  const id = `option-${option.name}`;
  const fallback = option.default === null ? "the trainer's" : String(option.default);
  const hint = `${option.help}; default ${fallback}`;
  const described = { "aria-invalid": Boolean(error), "aria-describedby": error ? `${id}-error` : undefined };
  return (
    <Field id={id} label={option.title} error={error} hint={hint}>
      {option.type === "bool" ? (
        <input id={id} name={option.name} type="checkbox" checked={value === true} onChange={(e) => onChange(e.target.checked)} {...described} />
      ) : option.choices ? (
        <select id={id} name={option.name} value={String(value ?? "")} onChange={(e) => onChange(e.target.value)} {...described}>
          {option.choices.map((c) => <option key={c}>{c}</option>)}
        </select>
      ) : (
        <input
          id={id} name={option.name} value={String(value ?? "")} inputMode={option.type === "int" ? "numeric" : "decimal"}
          placeholder={option.default === null ? "" : String(option.default)} onChange={(e) => onChange(e.target.value)} {...described}
        />
      )}
    </Field>
  );
}

// Body fields the form shows errors next to (besides the trainer options'); others go to the banner.
const FIELDS = new Set([
  "task", "method", "reward_free", "ext_coeff", "name", "steps", "seeds", "preset", "beta", "goal",
  "prompt_version_id", "warm_start", "scheduler", "llm_url", "llm_model", "llm_mode", "llm_max_tokens", "sf_args", "motif_model",
]);
