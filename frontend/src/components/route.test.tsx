import { afterEach, describe, expect, it } from "vitest";
import { cleanup, fireEvent, render, screen } from "@testing-library/react";
import { href, navigate, useRoute } from "./route";

afterEach(cleanup);

/** A checkbox whose state lives in the URL, as Compare's pickers keep theirs. */
function UrlCheckbox() {
  const { params } = useRoute();
  const on = params.get("on") === "1";
  return (
    <label>
      <input type="checkbox" checked={on} onChange={() => navigate(href("compare", on ? {} : { on: 1 }))} />
      pick
    </label>
  );
}

describe("navigate", () => {
  it("re-renders the route within the click, before the browser's hashchange task", () => {
    window.location.hash = "#/compare";
    render(<UrlCheckbox />);
    const box = screen.getByLabelText<HTMLInputElement>("pick");
    // No await between the click and the read: a route told only by hashchange (a later task)
    // would still hold the old URL here, and React would have put the box back unchecked.
    fireEvent.click(box);
    expect(box.checked).toBe(true);
    expect(window.location.hash).toBe("#/compare?on=1");
    fireEvent.click(box);
    expect(box.checked).toBe(false);
  });
});
