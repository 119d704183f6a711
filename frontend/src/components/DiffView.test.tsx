import { afterEach, describe, expect, it } from "vitest";
import { cleanup, render, screen } from "@testing-library/react";
import DiffView, { parseUnifiedDiff } from "./DiffView";

afterEach(cleanup);

// difflib.unified_diff(["a", "-- x", "b", "c"], ["a", "b", "new <b>", "c"], lineterm="")
const EDIT = ["--- t (1)", "+++ t (2)", "@@ -1,4 +1,4 @@", " a", "--- x", " b", "+new <b>", " c"];

describe("parseUnifiedDiff", () => {
  it("turns difflib lines into numbered context, removed and added rows", () => {
    expect(parseUnifiedDiff(EDIT)).toEqual([
      { kind: "hunk", text: "@@ -1,4 +1,4 @@", oldLine: null, newLine: null },
      { kind: "context", text: "a", oldLine: 1, newLine: 1 },
      // Starts with "---" but lies inside the hunk: a removed line "-- x", not a file header.
      { kind: "remove", text: "-- x", oldLine: 2, newLine: null },
      { kind: "context", text: "b", oldLine: 3, newLine: 2 },
      { kind: "add", text: "new <b>", oldLine: null, newLine: 3 },
      { kind: "context", text: "c", oldLine: 4, newLine: 4 },
    ]);
  });

  it("reads counts left out of the hunk header as 1, and empty ranges", () => {
    expect(parseUnifiedDiff(["--- ", "+++ ", "@@ -0,0 +1 @@", "+only"]).slice(1)).toEqual([
      { kind: "add", text: "only", oldLine: null, newLine: 1 },
    ]);
    expect(parseUnifiedDiff(["--- ", "+++ ", "@@ -1 +0,0 @@", "-x"]).slice(1)).toEqual([
      { kind: "remove", text: "x", oldLine: 1, newLine: null },
    ]);
  });

  it("numbers several hunks from their own headers and keeps empty context lines", () => {
    const rows = parseUnifiedDiff(["--- a", "+++ b", "@@ -2,2 +2,2 @@", " ", "-x", "+y", "@@ -20 +20 @@", "-p", "+q"]);
    expect(rows.map((r) => [r.kind, r.text, r.oldLine, r.newLine])).toEqual([
      ["hunk", "@@ -2,2 +2,2 @@", null, null],
      ["context", "", 2, 2],
      ["remove", "x", 3, null],
      ["add", "y", null, 3],
      ["hunk", "@@ -20 +20 @@", null, null],
      ["remove", "p", 20, null],
      ["add", "q", null, 20],
    ]);
  });

  it("is empty for equal texts (the API sends no lines)", () => {
    expect(parseUnifiedDiff([])).toEqual([]);
  });
});

describe("DiffView", () => {
  it("renders one row per line with its kind, mark and numbers, markup as text", () => {
    const { container } = render(<DiffView lines={EDIT} title="Template" />);
    const table = screen.getByRole("table", { name: "Template diff" });
    const rows = Array.from(table.querySelectorAll("tr"));
    expect(rows.map((r) => r.dataset.kind)).toEqual(["hunk", "context", "remove", "context", "add", "context"]);
    const added = rows[4];
    expect(added.className).toBe("diff-add");
    expect(Array.from(added.querySelectorAll("td"), (td) => td.textContent)).toEqual(["", "3", "+", "new <b>"]);
    expect(Array.from(rows[2].querySelectorAll("td"), (td) => td.textContent)).toEqual(["2", "", "-", "-- x"]);
    expect(container.querySelector("b")).toBeNull(); // never parsed as HTML
  });

  it("says so when nothing changed", () => {
    render(<DiffView lines={[]} title="System prompt" />);
    expect(screen.getByTestId("diff-same").textContent).toBe("System prompt: no changes.");
    expect(screen.queryByRole("table")).toBeNull();
  });
});
