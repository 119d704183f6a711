import { describe, expect, it } from "vitest";
import { PANELS, resolvePanels } from "./panels";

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
