// Template placeholder validation, mirroring oni_core/templates.py so the editor says
// what the backend would refuse before it is sent (the backend still decides on save).
import type { PromptKind } from "../types";

const PLACEHOLDER = /\{([A-Za-z_][A-Za-z0-9_]*)\}/g;

/** Which placeholders each kind of prompt must contain (REQUIRED_PLACEHOLDERS). */
export const REQUIRED_PLACEHOLDERS: Record<PromptKind, readonly string[]> = {
  label: ["caption"],
  pair: ["caption_1", "caption_2"],
};

export interface PlaceholderReport {
  /** Every placeholder in the template, in order, repeats included. */
  found: string[];
  /** The backend's message for the first problem, or null when the template is valid. */
  error: string | null;
}

export function placeholders(template: string): string[] {
  return Array.from(template.matchAll(PLACEHOLDER), (m) => m[1]);
}

const braces = (names: readonly string[]) => names.map((n) => `{${n}}`).join(", ");

/** Same checks, order and messages as `validate_template`: unknown names first, then missing. */
export function checkTemplate(template: string, kind: PromptKind): PlaceholderReport {
  const required = REQUIRED_PLACEHOLDERS[kind];
  const found = placeholders(template);
  // Python's sorted() orders by code point, as does a plain comparison of JS strings.
  const unknown = [...new Set(found.filter((n) => !required.includes(n)))].sort((a, b) =>
    a < b ? -1 : a > b ? 1 : 0,
  );
  if (unknown.length > 0) {
    return {
      found,
      error: `unknown placeholder ${braces(unknown)}; a ${kind} prompt allows only ${braces(required)}`,
    };
  }
  const missing = required.filter((n) => !found.includes(n));
  if (missing.length > 0) {
    return { found, error: `missing placeholder ${braces(missing)}; a ${kind} prompt needs it` };
  }
  return { found, error: null };
}
