// One line on the run page saying whether a reward model (classification, ranking) has learned
// anything, from the newest held-out validation the trainer reported (trainer/rewards/
// reward_model.py, validation_metrics: the oni_rm_val_* keys and oni_rm_learned).
import type { MetricSeries } from "../types";

/** The methods that train a reward model online and validate it on held-out examples. */
export const REWARD_MODEL_METHODS: ReadonlySet<string> = new Set(["classification", "ranking"]);

/** Keys the line reads beyond those the panels draw. */
export const STATUS_KEYS = ["oni_rm_learned", "oni_rm_val_decided"] as const;

export interface RewardModelLatest {
  learned?: number;
  decided?: number;
  accuracy?: number;
  precision?: number;
  recall?: number;
  balancedAccuracy?: number;
}

export interface RewardModelStatus {
  text: string;
  tone: "ok" | "bad" | "muted";
}

/** The newest finite value of a series (of a downsampled one: its last bucket's mean). */
export function latestValue(series: MetricSeries | undefined): number | undefined {
  if (!series) return undefined;
  for (let i = series.value.length - 1; i >= 0; i--) {
    const v = series.value[i];
    if (v !== null && Number.isFinite(v)) return v;
  }
  return undefined;
}

/** The newest values of the reward-model keys among `series`. */
export function latestRewardModel(series: Readonly<Record<string, MetricSeries | undefined>>): RewardModelLatest {
  return {
    learned: latestValue(series.oni_rm_learned),
    decided: latestValue(series.oni_rm_val_decided),
    accuracy: latestValue(series.oni_rm_val_accuracy),
    precision: latestValue(series.oni_rm_val_precision),
    recall: latestValue(series.oni_rm_val_recall),
    balancedAccuracy: latestValue(series.oni_rm_val_balanced_accuracy),
  };
}

const f2 = (v: number) => v.toFixed(2);

/**
 * The line for a run of `method`, or null for a method without a reward model. A downsampled
 * series' last value is a bucket mean: `learned` counts as 1 when most of that bucket said so.
 */
export function rewardModelStatus(method: string, latest: RewardModelLatest): RewardModelStatus | null {
  if (!REWARD_MODEL_METHODS.has(method)) return null;
  const ranking = method === "ranking";
  const { learned, accuracy, recall } = latest;
  if (learned === undefined) {
    return { text: "reward model: no held-out validation reported yet", tone: "muted" };
  }
  const decided = Math.round(latest.decided ?? 0);
  const unit = ranking ? "pairs" : "captions";
  const scored = accuracy === undefined ? `${decided} held-out ${unit}` : `held-out accuracy ${f2(accuracy)} on ${decided} ${unit}`;
  // A model answering "unhelpful" everywhere scores the share of negatives, and may pass the
  // binomial test on a set of mostly negatives: recall says so, whatever the accuracy.
  if (!ranking && recall === 0) {
    return { text: `reward model: recall 0.00 on the positives: the model answers 'unhelpful' to all of them (${scored})`, tone: "bad" };
  }
  if (learned >= 0.5) {
    const rates = ranking ? [] : ([
      ["precision", latest.precision], ["recall", recall], ["balanced accuracy", latest.balancedAccuracy],
    ] as const).flatMap(([name, v]) => (v === undefined ? [] : [`${name} ${f2(v)}`]));
    const details = rates.length ? `${scored}; ${rates.join(", ")}` : scored;
    return { text: `reward model: learned (${details})`, tone: "ok" };
  }
  const gate = ranking ? " — ranking pays no intrinsic reward until it is" : "";
  return { text: `reward model: not better than chance yet${gate} (${scored})`, tone: "muted" };
}
