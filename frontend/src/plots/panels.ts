// The run-detail panels and the metric keys the trainer reports for them (metrics.jsonl field
// names; trainer/envs/stats.py for the episode stats, the annotator's oni_annotator_* counters,
// trainer/rewards/reward_model.py for the reward model's oni_rm_* ones).
// A panel shows the first of its keys the run has, and beside it the further curves of `also`
// the run has; panels with none of their keys are listed as missing.
import type { Datum, Trace } from "plotly.js-dist-min";
import type { MetricSeries } from "../types";
import { colorAt } from "./colors";
import { seriesTraces, type SeriesView } from "./downsample";

/** A further curve of a panel: its key, its legend name, and the methods it means something for
 * (every method when left out). */
export interface Curve {
  key: string;
  name: string;
  methods?: readonly string[];
}

/** A dashed horizontal line across a panel, e.g. the loss of a model at chance. */
export interface Reference {
  y: number;
  name: string;
  /** The methods it applies to (every method when left out). */
  methods?: readonly string[];
}

export interface Panel {
  id: string;
  title: string;
  /** Candidate keys, best first. */
  keys: readonly string[];
  /** The legend name of the first curve, when a panel draws more than one. */
  name?: string;
  /** Further curves on the same axes, each drawn when the run has its key. */
  also?: readonly Curve[];
  references?: readonly Reference[];
  /** A fixed y range, for quantities that have one (accuracies: 0..1). */
  yRange?: readonly [number, number];
}

/** A reward model at chance: logit 0 everywhere, binary cross-entropy ln 2 whatever the target. */
export const LN2 = Math.LN2;

// Ranking's pairs come in either order, so its held-out accuracy is the one number that means
// something; precision, recall and balanced accuracy are classification's (the positives are
// the captions labelled helpful).
const CLASSIFICATION = ["classification"] as const;

export const PANELS: readonly Panel[] = [
  { id: "return", title: "Episode return", keys: ["reward"] },
  { id: "success", title: "Success rate", keys: ["success"] },
  { id: "xl", title: "Experience level", keys: ["experience_level"] },
  { id: "dlvl", title: "Dungeon level", keys: ["dungeon_level", "max_dungeon_level"] },
  { id: "gold", title: "Gold", keys: ["gold"] },
  { id: "scout", title: "Scout (squares seen)", keys: ["scout"] },
  { id: "fps", title: "FPS", keys: ["fps"] },
  { id: "labels", title: "Labels over time", keys: ["oni_annotator_labelled", "oni_labels"] },
  { id: "queue", title: "Annotator queue depth", keys: ["oni_annotator_queue_size"] },
  { id: "parse", title: "Parse failures", keys: ["oni_annotator_parse_failures"] },
  {
    id: "rm_loss", title: "Reward-model loss", keys: ["oni_rm_loss"], name: "training",
    also: [{ key: "oni_rm_val_loss", name: "validation" }],
    // Classification's chance loss is the entropy of its label mix, below ln 2: no line there.
    references: [{ y: LN2, name: "chance (ranking), ln 2", methods: ["ranking"] }],
  },
  {
    id: "rm_quality", title: "Reward-model quality", keys: ["oni_rm_val_accuracy"], name: "held-out accuracy",
    also: [
      { key: "oni_rm_val_precision", name: "precision", methods: CLASSIFICATION },
      { key: "oni_rm_val_recall", name: "recall", methods: CLASSIFICATION },
      { key: "oni_rm_val_balanced_accuracy", name: "balanced accuracy", methods: CLASSIFICATION },
    ],
    yRange: [0, 1],
  },
  { id: "intrinsic", title: "Intrinsic reward (mean)", keys: ["oni_intrinsic_reward_mean"] },
  { id: "coverage", title: "Label coverage", keys: ["oni_label_coverage"] },
];

export interface ResolvedPanel extends Panel {
  /** The first curve's key. */
  key: string;
  /** Every curve drawn, the first one first. */
  curves: Curve[];
  /** The reference lines that apply to the run's method. */
  lines: Reference[];
}

function appliesTo(item: { methods?: readonly string[] }, method: string | undefined): boolean {
  return method === undefined || item.methods === undefined || item.methods.includes(method);
}

/**
 * The panels the run has a key for (with the keys chosen), and the titles of the others. Curves
 * and lines limited to some methods are kept for a run of one of them, and for an unknown method.
 */
export function resolvePanels(
  available: Iterable<string>,
  method?: string,
): { shown: ResolvedPanel[]; missing: string[] } {
  const have = new Set(available);
  const shown: ResolvedPanel[] = [];
  const missing: string[] = [];
  for (const panel of PANELS) {
    const key = panel.keys.find((k) => have.has(k));
    if (!key) {
      missing.push(panel.title);
      continue;
    }
    const also = (panel.also ?? []).filter((c) => have.has(c.key) && appliesTo(c, method));
    const lines = (panel.references ?? []).filter((r) => appliesTo(r, method));
    shown.push({ ...panel, key, curves: [{ key, name: panel.name ?? key }, ...also], lines });
  }
  return { shown, missing };
}

/** Every key the shown panels draw. */
export function panelKeys(panels: readonly ResolvedPanel[]): string[] {
  return [...new Set(panels.flatMap((p) => p.curves.map((c) => c.key)))];
}

const REFERENCE_COLOR = "#7f7f7f";

/**
 * The traces of one panel: each curve the run has points of (colours from `firstColor` on), on
 * the view's axis and smoothing, then its reference lines, dashed, across the x the curves cover.
 * Empty until a curve has a point.
 */
export function panelTraces(
  panel: ResolvedPanel,
  series: Readonly<Record<string, MetricSeries | undefined>>,
  firstColor = 0,
  view: SeriesView = {},
): Trace[] {
  const traces: Trace[] = [];
  const ends: Datum[] = [];
  panel.curves.forEach((curve, i) => {
    const s = series[curve.key];
    if (!s || s.env_step.length === 0) return;
    const drawn = seriesTraces(s, colorAt(firstColor + i), curve.name, view);
    traces.push(...drawn);
    const x = drawn.length ? drawn[drawn.length - 1].x : [];
    if (x.length) ends.push(x[0], x[x.length - 1]);
  });
  if (ends.length === 0) return traces;
  // Numbers or ISO dates: either orders correctly by comparison.
  const sorted = [...ends].sort((a, b) => ((a ?? 0) < (b ?? 0) ? -1 : (a ?? 0) > (b ?? 0) ? 1 : 0));
  const x = [sorted[0], sorted[sorted.length - 1]];
  for (const line of panel.lines) {
    traces.push({
      x, y: [line.y, line.y], type: "scatter", mode: "lines", name: line.name,
      line: { color: REFERENCE_COLOR, width: 1.2, dash: "dash" }, hoverinfo: "name+y",
    });
  }
  return traces;
}
