// Flow: edit a goal's label prompt (a broken placeholder is refused at the field), try the draft
// on the most seen captions against the configured LLM, save it as a new version and see the
// diff; then the captions whose labels changed between two versions of another goal.
//
//   node frontend/e2e/edit_prompt.mjs <base-url> <added line> <goal> <text of its newest version>
// where <goal>'s newest label version has labels that differ from its parent's.
import { enterToken, run, screenshot, step } from "./browser.mjs";

const added = process.argv[3] ?? "Be strict: only real progress is helpful.";
const changedGoal = process.argv[4] ?? "combat";
const changedMarker = process.argv[5] ?? "Count only kills as helpful.";
const TRIAL_TIMEOUT_MS = 120000;

await run("edit_prompt", async ({ page, baseUrl, token }) => {
  await page.goto(`${baseUrl}/#/prompts`);
  await enterToken(page, token);
  await page.getByTestId("template").waitFor();
  step("default goal's newest label version shown");

  await page.getByRole("tab", { name: "Edit & try" }).click();
  const template = page.getByLabel("Template", { exact: true });
  const original = await template.inputValue();
  await template.fill(original.replace("{caption}", "{captoin}"));
  const error = await page.getByTestId("template-error").textContent();
  step(`broken placeholder refused at the field: ${error}`);
  if (!error.includes("unknown placeholder {captoin}")) throw new Error(`unexpected: ${error}`);
  if (!(await page.getByRole("button", { name: "Save as new version" }).isDisabled())) {
    throw new Error("save is enabled for a template the backend refuses");
  }
  await template.fill(`${original}\n${added}`);
  await page.getByTestId("template-ok").waitFor();

  await page.getByLabel("Sample size").fill("2");
  await page.getByLabel("Trial mode").selectOption("score");
  await page.getByRole("button", { name: "Try it" }).click();
  await page.getByTestId("trial-summary").waitFor({ timeout: TRIAL_TIMEOUT_MS });
  const rows = await page.getByTestId("trial-row").allTextContents();
  step(`try it: ${rows.length} captions labelled by the LLM: ${rows.join(" | ")}`);
  if (rows.length !== 2) throw new Error(`expected 2 trial rows, got ${rows.length}`);
  await screenshot(page, "prompts-try");

  await page.getByLabel("Version note").fill("e2e: stricter");
  await page.getByRole("button", { name: "Save as new version" }).click();
  const diff = page.getByRole("table", { name: "Template diff" });
  await diff.waitFor();
  const addedRow = diff.locator('tr[data-kind="add"]').filter({ hasText: added });
  await addedRow.waitFor();
  if ((await diff.locator('tr[data-kind="remove"]').count()) !== 0) throw new Error("the edit removed lines");
  await page.getByTestId("diff-same").filter({ hasText: "System prompt: no changes." }).waitFor();
  step("saved; the diff against the parent shows the added line only");
  await screenshot(page, "prompts");

  await page.getByRole("button", { name: new RegExp(`^${changedGoal}`) }).click();
  await page.getByTestId("template").filter({ hasText: changedMarker }).waitFor();
  await page.getByRole("tab", { name: "Diff & changed labels" }).click();
  const changed = page.getByTestId("changed-row");
  await changed.first().waitFor();
  step(`${changedGoal}: ${await changed.count()} captions whose label changed`);
  await screenshot(page, "prompts-diff");
});
