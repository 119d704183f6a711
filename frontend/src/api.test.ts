import { describe, expect, it } from "vitest";
import { ApiError, errorMessage, fetchGoals, fetchHealth, fetchPromptVersions, fieldErrors, getJson, launchRuns, queryString } from "./api";
import { setAdminToken } from "./auth";
import { goals, health, promptVersion } from "./fixtures";
import { jsonResponse, mockFetch } from "./testUtils";

describe("api client", () => {
  it("returns the parsed JSON body on 200", async () => {
    const fetchMock = mockFetch({ "/api/health": () => jsonResponse(health) });
    await expect(fetchHealth()).resolves.toEqual(health);
    expect(fetchMock).toHaveBeenCalledTimes(1);
    const [url, init] = fetchMock.mock.calls[0] as unknown as [string, RequestInit];
    expect(url).toBe("/api/health");
    expect(init.headers).toMatchObject({ Accept: "application/json" });
  });

  it("fetches goals as an array", async () => {
    mockFetch({ "/api/goals": () => jsonResponse(goals) });
    const result = await fetchGoals();
    expect(result.map((g) => g.name)).toEqual(["default", "builders"]);
  });

  it("encodes the goal name into the prompt-versions query", async () => {
    const versions = [promptVersion({ id: 3, goal: "a b&c" })];
    const fetchMock = mockFetch({ "/api/prompt-versions?goal=a+b%26c": () => jsonResponse(versions) });
    await expect(fetchPromptVersions("a b&c")).resolves.toEqual(versions);
    expect(fetchMock).toHaveBeenCalledWith("/api/prompt-versions?goal=a+b%26c", expect.anything());
  });

  it("throws an Error with the HTTP status and the JSON detail on 4xx", async () => {
    mockFetch({
      "/api/prompt-versions?goal=nope": () =>
        jsonResponse({ detail: "unknown goal 'nope'" }, 404, "Not Found"),
    });
    const err = await fetchPromptVersions("nope").catch((e: unknown) => e);
    expect(err).toBeInstanceOf(Error);
    expect(err).toBeInstanceOf(ApiError);
    const apiErr = err as ApiError;
    expect(apiErr.message).toContain("404");
    expect(apiErr.message).toContain("unknown goal 'nope'");
    expect(apiErr.status).toBe(404);
    expect(apiErr.detail).toBe("unknown goal 'nope'");
  });

  it("stringifies non-string detail (FastAPI validation errors) on 422", async () => {
    const detail = [{ loc: ["query", "goal"], msg: "Field required", type: "missing" }];
    mockFetch({ "/api/x": () => jsonResponse({ detail }, 422, "Unprocessable Entity") });
    await expect(getJson("/api/x")).rejects.toThrow(/422.*Field required/);
  });

  it("gives a refusal's reasons as the readable message", async () => {
    const detail = [{ loc: ["body", "run_id"], msg: "run 4 has no checkpoint to resume from", type: "value_error" }];
    mockFetch({ "/api/x": () => jsonResponse({ detail }, 409, "Conflict") });
    const err = await getJson("/api/x").catch((e: unknown) => e);
    expect(errorMessage(err)).toBe("run 4 has no checkpoint to resume from (HTTP 409)");
  });

  it("falls back to the status text when the error body is not JSON", async () => {
    mockFetch({
      "/api/x": () => new Response("<html>bad gateway</html>", { status: 502, statusText: "Bad Gateway" }),
    });
    const err = (await getJson("/api/x").catch((e: unknown) => e)) as ApiError;
    expect(err.message).toContain("502");
    expect(err.message).toContain("Bad Gateway");
    expect(err.detail).toBeNull();
  });

  it("propagates network failures", async () => {
    mockFetch({
      "/api/health": () => {
        throw new TypeError("Failed to fetch");
      },
    });
    await expect(fetchHealth()).rejects.toThrow("Failed to fetch");
  });

  it("maps a 422's validation errors to the body fields they name", async () => {
    const detail = [
      { loc: ["body", "beta"], msg: "Input should be greater than or equal to 0", type: "greater_than_equal" },
      { loc: ["body"], msg: "Value error, ranking needs generate", type: "value_error" },
    ];
    setAdminToken("secret");
    const fetchMock = mockFetch({ "/api/runs": () => jsonResponse({ detail }, 422, "Unprocessable Entity") });
    const err = await launchRuns({ beta: -1 }).catch((e: unknown) => e);
    expect(fieldErrors(err)).toEqual({
      beta: "Input should be greater than or equal to 0",
      "": "Value error, ranking needs generate",
    });
    const [, init] = fetchMock.mock.calls[0] as unknown as [string, RequestInit];
    expect((init.headers as Record<string, string>).Authorization).toBe("Bearer secret");
    expect(init.body).toBe('{"beta":-1}');
    setAdminToken(null);
  });

  it("builds queries with repeated keys and without blanks", () => {
    expect(queryString({ key: ["reward", "fps"], max_points: 500, q: "", run: undefined })).toBe(
      "?key=reward&key=fps&max_points=500",
    );
    expect(queryString({})).toBe("");
  });
});
