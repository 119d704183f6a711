import type { Goal, Health, PromptVersion } from "./types";

export const health: Health = {
  status: "ok",
  version: "0.1.0",
  database: "sqlite",
  llm_url: "http://127.0.0.1:8081/v1",
  llm: { state: "ok", models: ["SmolLM2-135M-Instruct"], detail: "" },
};

export const goals: Goal[] = [
  { id: 1, name: "default", description: "Prefer agents that survive", created_at: "2026-12-14T18:00:00Z" },
  { id: 2, name: "builders", description: "Prefer agents that build", created_at: "2026-12-14T18:05:00Z" },
];

export function promptVersion(overrides: Partial<PromptVersion>): PromptVersion {
  return {
    id: 1,
    goal: "default",
    kind: "label",
    version: 1,
    system_prompt: "You are a judge.",
    template: "Caption: {caption}",
    parser: "label_tag",
    parent_id: null,
    author: "seed",
    note: "",
    created_at: "2026-12-14T18:00:00Z",
    production: true,
    ...overrides,
  };
}
