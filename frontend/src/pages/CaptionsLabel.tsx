// How a label value reads: FOO/BAR from generate mode, P(FOO) soft labels from score mode.
import type { PromptVersion } from "../types";

const HELPFUL = 0.5; // backend/services/captions.py HELPFUL

export function labelClass(value: number | null): "helpful" | "unhelpful" | "none" {
  if (value === null) return "none";
  return value >= HELPFUL ? "helpful" : "unhelpful";
}

export function labelText(value: number | null, parseStatus = "ok"): string {
  if (value === null) return parseStatus === "ok" ? "no label" : parseStatus.replace("_", " ");
  const name = value >= HELPFUL ? "helpful" : "unhelpful";
  return value === 0 || value === 1 ? name : `${name} · P=${value.toFixed(2)}`;
}

export function versionName(v: PromptVersion): string {
  return `${v.goal} · ${v.kind} v${v.version}`;
}

interface Props {
  value: number | null;
  parseStatus?: string;
  /** e.g. "override" */
  prefix?: string;
}

export default function LabelBadge({ value, parseStatus = "ok", prefix }: Props) {
  return (
    <span className={`label-badge label-${labelClass(value)}`} data-label={labelClass(value)}>
      {prefix ? `${prefix}: ` : ""}
      {labelText(value, parseStatus)}
    </span>
  );
}
