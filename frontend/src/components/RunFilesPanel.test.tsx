import { afterEach, describe, expect, it, vi } from "vitest";
import { cleanup, fireEvent, render, screen, waitFor } from "@testing-library/react";
import { setAdminToken } from "../auth";
import { jsonResponse, mockFetch } from "../testUtils";
import RunFilesPanel from "./RunFilesPanel";

afterEach(() => {
  cleanup();
  setAdminToken(null);
  vi.unstubAllGlobals();
});

const listing = {
  run_id: 7, run_dir: "/data/runs/7", tensorboard: "tensorboard --logdir /data/runs/7", truncated: false,
  files: [
    { path: "train.log", size: 2048, modified: "2026-12-17T10:00:00Z", kind: "log" },
    { path: "train/run/checkpoint_p0/checkpoint_000000009_2304.pth", size: 5 * 1024 * 1024, modified: "2026-12-17T10:00:00Z", kind: "checkpoint" },
  ],
};

describe("RunFilesPanel", () => {
  it("asks for the token first, then lists the files and the TensorBoard line", async () => {
    const fetchMock = mockFetch({ "/api/runs/7/files": () => jsonResponse(listing) });
    const { rerender } = render(<RunFilesPanel runId={7} />);
    expect(screen.getByText(/Enter the admin token/)).toBeTruthy();
    expect(fetchMock).not.toHaveBeenCalled();
    setAdminToken("oni_admin");
    rerender(<RunFilesPanel runId={7} />);
    expect((await screen.findByTestId("tensorboard")).textContent).toBe("tensorboard --logdir /data/runs/7");
    expect(screen.getByText("5.0 MiB")).toBeTruthy();
    const [, init] = fetchMock.mock.calls[0] as unknown as [string, RequestInit];
    expect((init.headers as Record<string, string>).Authorization).toBe("Bearer oni_admin");
  });

  it("downloads with the token and says when the backend refuses", async () => {
    setAdminToken("oni_admin");
    const checkpoint = "/api/runs/7/files/train/run/checkpoint_p0/checkpoint_000000009_2304.pth";
    const fetchMock = mockFetch({
      "/api/runs/7/files": () => jsonResponse(listing),
      "/api/runs/7/files/train.log": () => new Response("log text", { status: 200 }),
      [checkpoint]: () => jsonResponse({ detail: [{ loc: ["body", "path"], msg: "run directory has no file", type: "value_error" }] }, 404, "Not Found"),
    });
    vi.stubGlobal("URL", Object.assign(URL, { createObjectURL: vi.fn(() => "blob:x"), revokeObjectURL: vi.fn() }));
    render(<RunFilesPanel runId={7} />);
    const buttons = await screen.findAllByRole("button", { name: "Download" });
    fireEvent.click(buttons[0] as HTMLElement);
    await waitFor(() => expect(URL.createObjectURL).toHaveBeenCalled());
    const [url, init] = fetchMock.mock.calls[1] as unknown as [string, RequestInit];
    expect(url).toBe("/api/runs/7/files/train.log");
    expect((init.headers as Record<string, string>).Authorization).toBe("Bearer oni_admin");
    fireEvent.click(buttons[1] as HTMLElement);
    expect((await screen.findByRole("alert")).textContent).toContain("run directory has no file");
  });
});
