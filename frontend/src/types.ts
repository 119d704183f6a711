// Shapes of the backend's JSON responses (see backend/ for the source of truth).

export interface Health {
  status: string;
  version: string;
  database: string;
  /** The LLM server the annotators of launched runs talk to; null when none is configured. */
  llm_url: string | null;
}

export interface Goal {
  id: number;
  name: string;
  description: string;
  created_at: string;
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
}
