// The runs table as the home of a study: search (kept in the URL), tag and annotate a run on its
// page, rename it, archive it and bring it back, choose a column and sort by it, load the page
// past the first 100 runs, and delete a finished run (asks first, says what it did).
//   node frontend/e2e/runs_table.mjs <base-url> <run-id-to-edit> <run-id-to-delete>
import { enterToken, run, screenshot, step, waitUntil } from "./browser.mjs";

const [editId, deleteId] = process.argv.slice(3).map(Number);

await run("runs_table", async ({ page, baseUrl }) => {
  await page.goto(`${baseUrl}/#/runs/${editId}`);
  await enterToken(page, process.env.ONI_ADMIN_TOKEN);
  const notes = page.getByTestId("run-notes");
  await notes.getByRole("button", { name: "Edit run…" }).click();
  await page.getByLabel("run name").fill("baseline-paper");
  await page.getByLabel("run tags").fill("paper, fig3");
  await page.getByLabel("run note").fill("β as in appendix A");
  await notes.getByRole("button", { name: "Save" }).click();
  await notes.getByText("β as in appendix A").waitFor();
  await page.getByRole("heading", { name: new RegExp(`Run #${editId} baseline-paper`) }).waitFor();
  step("run renamed, tagged and annotated on its page");
  await screenshot(page, "run-notes");

  await page.goto(`${baseUrl}/#/runs`);
  const table = page.getByTestId("runs-table");
  await table.waitFor();
  await waitUntil(async () => (await page.getByRole("button", { name: "Load more" }).count()) === 1, "a Load more button");
  const before = await table.locator("tbody tr").count();
  await page.getByRole("button", { name: "Load more" }).click();
  await waitUntil(async () => (await table.locator("tbody tr").count()) > before, "the second page");
  step(`paged: ${before} -> ${await table.locator("tbody tr").count()} rows`);

  await page.getByLabel("Search runs").fill("tag:paper");
  await page.getByRole("button", { name: "Search" }).click();
  await page.waitForURL(/q=tag%3Apaper/);
  await waitUntil(async () => (await table.locator("tbody tr").count()) === 1, "one run tagged paper");
  step(`search in URL: ${page.url().split("#")[1]}`);
  // The URL alone restores the view.
  await page.reload();
  await waitUntil(async () => (await page.getByTestId("runs-table").locator("tbody tr").count()) === 1, "the shared view");
  const row = page.locator(`tr[data-run-id="${editId}"]`);
  await row.getByRole("button", { name: "fig3" }).waitFor();

  const openColumns = () => page.locator("details.column-picker").evaluate((d) => { d.open = true; });
  // A column box is checked once the view (kept in the URL) has re-rendered: click, then wait
  // for it, since Playwright's check() asks at once and the hash navigation may not be done.
  const chooseColumn = async (label) => {
    const box = page.getByTestId("column-picker").getByLabel(label);
    await box.click();
    await waitUntil(() => box.isChecked(), `the ${label} column chosen`);
  };
  await openColumns();
  await chooseColumn("Note");
  await page.waitForURL(/cols=/);
  await row.getByText("β as in appendix A").waitFor();
  step("note column chosen");

  await row.getByRole("button", { name: "Archive" }).click();
  await waitUntil(async () => (await page.locator(`tr[data-run-id="${editId}"]`).count()) === 0, "the archived run hidden");
  await page.getByLabel("Show archived runs").check();
  await page.locator(`tr[data-run-id="${editId}"]`).getByRole("button", { name: "Unarchive" }).click();
  await page.getByLabel("Show archived runs").uncheck();
  await page.locator(`tr[data-run-id="${editId}"]`).waitFor();
  step("archived and brought back");

  await page.getByLabel("Search runs").fill("");
  await page.getByRole("button", { name: "Search" }).click();
  await openColumns();
  await chooseColumn("Reward (best)");
  await page.getByRole("button", { name: "Reward (best)" }).click();
  await page.waitForURL(/sort=reward_best/);
  await waitUntil(
    async () => (await page.getByTestId("runs-table").locator("tbody tr").first().getAttribute("data-run-id")) === String(editId),
    "the best reward first",
  );
  step(`sorted: ${page.url().split("#")[1]}`);
  await page.locator("details.column-picker").evaluate((d) => { d.open = false; });
  await screenshot(page, "runs-table");

  await page.goto(`${baseUrl}/#/runs/${deleteId}`);
  await page.getByRole("button", { name: "Delete…" }).click();
  await page.getByRole("button", { name: `Delete run #${deleteId}` }).click();
  const done = await page.getByTestId("run-deleted").innerText();
  step(`deleted: ${done}`);
  if (!/left on disk/.test(done)) throw new Error(`no word on the files: ${done}`);
  console.log(`DELETED=${deleteId}`);

  // At a phone's width the header wraps instead of pushing the page sideways.
  await page.setViewportSize({ width: 390, height: 844 });
  await page.goto(`${baseUrl}/#/runs`);
  await page.getByTestId("health").waitFor();
  const header = await page.locator("header.header").evaluate((h) => ({ scroll: h.scrollWidth, width: h.clientWidth }));
  if (header.scroll > header.width) throw new Error(`the header overflows at 390 px: ${JSON.stringify(header)}`);
  step(`header fits at 390 px (${header.scroll} <= ${header.width})`);
});
