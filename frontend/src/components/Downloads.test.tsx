import { afterEach, describe, expect, it } from "vitest";
import { cleanup, render, screen } from "@testing-library/react";
import Downloads, { exportHref } from "./Downloads";

afterEach(cleanup);

describe("Downloads", () => {
  it("links each table of the selection as CSV and as JSON lines", () => {
    render(<Downloads tables={["metrics", "labels"]} params={{ run: [3, 4], group: [7] }} />);
    const csv = screen.getByTestId("download-metrics-csv");
    expect(csv.getAttribute("href")).toBe("/api/exports/metrics?run=3&run=4&group=7&format=csv");
    expect(csv.hasAttribute("download")).toBe(true); // saved by the browser, not held by the page
    expect(screen.getByTestId("download-labels-jsonl").getAttribute("href")).toBe(
      "/api/exports/labels?run=3&run=4&group=7&format=jsonl",
    );
    expect(screen.queryByTestId("download-episodes-csv")).toBeNull();
  });

  it("leaves out the filters that are not set", () => {
    expect(exportHref("caption-search", { q: "gold", label: undefined, sort: "seen" }, "csv")).toBe(
      "/api/exports/caption-search?q=gold&sort=seen&format=csv",
    );
  });
});
