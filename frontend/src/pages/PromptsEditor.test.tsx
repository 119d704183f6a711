import { afterEach, describe, expect, it, vi } from "vitest";
import { cleanup, fireEvent, render, screen } from "@testing-library/react";
import PromptEditor from "./PromptsEditor";
import { typedCaptions } from "./PromptsTry";
import { promptVersion } from "../fixtures";
import { jsonResponse } from "../testUtils";

afterEach(cleanup);

const base = promptVersion({ id: 3, goal: "default", kind: "label", template: "Rate {caption}", system_prompt: "Judge." });

function postRoutes(table: Record<string, (body: Record<string, unknown>) => Response>) {
  const bodies: Record<string, unknown>[] = [];
  vi.stubGlobal("fetch", vi.fn(async (url: string, init: RequestInit = {}) => {
    const body = JSON.parse(String(init.body)) as Record<string, unknown>;
    bodies.push(body);
    return table[url](body);
  }));
  return bodies;
}

describe("PromptEditor", () => {
  it("refuses a template the backend would refuse, at the field, before sending", () => {
    postRoutes({});
    render(<PromptEditor base={base} onSaved={() => undefined} onCancel={() => undefined} />);
    const save = screen.getByRole("button", { name: "Save as new version" }) as HTMLButtonElement;
    expect(save.disabled).toBe(true); // nothing changed yet
    fireEvent.change(screen.getByLabelText("Template"), { target: { value: "Rate {captoin}" } });
    expect(screen.getByTestId("template-error").textContent).toBe(
      "unknown placeholder {captoin}; a label prompt allows only {caption}",
    );
    expect(save.disabled).toBe(true);
    expect((screen.getByRole("button", { name: "Try it" }) as HTMLButtonElement).disabled).toBe(true);
    fireEvent.change(screen.getByLabelText("Template"), { target: { value: "Rate {caption} well" } });
    expect(screen.getByTestId("template-ok").textContent).toBe("placeholders ok: {caption}");
    expect(save.disabled).toBe(false);
    expect(fetch).not.toHaveBeenCalled();
  });

  it("saves an edit of the parent and shows the server's field error where it belongs", async () => {
    const saved = promptVersion({ id: 9, version: 2, parent_id: 3 });
    let reply = () => jsonResponse({ detail: [{ loc: ["body", "note"], msg: "note too long", type: "x" }] }, 422);
    const bodies = postRoutes({ "/api/prompt-versions": () => reply() });
    const onSaved = vi.fn();
    render(<PromptEditor base={base} onSaved={onSaved} onCancel={() => undefined} />);
    fireEvent.change(screen.getByLabelText("Template"), { target: { value: "Rate {caption} well" } });
    fireEvent.change(screen.getByLabelText("Version note"), { target: { value: "why" } });
    fireEvent.click(screen.getByRole("button", { name: "Save as new version" }));
    expect(await screen.findByText("note too long")).toBeTruthy();
    expect(screen.queryByRole("alert")).toBeNull(); // shown at the field, not as a banner
    expect(onSaved).not.toHaveBeenCalled();

    reply = () => jsonResponse(saved, 201);
    fireEvent.click(screen.getByRole("button", { name: "Save as new version" }));
    await vi.waitFor(() => expect(onSaved).toHaveBeenCalledWith(saved));
    expect(bodies[1]).toEqual({ parent_id: 3, system_prompt: "Judge.", template: "Rate {caption} well", note: "why" });
  });

  it("tries the draft on typed captions and shows draft and saved labels side by side", async () => {
    const bodies = postRoutes({
      "/api/prompt-versions/try": () =>
        jsonResponse({
          llm_url: "http://llm/v1", model: "m", mode: "generate", current_version_id: 3, timed_out: false, server_busy: false,
          results: [
            { caption: "<b>x</b>", label: 1, raw: "<label>FOO</label>", parse_status: "ok", latency_ms: 40, seen: 5, current_label: 0, current_parse_status: "ok" },
            { caption: "y", label: null, raw: "hmm", parse_status: "parse_failure", latency_ms: 80, seen: null, current_label: null, current_parse_status: null },
          ],
        }),
    });
    const { container } = render(<PromptEditor base={base} onSaved={() => undefined} onCancel={() => undefined} />);
    fireEvent.change(screen.getByLabelText("Trial captions"), { target: { value: "<b>x</b>\n\n  y \n" } });
    fireEvent.click(screen.getByRole("button", { name: "Try it" }));
    const rows = await screen.findAllByTestId("trial-row");
    expect(bodies[0]).toEqual({ goal: "default", kind: "label", system_prompt: "Judge.", template: "Rate {caption}", mode: "generate", captions: ["<b>x</b>", "y"] });
    expect(rows[0].textContent).toContain("<b>x</b>");
    expect(container.querySelector("b")).toBeNull();
    expect(rows[0].querySelectorAll("[data-label]")[0].getAttribute("data-label")).toBe("helpful");
    expect(rows[0].querySelectorAll("[data-label]")[1].getAttribute("data-label")).toBe("unhelpful");
    expect(rows[1].textContent).toContain("parse failure");
    expect(rows[1].textContent).toContain("not labelled");
  });

  it("shows the 503 of an absent LLM", async () => {
    postRoutes({
      "/api/prompt-versions/try": () =>
        jsonResponse({ detail: "no LLM server is configured (llm_url, ONI_LLM_URL, is unset)" }, 503, "Service Unavailable"),
    });
    render(<PromptEditor base={base} onSaved={() => undefined} onCancel={() => undefined} />);
    fireEvent.click(screen.getByRole("button", { name: "Try it" }));
    expect((await screen.findByRole("alert")).textContent).toContain("llm_url");
  });
});

describe("typedCaptions", () => {
  it("keeps non-empty trimmed lines, at most 20", () => {
    expect(typedCaptions(" a \n\nb\n")).toEqual(["a", "b"]);
    expect(typedCaptions(Array.from({ length: 25 }, (_, i) => `c${i}`).join("\n"))).toHaveLength(20);
  });
});
