import { describe, expect, it } from "vitest";
import { compareNewestFirst, defaultVersion, groupVersionsByKind } from "./versions";
import { promptVersion } from "./fixtures";

describe("groupVersionsByKind", () => {
  it("splits by kind and orders each group newest first", () => {
    const versions = [
      promptVersion({ id: 1, kind: "label", version: 1 }),
      promptVersion({ id: 2, kind: "pair", version: 1 }),
      promptVersion({ id: 3, kind: "label", version: 3 }),
      promptVersion({ id: 4, kind: "label", version: 2 }),
      promptVersion({ id: 5, kind: "pair", version: 2 }),
    ];
    const groups = groupVersionsByKind(versions);
    expect(groups.label.map((v) => v.id)).toEqual([3, 4, 1]);
    expect(groups.pair.map((v) => v.id)).toEqual([5, 2]);
  });

  it("always has both kinds, empty when absent", () => {
    const groups = groupVersionsByKind([promptVersion({ id: 7, kind: "pair" })]);
    expect(groups.label).toEqual([]);
    expect(groups.pair.map((v) => v.id)).toEqual([7]);
    expect(groupVersionsByKind([])).toEqual({ label: [], pair: [] });
  });

  it("does not mutate its input", () => {
    const versions = [promptVersion({ id: 1, version: 1 }), promptVersion({ id: 2, version: 2 })];
    groupVersionsByKind(versions);
    expect(versions.map((v) => v.id)).toEqual([1, 2]);
  });
});

describe("compareNewestFirst", () => {
  it("breaks version ties by created_at, then id", () => {
    const older = promptVersion({ id: 9, version: 2, created_at: "2026-12-14T18:00:00Z" });
    const newer = promptVersion({ id: 1, version: 2, created_at: "2026-12-15T09:00:00Z" });
    const twin = promptVersion({ id: 10, version: 2, created_at: "2026-12-14T18:00:00Z" });
    expect([older, newer, twin].sort(compareNewestFirst).map((v) => v.id)).toEqual([1, 10, 9]);
  });
});

describe("defaultVersion", () => {
  it("prefers the newest label version", () => {
    const versions = [
      promptVersion({ id: 1, kind: "pair", version: 5 }),
      promptVersion({ id: 2, kind: "label", version: 1 }),
      promptVersion({ id: 3, kind: "label", version: 2 }),
    ];
    expect(defaultVersion(versions)?.id).toBe(3);
  });

  it("falls back to pair, then null", () => {
    expect(defaultVersion([promptVersion({ id: 4, kind: "pair" })])?.id).toBe(4);
    expect(defaultVersion([])).toBeNull();
  });
});
