import { describe, expect, it } from "vitest";
import { checkTemplate, placeholders } from "./PlaceholderCheck";

describe("placeholders", () => {
  it("finds named placeholders only, in order, with repeats", () => {
    expect(placeholders("{caption} and {caption} {x_1}")).toEqual(["caption", "caption", "x_1"]);
    // Not identifiers: JSON-like braces and digits-first names are plain text, as in Python.
    expect(placeholders('{"a": 1} {1x} { caption } {}')).toEqual([]);
    expect(placeholders("{{caption}}")).toEqual(["caption"]);
  });
});

describe("checkTemplate (mirrors oni_core/templates.py validate_template)", () => {
  it("accepts a label template with {caption} and a pair template with both captions", () => {
    expect(checkTemplate('Rate {"{caption}"} please', "label")).toEqual({ found: ["caption"], error: null });
    expect(checkTemplate("{caption_2} vs {caption_1}", "pair").error).toBeNull();
  });

  it("reports a missing placeholder with the backend's message", () => {
    expect(checkTemplate("No placeholder", "label").error).toBe(
      "missing placeholder {caption}; a label prompt needs it",
    );
    expect(checkTemplate("only {caption_1}", "pair").error).toBe(
      "missing placeholder {caption_2}; a pair prompt needs it",
    );
  });

  it("reports unknown placeholders first, sorted and deduplicated, like the backend", () => {
    expect(checkTemplate("{zeta} {caption} {Alpha} {zeta}", "label").error).toBe(
      "unknown placeholder {Alpha}, {zeta}; a label prompt allows only {caption}",
    );
    // Unknown wins over missing, as in validate_template.
    expect(checkTemplate("{caption}", "pair").error).toBe(
      "unknown placeholder {caption}; a pair prompt allows only {caption_1}, {caption_2}",
    );
  });
});
