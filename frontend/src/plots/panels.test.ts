import { describe, expect, it } from "vitest";
import type { MetricSeries } from "../types";
import { LN2, PANELS, panelKeys, panelTraces, resolvePanels } from "./panels";

describe("resolvePanels", () => {
  it("shows the panels whose keys the run has, with the best key, and names the rest", () => {
    const { shown, missing } = resolvePanels(["reward", "fps", "max_dungeon_level", "oni_labels"]);
    expect(shown.map((p) => [p.id, p.key])).toEqual([
      ["return", "reward"], ["dlvl", "max_dungeon_level"], ["fps", "fps"], ["labels", "oni_labels"],
    ]);
    expect(missing).toContain("Reward-model loss");
    expect(shown.length + missing.length).toBe(PANELS.length);
  });

  it("prefers the first candidate key when a run has both", () => {
    const { shown } = resolvePanels(["oni_labels", "oni_annotator_labelled"]);
    expect(shown[0].key).toBe("oni_annotator_labelled");
  });

  it("shows nothing, and fails on nothing, for a run with no metrics yet", () => {
    expect(resolvePanels([]).shown).toEqual([]);
  });
});

const series = (key: string, env_step: number[], value: number[]): MetricSeries => ({
  key, wall_time: null, stored: value.length, shown: value.length, env_step, value, min: value, max: value,
});

describe("reward-model panels", () => {
  const rm = [
    "oni_rm_loss", "oni_rm_val_loss", "oni_rm_val_accuracy", "oni_rm_val_precision", "oni_rm_val_recall",
    "oni_rm_val_balanced_accuracy", "oni_rm_learned", "oni_rm_val_decided",
  ];
  const panel = (method: string | undefined, id: string) => {
    const found = resolvePanels(rm, method).shown.find((p) => p.id === id);
    if (!found) throw new Error(`no panel ${id}`);
    return found;
  };

  it("draws training and validation loss, with the ln 2 line of a model at chance for ranking only", () => {
    const ranking = panel("ranking", "rm_loss");
    expect(ranking.title).toBe("Reward-model loss");
    expect(ranking.curves).toEqual([{ key: "oni_rm_loss", name: "training" }, { key: "oni_rm_val_loss", name: "validation" }]);
    expect(ranking.lines).toEqual([{ y: LN2, name: "chance (ranking), ln 2", methods: ["ranking"] }]);
    expect(LN2).toBeCloseTo(0.6931, 4);
    expect(panel("classification", "rm_loss").lines).toEqual([]);
    expect(panel(undefined, "rm_loss").lines).toHaveLength(1); // a panel that does not know the method
  });

  it("shows held-out accuracy, and precision, recall and balanced accuracy for classification, on 0..1", () => {
    const classification = panel("classification", "rm_quality");
    expect(classification.title).toBe("Reward-model quality");
    expect(classification.yRange).toEqual([0, 1]);
    expect(classification.curves.map((c) => [c.key, c.name])).toEqual([
      ["oni_rm_val_accuracy", "held-out accuracy"], ["oni_rm_val_precision", "precision"],
      ["oni_rm_val_recall", "recall"], ["oni_rm_val_balanced_accuracy", "balanced accuracy"],
    ]);
    // Ranking's pairs come in either order: only its accuracy means something.
    expect(panel("ranking", "rm_quality").curves.map((c) => c.key)).toEqual(["oni_rm_val_accuracy"]);
    expect(panelKeys(resolvePanels(rm).shown)).toEqual(expect.arrayContaining(rm.slice(0, 6)));
  });

  it("draws only the curves the run has, and the reference dashed across their env steps", () => {
    const only = resolvePanels(["oni_rm_loss"], "ranking").shown[0];
    expect(only.curves.map((c) => c.key)).toEqual(["oni_rm_loss"]);
    const traces = panelTraces(panel("ranking", "rm_loss"), {
      oni_rm_loss: series("oni_rm_loss", [100, 200, 300], [0.7, 0.6, 0.5]),
      oni_rm_val_loss: series("oni_rm_val_loss", [150, 350], [0.69, 0.65]),
    });
    expect(traces.map((t) => t.name)).toEqual(["training", "validation", "chance (ranking), ln 2"]);
    const chance = traces[2];
    expect(chance.x).toEqual([100, 350]);
    expect(chance.y).toEqual([LN2, LN2]);
    expect(chance.line?.dash).toBe("dash");
    expect(panelTraces(panel("ranking", "rm_loss"), {})).toEqual([]); // nothing to span yet
  });

  it("keeps the single-key panels as they were: one curve named by its key", () => {
    const [fps] = resolvePanels(["fps"]).shown;
    const traces = panelTraces(fps, { fps: series("fps", [1, 2], [10, 20]) });
    expect(traces.map((t) => t.name)).toEqual(["fps"]);
  });
});
