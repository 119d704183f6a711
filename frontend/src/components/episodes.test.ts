import { describe, expect, it } from "vitest";
import type { EpisodeSummary } from "../types";
import { episodeLabel, pickEpisode, screenRuns } from "./episodes";

function episode(id: string, return_env: number, death_cause: string | null = null): EpisodeSummary {
  return {
    id, source: "train", steps: 10, end: death_cause ? "death" : "truncated", death_cause, return_env,
    stats: {}, recorded: "2026-12-17T00:00:00Z",
  };
}

describe("screenRuns", () => {
  it("joins characters of one colour and keeps every character", () => {
    const runs = screenRuns("@.d ", [15, 7, 7, 3]);
    expect(runs).toEqual([{ text: "@", color: 15 }, { text: ".d", color: 7 }, { text: " ", color: 3 }]);
    expect(runs.map((r) => r.text).join("")).toBe("@.d ");
  });

  it("reads colours past 15 as NetHack's 16 and a missing one as grey", () => {
    expect(screenRuns("ab", [17])).toEqual([{ text: "a", color: 1 }, { text: "b", color: 7 }]);
  });
});

describe("pickEpisode", () => {
  const newestFirst = [episode("w000-000003", 2), episode("w000-000002", 9), episode("w000-000001", -4)];

  it("takes the newest, the highest and the lowest return", () => {
    expect(pickEpisode(newestFirst, "latest")?.id).toBe("w000-000003");
    expect(pickEpisode(newestFirst, "best")?.id).toBe("w000-000002");
    expect(pickEpisode(newestFirst, "worst")?.id).toBe("w000-000001");
    expect(pickEpisode([], "best")).toBeUndefined();
  });

  it("keeps the newest of a tie", () => {
    expect(pickEpisode([episode("b", 1), episode("a", 1)], "best")?.id).toBe("b");
  });
});

it("labels an episode with how it ended, in NetHack's words for a death", () => {
  expect(episodeLabel(episode("w000-000001", 1.25, "killed by a jackal"))).toBe(
    "w000-000001 · 10 steps · died: killed by a jackal · return 1.3",
  );
});
