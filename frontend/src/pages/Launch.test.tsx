import { afterEach, describe, expect, it } from "vitest";
import { cleanup, fireEvent, render, screen, waitFor } from "@testing-library/react";
import { setAdminToken } from "../auth";
import { jsonResponse, mockFetch } from "../testUtils";
import type { Defaults } from "../types";
import LaunchPage from "./Launch";

afterEach(() => {
  cleanup();
  setAdminToken(null);
});

const defaults: Defaults = {
  tasks: ["score", "oracle"], methods: ["retrieval", "classification"], presets: ["small"],
  schedulers: ["local"], llm_modes: ["generate"], llm_mode: "generate", llm_mode_why: "the paper's",
  paper_beta: { retrieval: { score: 0.1, oracle: 0.5 }, classification: { score: 0.1, oracle: 0.4 } },
  paper_beta_reward_free: { retrieval: 0.5, classification: 0.4 },
  ext_coeff: { score: 0.1, oracle: 10 },
  steps: 1_000_000, seeds: [0], task: "score", method: "retrieval", preset: "small", goal: "default",
  method_specs: {
    retrieval: { name: "retrieval", feedback: "labels", prompt_kind: "label", llm_modes: ["generate"], options: [] },
    classification: { name: "classification", feedback: "labels", prompt_kind: "label", llm_modes: ["generate"], options: [] },
  },
  options: [
    { name: "eta", type: "float", default: 0.5, title: "η (classification threshold)", help: "classification threshold", choices: null,
      ge: null, gt: 0, le: null, lt: 1, methods: ["classification"] },
    { name: "threshold", type: "bool", default: true, title: "Threshold at η", help: "", choices: null,
      ge: null, gt: null, le: null, lt: null, methods: ["classification"] },
    { name: "rm_priority", type: "str", default: "idle", title: "Reward-model thread priority", help: "", choices: ["paper", "idle"],
      ge: null, gt: null, le: null, lt: null, methods: ["classification"] },
    { name: "llm_concurrency", type: "int", default: 2, title: "LLM requests in flight", help: "requests in flight", choices: null,
      ge: 1, gt: null, le: 256, lt: null, methods: ["retrieval", "classification"] },
  ],
};

describe("LaunchPage's reward-free choice", () => {
  it("shows and sends the reward-free β, and is offered on Score only", async () => {
    setAdminToken("admin-token");
    const fetchMock = mockFetch({
      "/api/defaults": () => jsonResponse(defaults),
      "/api/runs": () => jsonResponse({ group: { id: 1 }, runs: [] }, 201, "Created"),
    });
    render(<LaunchPage />);
    const rewardFree = (await screen.findByLabelText("Reward-free (extrinsic coefficient 0)")) as HTMLInputElement;
    const beta = screen.getByLabelText("β (intrinsic reward scale)") as HTMLInputElement;
    expect([rewardFree.checked, beta.value]).toEqual([false, "0.1"]);
    expect(screen.getByText("extrinsic coefficient 0.1 (score's)")).toBeTruthy();

    fireEvent.click(rewardFree);
    expect(beta.value).toBe("0.5");
    expect(screen.getByText(/paper: 0\.5 for retrieval on reward-free/)).toBeTruthy();
    expect(screen.getByText("default: reward_free-retrieval")).toBeTruthy();

    fireEvent.click(screen.getByRole("button", { name: "Launch" }));
    await waitFor(() => expect(fetchMock.mock.calls.some(([url]) => url === "/api/runs")).toBe(true));
    const [, init] = fetchMock.mock.calls.find(([url]) => url === "/api/runs") as unknown as [string, RequestInit];
    expect(JSON.parse(String(init.body))).toMatchObject({ task: "score", reward_free: true, beta: 0.5 });

    fireEvent.change(screen.getByLabelText("Task"), { target: { value: "oracle" } });
    expect([rewardFree.checked, rewardFree.disabled, beta.value]).toEqual([false, true, "0.5"]);
    expect(screen.getByText("score only; extrinsic coefficient 10 (oracle's)")).toBeTruthy();
  });
});

describe("LaunchPage's method knobs", () => {
  it("renders the fields of the method's options from /api/defaults and sends them", async () => {
    setAdminToken("admin-token");
    const fetchMock = mockFetch({
      "/api/defaults": () => jsonResponse(defaults),
      "/api/runs": () => jsonResponse({ group: { id: 1 }, runs: [] }, 201, "Created"),
    });
    render(<LaunchPage />);
    const concurrency = (await screen.findByLabelText("LLM requests in flight")) as HTMLInputElement;
    expect([concurrency.value, concurrency.placeholder]).toEqual(["", "2"]);
    expect(screen.queryByLabelText("η (classification threshold)")).toBeNull(); // retrieval reads no η

    fireEvent.change(screen.getByLabelText("Method"), { target: { value: "classification" } });
    const threshold = screen.getByLabelText("Threshold at η") as HTMLInputElement;
    expect(threshold.checked).toBe(true);
    fireEvent.click(threshold);
    fireEvent.change(screen.getByLabelText("Reward-model thread priority"), { target: { value: "paper" } });
    fireEvent.change(screen.getByLabelText("η (classification threshold)"), { target: { value: "1" } });
    fireEvent.click(screen.getByRole("button", { name: "Launch" }));
    expect(await screen.findByText("below 1")).toBeTruthy(); // refused before sending, at its field

    fireEvent.change(screen.getByLabelText("η (classification threshold)"), { target: { value: "0.3" } });
    fireEvent.change(concurrency, { target: { value: "8" } });
    fireEvent.click(screen.getByRole("button", { name: "Launch" }));
    await waitFor(() => expect(fetchMock.mock.calls.some(([url]) => url === "/api/runs")).toBe(true));
    const [, init] = fetchMock.mock.calls.find(([url]) => url === "/api/runs") as unknown as [string, RequestInit];
    expect(JSON.parse(String(init.body))).toMatchObject({ method: "classification", eta: 0.3, threshold: false, rm_priority: "paper", llm_concurrency: 8 });
  });
});
