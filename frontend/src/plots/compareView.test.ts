import { describe, expect, it } from "vitest";
import { href } from "../components/route";
import { compareParams, parseCompareView } from "./compareView";

describe("the Compare view in the URL", () => {
  it("has defaults for a bare link", () => {
    expect(parseCompareView(new URLSearchParams(""))).toEqual({
      run: [], group: [], keys: ["reward"], axis: "env_step", smooth: 0, band: "ci95", by: [],
      seeds: false, logY: false, best: "max",
    });
  });

  it("reads every setting and ignores what it does not know", () => {
    const view = parseCompareView(new URLSearchParams(
      "group=1&group=x&run=4&key=reward&key=fps&key=reward&axis=relative_time&smooth=2&band=iqm&by=method&by=bad.field&seeds=1&log=1&best=min",
    ));
    expect(view).toEqual({
      run: [4], group: [1], keys: ["reward", "fps"], axis: "relative_time", smooth: 0.99, band: "iqm",
      by: ["method"], seeds: true, logY: true, best: "min",
    });
    expect(parseCompareView(new URLSearchParams("axis=time&band=ci99")).band).toBe("ci95");
  });

  it("writes a view back to the same view, leaving defaults out", () => {
    const view = parseCompareView(new URLSearchParams("group=2&key=success&band=sd&by=method&by=task&log=1"));
    const link = href("compare", compareParams(view));
    expect(link).toBe("#/compare?group=2&key=success&axis=env_step&smooth=0&band=sd&by=method&by=task&log=1");
    expect(parseCompareView(new URLSearchParams(link.split("?")[1]))).toEqual(view);
  });
});
