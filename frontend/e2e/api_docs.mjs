// Flow: the API's documentation pages render with nothing but the backend's own files, as on a
// machine without internet: every request to another host is refused and reported.
//
//   node frontend/e2e/api_docs.mjs <base-url>
import { run, step } from "./browser.mjs";

await run("api_docs", async ({ page, baseUrl }) => {
  const origin = new URL(baseUrl).origin;
  const elsewhere = [];
  await page.route("**/*", (route) => {
    const url = route.request().url();
    if (new URL(url).origin === origin) return route.continue();
    elsewhere.push(url);
    return route.abort();
  });

  await page.goto(`${baseUrl}/api/docs`);
  await page.locator(".swagger-ui .info .title").filter({ hasText: "ONI Lab" }).waitFor();
  await page.locator(".opblock-summary-path").filter({ hasText: "/api/runs" }).first().waitFor();
  step("Swagger UI rendered the API");

  await page.goto(`${baseUrl}/api/redoc`);
  await page.locator("h1").filter({ hasText: "ONI Lab" }).waitFor();
  step("ReDoc rendered the API");

  if (elsewhere.length) throw new Error(`the docs asked other hosts: ${elsewhere.join(", ")}`);
  step("no request left the backend");
});
