// Launch a run from the form, see a refused value shown at its field, watch the run's curve grow
// live on its page, find it on the runs page and cancel it there.
//   node frontend/e2e/launch_run.mjs <base-url>   (env ONI_ADMIN_TOKEN)
import { enterToken, run, screenshot, step, waitUntil } from "./browser.mjs";

const STEPS = process.env.ONI_E2E_STEPS ?? "20000";
const GROWTH_TIMEOUT_MS = Number(process.env.ONI_E2E_GROWTH_TIMEOUT_MS ?? 150000);

/** Points drawn in a run-detail panel (the Plot's data-points), or -1 while it is absent. */
async function plotted(page, panel) {
  const plot = page.getByTestId(`plot-${panel}`);
  if ((await plot.count()) === 0) return -1;
  return Number(await plot.getAttribute("data-points"));
}

await run("launch_run", async ({ page, baseUrl, token }) => {
  await page.goto(`${baseUrl}/#/launch`);
  await enterToken(page, token);
  await page.getByLabel("Method").selectOption("retrieval");
  await page.getByLabel("Task").selectOption("score");
  // The paper's β for retrieval on Score is filled in; a sparse task has its own.
  await waitUntil(async () => (await page.getByLabel("β (intrinsic reward scale)").inputValue()) === "0.1", "β = 0.1 for retrieval/score");
  await page.getByLabel("Task").selectOption("oracle");
  await waitUntil(async () => (await page.getByLabel("β (intrinsic reward scale)").inputValue()) === "0.5", "β = 0.5 for retrieval/oracle");
  await page.getByLabel("Task").selectOption("score");
  step("paper β follows task and method");

  await page.getByLabel("Env steps").fill(STEPS);
  await page.getByLabel("Network preset").selectOption("small");
  await page.getByLabel("Annotation mode").selectOption("score");
  await page.getByLabel("Seeds").fill("0");

  // A value the API refuses comes back as a 422 and is shown at its field.
  await page.getByLabel("β (intrinsic reward scale)").fill("-1");
  await page.getByRole("button", { name: "Launch", exact: true }).click();
  const betaError = page.locator('[data-field="beta"] .field-error');
  await betaError.waitFor();
  step(`β refused at its field: ${await betaError.textContent()}`);
  await screenshot(page, "launch");
  await page.getByLabel("β (intrinsic reward scale)").fill("0.1");

  await page.getByRole("button", { name: "Launch", exact: true }).click();
  await page.waitForURL(/#\/runs\/\d+$/);
  const runId = Number(page.url().split("/").pop());
  step(`launched run ${runId}`);

  // History is loaded once; growth after that comes only from the stream.
  await page.getByTestId("stream-state").filter({ hasText: "live" }).waitFor({ timeout: 60000 });
  const first = await waitUntil(async () => {
    const n = await plotted(page, "fps");
    return n > 0 ? n : 0;
  }, "the FPS curve to appear", GROWTH_TIMEOUT_MS);
  step(`FPS curve has ${first} points`);
  const grown = await waitUntil(async () => {
    const n = await plotted(page, "fps");
    return n > first ? n : 0;
  }, "the FPS curve to grow", GROWTH_TIMEOUT_MS);
  step(`FPS curve grew live to ${grown} points`);
  const returns = await waitUntil(async () => Math.max(0, await plotted(page, "return")), "the episode-return curve", GROWTH_TIMEOUT_MS);
  step(`episode-return curve has ${returns} points`);
  await page.getByTestId("log-tail").waitFor();
  await screenshot(page, "run-detail");

  await page.getByRole("tab", { name: "Runs" }).click();
  const row = page.locator(`tr[data-run-id="${runId}"]`);
  await row.getByTestId("run-status").filter({ hasText: "running" }).waitFor();
  await screenshot(page, "runs");
  await row.getByRole("button", { name: "Cancel…" }).click();
  await row.getByRole("button", { name: `Cancel run #${runId}` }).click();
  await row.getByTestId("run-status").filter({ hasText: "cancelled" }).waitFor({ timeout: 60000 });
  step(`run ${runId} cancelled from the runs page`);
  console.log(`RUN_ID=${runId}`);
});
