import { afterEach, describe, expect, it } from "vitest";
import { cleanup, fireEvent, render, screen, waitFor, within } from "@testing-library/react";
import { setAdminToken } from "../auth";
import { jsonResponse, mockFetch } from "../testUtils";
import type { ApiToken } from "../types";
import TokensPage from "./Tokens";

afterEach(() => {
  cleanup();
  setAdminToken(null);
});

const bot: ApiToken = { id: 3, name: "ci-bot", role: "automation", run_id: null, created_at: "2026-12-17T10:00:00", revoked_at: null };
const admin: ApiToken = { ...bot, id: 1, name: "cli", role: "admin" };

describe("TokensPage", () => {
  it("asks for the admin token before listing anything", () => {
    const fetchMock = mockFetch({});
    render(<TokensPage />);
    expect(screen.getByText(/Enter the admin token/)).toBeTruthy();
    expect(fetchMock).not.toHaveBeenCalled();
  });

  it("lists with the admin token and revokes only after asking", async () => {
    setAdminToken("secret-admin");
    let listed = [bot, admin];
    const fetchMock = mockFetch({
      "/api/tokens": () => jsonResponse(listed),
      "/api/tokens/3": () => {
        listed = [{ ...bot, revoked_at: "2026-12-17T11:00:00" }, admin];
        return jsonResponse(listed[0]);
      },
    });
    render(<TokensPage />);
    const row = await screen.findByText("ci-bot");
    const [, init] = fetchMock.mock.calls[0] as unknown as [string, RequestInit];
    expect((init.headers as Record<string, string>).Authorization).toBe("Bearer secret-admin");
    const tr = row.closest("tr") as HTMLElement;
    fireEvent.click(within(tr).getByRole("button", { name: "Revoke…" }));
    expect(fetchMock).toHaveBeenCalledTimes(1); // asked, not yet revoked
    fireEvent.click(within(tr).getByRole("button", { name: "Revoke token 3" }));
    await waitFor(() => expect(within(tr).queryByRole("button", { name: /Revoke/ })).toBeNull());
    const [path, revoke] = fetchMock.mock.calls[1] as unknown as [string, RequestInit];
    expect([path, revoke.method]).toEqual(["/api/tokens/3", "DELETE"]);
    expect(tr.className).toBe("archived");
  });
});
