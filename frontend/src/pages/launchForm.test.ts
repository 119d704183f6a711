import { describe, expect, it } from "vitest";
import type { Defaults, LaunchOption } from "../types";
import { defaultName, extCoeff, initialForm, isEnvOption, optionsFor, parseSeeds, parseSfFlags, promptKindFor, toRequest, updateForm } from "./launchForm";

function option(name: string, type: LaunchOption["type"], fields: Partial<LaunchOption>): LaunchOption {
  return { name, type, default: null, title: name, help: "", choices: null, ge: null, gt: null, le: null, lt: null, methods: [], ...fields };
}
// As GET /api/defaults lists the trainer's launchable options (trainer/methods.py).
const options = [
  option("eta", "float", { default: 0.5, gt: 0, lt: 1, methods: ["classification"] }),
  option("threshold", "bool", { default: true, methods: ["classification"] }),
  option("nu_quantile", "float", { default: 0.5, gt: 0, lt: 1, methods: ["ranking", "motif"] }),
  option("rm_priority", "str", { default: "idle", choices: ["paper", "idle", "low", "normal"], methods: ["classification", "ranking"] }),
  option("label_subsample", "float", { default: 1, gt: 0, le: 1, methods: ["retrieval", "classification"] }),
  option("llm_concurrency", "int", { default: 2, ge: 1, le: 256, methods: ["retrieval", "classification", "ranking"] }),
  option("nethack_clock", "str", { default: "plain", choices: ["plain", "host"], methods: ["none", "retrieval", "classification", "ranking"] }),
];
const spec = (prompt_kind: "label" | "pair", llm_modes = ["generate", "score"]) => ({ name: "", feedback: null, prompt_kind, llm_modes, options: [] });

const defaults: Defaults = {
  tasks: ["score", "oracle"], methods: ["none", "retrieval", "classification", "ranking"],
  presets: ["cdgpt5", "small"], schedulers: ["local", "slurm"], llm_modes: ["generate", "score"],
  llm_mode: "score", llm_mode_why: "llama.cpp on a CPU",
  paper_beta: {
    none: { score: 0, oracle: 0 }, retrieval: { score: 0.1, oracle: 0.5 },
    classification: { score: 0.1, oracle: 0.4 }, ranking: { score: 0.05, oracle: 0.05 },
  },
  paper_beta_reward_free: { none: 0, retrieval: 0.5, classification: 0.4, ranking: 0.05 },
  ext_coeff: { score: 0.1, oracle: 10 },
  steps: 1_000_000, seeds: [0], task: "score", method: "retrieval", preset: "small", goal: "default",
  method_specs: {
    none: spec("label"), retrieval: spec("label"), classification: spec("label"), ranking: spec("pair", ["generate"]), motif: spec("pair"),
  },
  options,
};

describe("the launch form's paper defaults", () => {
  it("starts from the paper's β for the default method and task", () => {
    const form = initialForm(defaults);
    expect([form.method, form.task, form.beta]).toEqual(["retrieval", "score", "0.1"]);
    // Text knobs start blank (the trainer's default), a checkbox and a select at their defaults.
    expect(form.options).toEqual({ eta: "", threshold: true, nu_quantile: "", rm_priority: "idle", label_subsample: "", llm_concurrency: "", nethack_clock: "plain" });
  });

  it("follows task and method until β is edited, then keeps the edit", () => {
    let form = updateForm(defaults, initialForm(defaults), { task: "oracle" });
    expect(form.beta).toBe("0.5");
    form = updateForm(defaults, form, { method: "classification" });
    expect(form.beta).toBe("0.4");
    form = updateForm(defaults, form, { beta: "0.3" });
    form = updateForm(defaults, form, { task: "score" });
    expect(form.beta).toBe("0.3");
  });

  it("gives a reward-free run the sparse tasks' β and extrinsic coefficient 0", () => {
    let form = updateForm(defaults, initialForm(defaults), { method: "classification" });
    expect([form.beta, extCoeff(defaults, form), defaultName(form)]).toEqual(["0.1", 0.1, "score-classification"]);
    form = updateForm(defaults, form, { rewardFree: true });
    expect([form.beta, extCoeff(defaults, form), defaultName(form)]).toEqual(["0.4", 0, "reward_free-classification"]);
    form = updateForm(defaults, form, { method: "retrieval" });
    expect(form.beta).toBe("0.5");
    expect(toRequest(defaults, form).body).toMatchObject({ task: "score", reward_free: true, beta: 0.5 });
    form = updateForm(defaults, form, { rewardFree: false });
    expect(form.beta).toBe("0.1");
    expect(toRequest(defaults, form).body.reward_free).toBeUndefined();
  });

  it("keeps reward-free to the Score task", () => {
    const form = updateForm(defaults, updateForm(defaults, initialForm(defaults), { rewardFree: true }), { task: "oracle" });
    expect([form.rewardFree, form.beta, extCoeff(defaults, form)]).toEqual([false, "0.5", 10]);
  });

  it("forgets a pinned prompt version when the method changes (pair vs label prompts)", () => {
    const form = updateForm(defaults, { ...initialForm(defaults), promptVersionId: "4" }, { method: "ranking" });
    expect(form.promptVersionId).toBe("");
  });
});

describe("toRequest", () => {
  it("sends what the method reads and leaves blanks to the backend", () => {
    const { body, errors } = toRequest(defaults, { ...initialForm(defaults), seeds: "0, 1 2", steps: "20000" });
    expect(errors).toEqual({});
    expect(body).toEqual({
      task: "score", method: "retrieval", goal: "default", preset: "small", scheduler: "local",
      llm_mode: "score", warm_start: false, seeds: [0, 1, 2], steps: 20000, beta: 0.1, nethack_clock: "plain",
    });
    const ranking = updateForm(defaults, initialForm(defaults), { method: "ranking" });
    const sent = toRequest(defaults, { ...ranking, options: { ...ranking.options, nu_quantile: "0.7", eta: "0.2" } }).body;
    expect([sent.nu_quantile, sent.eta, sent.rm_priority, sent.threshold]).toEqual([0.7, undefined, "idle", undefined]);
  });

  it("starts from the mode the backend's server serves well; generate takes a token limit", () => {
    expect(initialForm(defaults).llmMode).toBe("score");
    const generate = { ...initialForm(defaults), llmMode: "generate", llmMaxTokens: "512" };
    expect(toRequest(defaults, generate).body).toMatchObject({ llm_mode: "generate", llm_max_tokens: 512 });
    expect(toRequest(defaults, { ...generate, llmMaxTokens: "" }).body.llm_max_tokens).toBeUndefined();
    expect(toRequest(defaults, { ...generate, llmMaxTokens: "5.5" }).errors).toEqual({ llm_max_tokens: "a whole number of tokens" });
    expect(toRequest(defaults, { ...generate, llmMode: "score" }).body.llm_max_tokens).toBeUndefined(); // score asks one token
  });

  it("sends the share of labels kept for the methods that learn from labels, and only those", () => {
    const retrieval = { ...initialForm(defaults), method: "retrieval" };
    const kept = { ...retrieval, options: { ...retrieval.options, label_subsample: "0.1" } };
    expect(toRequest(defaults, kept).body.label_subsample).toBe(0.1);
    expect(toRequest(defaults, retrieval).body.label_subsample).toBeUndefined();
    expect(toRequest(defaults, { ...kept, method: "ranking" }).body.label_subsample).toBeUndefined();
    expect(toRequest(defaults, { ...kept, options: { label_subsample: "a tenth" } }).errors.label_subsample).toBeDefined();
  });

  it("renders each method's knobs from the registry and checks them against their bounds", () => {
    expect(optionsFor(defaults, "classification").map((o) => o.name)).toEqual(["eta", "threshold", "rm_priority", "label_subsample", "llm_concurrency", "nethack_clock"]);
    // The env's options are every method's (`none` too) and go with the experiment, not the knobs.
    expect(optionsFor(defaults, "none").map((o) => o.name)).toEqual(["nethack_clock"]);
    expect(options.filter((o) => isEnvOption(defaults, o)).map((o) => o.name)).toEqual(["nethack_clock"]);
    expect([promptKindFor(defaults, "ranking"), promptKindFor(defaults, "motif"), promptKindFor(defaults, "retrieval")]).toEqual(["pair", "pair", "label"]);
    const form = updateForm(defaults, initialForm(defaults), { method: "classification" });
    const knobs = { ...form.options, threshold: false, rm_priority: "paper", llm_concurrency: "8", eta: "0.3" };
    expect(toRequest(defaults, { ...form, options: knobs }).body).toMatchObject({ threshold: false, rm_priority: "paper", llm_concurrency: 8, eta: 0.3 });
    const bad = { ...knobs, llm_concurrency: "0", eta: "1", label_subsample: "1.5" };
    expect(toRequest(defaults, { ...form, options: bad }).errors).toEqual({ llm_concurrency: "at least 1", eta: "below 1", label_subsample: "at most 1" });
    expect(toRequest(defaults, { ...form, options: { ...knobs, llm_concurrency: "2.5" } }).errors).toEqual({ llm_concurrency: "a whole number" });
  });

  it("asks ranking's pairs in generate mode, and follows the server's mode until the user picks one", () => {
    const ranking = updateForm(defaults, initialForm(defaults), { method: "ranking" });
    expect(ranking.llmMode).toBe("generate");
    expect(updateForm(defaults, ranking, { method: "retrieval" }).llmMode).toBe("score");
    const picked = updateForm(defaults, initialForm(defaults), { llmMode: "generate" });
    expect(updateForm(defaults, picked, { method: "classification" }).llmMode).toBe("generate");
    expect(updateForm(defaults, ranking, { llmMode: "score" }).llmMode).toBe("generate");
  });

  it("asks Motif for its reward model file", () => {
    const motif = updateForm(defaults, initialForm(defaults), { method: "motif" });
    expect(toRequest(defaults, motif).errors.motif_model).toMatch(/required/);
    expect(toRequest(defaults, { ...motif, motifModel: " /m/score.pt " }).body.motif_model).toBe("/m/score.pt");
    expect(toRequest(defaults, { ...initialForm(defaults), motifModel: "/m.pt" }).body.motif_model).toBeUndefined();
  });

  it("reads Sample Factory's flags as the API's sf_args", () => {
    expect(parseSfFlags(" --gamma 0.995  --with_wandb=True ")).toEqual({ gamma: "0.995", with_wandb: "True" });
    expect(parseSfFlags("")).toEqual({});
    expect(parseSfFlags("--with_wandb")).toMatch(/give --with_wandb a value/);
    expect(parseSfFlags("gamma 0.9")).toBe("not a --flag: gamma");
    const form = { ...initialForm(defaults), sfFlags: "--gamma 0.995" };
    expect(toRequest(defaults, form).body.sf_args).toEqual({ gamma: "0.995" });
    expect(toRequest(defaults, initialForm(defaults)).body.sf_args).toBeUndefined();
    expect(toRequest(defaults, { ...form, sfFlags: "-x" }).errors).toEqual({ sf_args: "not a --flag: -x" });
  });

  it("names the field at fault with the API's field names", () => {
    const { errors } = toRequest(defaults, { ...initialForm(defaults), seeds: "0, x", steps: "1e3.5", beta: "abc" });
    expect(errors).toEqual({ seeds: "not a seed: x", steps: "not a number", beta: "not a number" });
    expect(parseSeeds(" ")).toBe("give at least one seed");
  });
});
