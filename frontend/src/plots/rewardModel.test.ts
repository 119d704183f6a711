import { describe, expect, it } from "vitest";
import type { MetricSeries } from "../types";
import { latestRewardModel, latestValue, rewardModelStatus } from "./rewardModel";

const series = (key: string, value: (number | null)[]): MetricSeries => ({
  key, wall_time: null, stored: value.length, shown: value.length, env_step: value.map((_, i) => 1000 * (i + 1)), value,
  min: value, max: value,
});

describe("rewardModelStatus", () => {
  it("says a ranking model learned, with its held-out accuracy and pairs", () => {
    expect(rewardModelStatus("ranking", { learned: 1, decided: 212, accuracy: 0.931, precision: 0.9, recall: 0.95 })).toEqual({
      text: "reward model: learned (held-out accuracy 0.93 on 212 pairs)", tone: "ok",
    });
  });

  it("says a classifier learned, with precision, recall and balanced accuracy beside accuracy", () => {
    const status = rewardModelStatus("classification", {
      learned: 1, decided: 100, accuracy: 0.97, precision: 4 / 6, recall: 0.8, balancedAccuracy: 0.8895,
    });
    expect(status?.text).toBe(
      "reward model: learned (held-out accuracy 0.97 on 100 captions; precision 0.67, recall 0.80, balanced accuracy 0.89)",
    );
  });

  it("says a ranking model at chance pays nothing yet", () => {
    expect(rewardModelStatus("ranking", { learned: 0, decided: 212, accuracy: 0.52 })).toEqual({
      text: "reward model: not better than chance yet — ranking pays no intrinsic reward until it is (held-out accuracy 0.52 on 212 pairs)",
      tone: "muted",
    });
    expect(rewardModelStatus("classification", { learned: 0, decided: 60, accuracy: 0.5, recall: 0.4 })?.text).toBe(
      "reward model: not better than chance yet (held-out accuracy 0.50 on 60 captions)",
    );
  });

  it("gives the sample size with the verdict: an exact test on a few pairs cannot pass yet", () => {
    expect(rewardModelStatus("ranking", { learned: 0, decided: 4, accuracy: 1 })?.text).toBe(
      "reward model: not better than chance yet — ranking pays no intrinsic reward until it is (held-out accuracy 1.00 on 4 pairs)",
    );
  });

  it("calls out a classifier that answers 'unhelpful' to every positive, even when its accuracy passes", () => {
    // 95% negatives: accuracy 0.95 looks good, recall 0 says what the model does.
    expect(rewardModelStatus("classification", { learned: 1, decided: 100, accuracy: 0.95, recall: 0, balancedAccuracy: 0.5 })).toEqual({
      text: "reward model: recall 0.00 on the positives: the model answers 'unhelpful' to all of them (held-out accuracy 0.95 on 100 captions)",
      tone: "bad",
    });
  });

  it("waits for a first validation, and says nothing for methods without a reward model", () => {
    expect(rewardModelStatus("classification", {})?.text).toBe("reward model: no held-out validation reported yet");
    for (const method of ["none", "retrieval", "motif", "ellm_bow"]) expect(rewardModelStatus(method, { learned: 1 })).toBeNull();
  });
});

describe("latestRewardModel", () => {
  it("reads the newest finite value of each key", () => {
    expect(latestValue(series("k", [0.5, 0.7, null]))).toBe(0.7);
    expect(latestValue(undefined)).toBeUndefined();
    const latest = latestRewardModel({
      oni_rm_learned: series("oni_rm_learned", [0, 0, 1]),
      oni_rm_val_decided: series("oni_rm_val_decided", [20, 212]),
      oni_rm_val_accuracy: series("oni_rm_val_accuracy", [0.5, 0.93]),
    });
    expect(latest).toEqual({ learned: 1, decided: 212, accuracy: 0.93, precision: undefined, recall: undefined, balancedAccuracy: undefined });
    expect(rewardModelStatus("ranking", latest)?.text).toBe("reward model: learned (held-out accuracy 0.93 on 212 pairs)");
  });
});
