import type { PromptKind, PromptVersion } from "./types";

export const PROMPT_KINDS: readonly PromptKind[] = ["label", "pair"];

/** Newest first: higher version number, then later created_at, then higher id. */
export function compareNewestFirst(a: PromptVersion, b: PromptVersion): number {
  return (
    b.version - a.version ||
    Date.parse(b.created_at) - Date.parse(a.created_at) ||
    b.id - a.id
  );
}

/** Group prompt versions by kind (every kind present, possibly empty), each group newest first. */
export function groupVersionsByKind(
  versions: readonly PromptVersion[],
): Record<PromptKind, PromptVersion[]> {
  const groups: Record<PromptKind, PromptVersion[]> = { label: [], pair: [] };
  for (const v of versions) {
    groups[v.kind]?.push(v);
  }
  for (const kind of PROMPT_KINDS) {
    groups[kind].sort(compareNewestFirst);
  }
  return groups;
}

/** The version to show by default: the newest "label" one, else the newest of any kind. */
export function defaultVersion(versions: readonly PromptVersion[]): PromptVersion | null {
  const groups = groupVersionsByKind(versions);
  for (const kind of PROMPT_KINDS) {
    if (groups[kind].length > 0) return groups[kind][0];
  }
  return null;
}
