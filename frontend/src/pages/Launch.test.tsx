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
  eta: 0.5, nu_quantile: 0.5, steps: 1_000_000, seeds: [0], task: "score", method: "retrieval",
  preset: "small", goal: "default", method_specs: {}, options: [],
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
