// The run-detail panels and the metric keys the trainer reports for them (metrics.jsonl field
// names; trainer/envs/stats.py for the episode stats, the annotator's oni_annotator_* counters).
// A panel shows the first of its keys the run has; panels with none are listed as missing.

export interface Panel {
  id: string;
  title: string;
  /** Candidate keys, best first. */
  keys: readonly string[];
}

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
  { id: "rm_loss", title: "Reward-model loss", keys: ["oni_rm_loss"] },
  { id: "intrinsic", title: "Intrinsic reward (mean)", keys: ["oni_intrinsic_reward_mean"] },
  { id: "coverage", title: "Label coverage", keys: ["oni_label_coverage"] },
];

export interface ResolvedPanel extends Panel {
  key: string;
}

/** The panels the run has a key for (with the key chosen), and the titles of the others. */
export function resolvePanels(available: Iterable<string>): { shown: ResolvedPanel[]; missing: string[] } {
  const have = new Set(available);
  const shown: ResolvedPanel[] = [];
  const missing: string[] = [];
  for (const panel of PANELS) {
    const key = panel.keys.find((k) => have.has(k));
    if (key) shown.push({ ...panel, key });
    else missing.push(panel.title);
  }
  return { shown, missing };
}
