import { afterEach, describe, expect, it } from "vitest";
import { getAdminToken, setAdminToken } from "./auth";

afterEach(() => setAdminToken(null));

describe("the admin token", () => {
  it("is kept for every tab of this browser until forgotten", () => {
    setAdminToken("  oni_abc ");
    expect(localStorage.getItem("oni-admin-token")).toBe("oni_abc");
    setAdminToken(null);
    expect(localStorage.getItem("oni-admin-token")).toBeNull();
  });

  it("follows another tab that saves or forgets it", () => {
    window.dispatchEvent(new StorageEvent("storage", { key: "oni-admin-token", newValue: "oni_other" }));
    expect(getAdminToken()).toBe("oni_other");
    window.dispatchEvent(new StorageEvent("storage", { key: "unrelated", newValue: "x" }));
    expect(getAdminToken()).toBe("oni_other");
    window.dispatchEvent(new StorageEvent("storage", { key: "oni-admin-token", newValue: null }));
    expect(getAdminToken()).toBeNull();
  });
});
