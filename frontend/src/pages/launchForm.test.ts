import { describe, expect, it } from "vitest";
import type { Defaults } from "../types";
import { defaultName, extCoeff, initialForm, parseSeeds, parseSfFlags, toRequest, updateForm } from "./launchForm";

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
  eta: 0.5, nu_quantile: 0.5, steps: 1_000_000, seeds: [0], task: "score", method: "retrieval",
  preset: "small", goal: "default", method_specs: {}, options: [],
};

describe("the launch form's paper defaults", () => {
  it("starts from the paper's β for the default method and task", () => {
    const form = initialForm(defaults);
    expect([form.method, form.task, form.beta, form.eta, form.nuQuantile]).toEqual(["retrieval", "score", "0.1", "0.5", "0.5"]);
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
    expect(toRequest(form).body).toMatchObject({ task: "score", reward_free: true, beta: 0.5 });
    form = updateForm(defaults, form, { rewardFree: false });
    expect(form.beta).toBe("0.1");
    expect(toRequest(form).body.reward_free).toBeUndefined();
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
    const { body, errors } = toRequest({ ...initialForm(defaults), seeds: "0, 1 2", steps: "20000" });
    expect(errors).toEqual({});
    expect(body).toEqual({
      task: "score", method: "retrieval", goal: "default", preset: "small", scheduler: "local",
      llm_mode: "score", warm_start: false, seeds: [0, 1, 2], steps: 20000, beta: 0.1,
    });
    const ranking = toRequest(updateForm(defaults, initialForm(defaults), { method: "ranking", nuQuantile: "0.7" }));
    expect(ranking.body.nu_quantile).toBe(0.7);
    expect(ranking.body.eta).toBeUndefined();
  });

  it("starts from the mode the backend's server serves well; generate takes a token limit", () => {
    expect(initialForm(defaults).llmMode).toBe("score");
    const generate = { ...initialForm(defaults), llmMode: "generate", llmMaxTokens: "512" };
    expect(toRequest(generate).body).toMatchObject({ llm_mode: "generate", llm_max_tokens: 512 });
    expect(toRequest({ ...generate, llmMaxTokens: "" }).body.llm_max_tokens).toBeUndefined();
    expect(toRequest({ ...generate, llmMaxTokens: "5.5" }).errors).toEqual({ llm_max_tokens: "a whole number of tokens" });
    expect(toRequest({ ...generate, llmMode: "score" }).body.llm_max_tokens).toBeUndefined(); // score asks one token
  });

  it("sends the share of labels kept for the methods that learn from labels, and only those", () => {
    const retrieval = { ...initialForm(defaults), method: "retrieval", labelSubsample: "0.1" };
    expect(toRequest(retrieval).body.label_subsample).toBe(0.1);
    expect(toRequest({ ...retrieval, labelSubsample: "" }).body.label_subsample).toBeUndefined();
    expect(toRequest({ ...retrieval, method: "ranking" }).body.label_subsample).toBeUndefined();
    expect(toRequest({ ...retrieval, labelSubsample: "a tenth" }).errors.label_subsample).toBeDefined();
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
    expect(toRequest(motif).errors.motif_model).toMatch(/required/);
    expect(toRequest({ ...motif, motifModel: " /m/score.pt " }).body.motif_model).toBe("/m/score.pt");
    expect(toRequest({ ...initialForm(defaults), motifModel: "/m.pt" }).body.motif_model).toBeUndefined();
  });

  it("reads Sample Factory's flags as the API's sf_args", () => {
    expect(parseSfFlags(" --gamma 0.995  --with_wandb=True ")).toEqual({ gamma: "0.995", with_wandb: "True" });
    expect(parseSfFlags("")).toEqual({});
    expect(parseSfFlags("--with_wandb")).toMatch(/give --with_wandb a value/);
    expect(parseSfFlags("gamma 0.9")).toBe("not a --flag: gamma");
    const form = { ...initialForm(defaults), sfFlags: "--gamma 0.995" };
    expect(toRequest(form).body.sf_args).toEqual({ gamma: "0.995" });
    expect(toRequest(initialForm(defaults)).body.sf_args).toBeUndefined();
    expect(toRequest({ ...form, sfFlags: "-x" }).errors).toEqual({ sf_args: "not a --flag: -x" });
  });

  it("names the field at fault with the API's field names", () => {
    const { errors } = toRequest({ ...initialForm(defaults), seeds: "0, x", steps: "1e3.5", beta: "abc" });
    expect(errors).toEqual({ seeds: "not a seed: x", steps: "not a number", beta: "not a number" });
    expect(parseSeeds(" ")).toBe("give at least one seed");
  });
});
