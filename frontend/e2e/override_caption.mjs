// Flow: search a caption, read the LLM's raw answer (shown as text, never run), override its
// label with a note, and find it under the new label.
//
//   node frontend/e2e/override_caption.mjs <base-url> <caption text> <search term>
import { enterToken, run, screenshot, step } from "./browser.mjs";

const caption = process.argv[3] ?? "You kill the newt!";
const term = process.argv[4] ?? "newt";

await run("override_caption", async ({ page, baseUrl, token }) => {
  await page.goto(`${baseUrl}/#/captions`);
  await enterToken(page, token);
  await page.getByRole("table", { name: "Captions" }).waitFor();
  await page.getByText("Loading captions…").waitFor({ state: "detached" });
  const before = await page.getByTestId("caption-row").count();
  step(`${before} captions listed, most seen first`);

  await page.getByLabel("Search captions").fill(term);
  await page.getByRole("button", { name: "Search" }).click();
  const row = page.getByTestId("caption-row").filter({ hasText: caption });
  await row.waitFor();
  await page.waitForFunction(
    (n) => document.querySelectorAll('[data-testid="caption-row"]').length < n,
    before,
  );
  const texts = await page.getByTestId("caption-row").allTextContents();
  if (!texts.every((t) => t.toLowerCase().includes(term.toLowerCase()))) {
    throw new Error(`search "${term}" listed captions without it: ${texts.join(" | ")}`);
  }
  step(`search "${term}": ${texts.length} captions`);

  await row.getByRole("button", { name: caption }).click();
  const detail = page.getByRole("article", { name: "Caption detail" });
  await detail.getByTestId("llm-answer").first().waitFor();
  await detail.getByText("raw answer").first().click();
  const raw = await detail.locator(".raw-answer").first().textContent();
  step(`raw answer shown: ${JSON.stringify(raw)}`);
  if (!raw.includes("<script>")) throw new Error("the raw answer's markup is not shown as text");
  if (await page.evaluate(() => window.__oniInjected === true)) throw new Error("a raw answer ran as script");

  await detail.getByLabel("unhelpful (BAR)").check();
  await detail.getByLabel("Override note").fill("e2e: a kill is not progress here");
  await detail.getByRole("button", { name: "Save override" }).click();
  await detail.getByRole("status").filter({ hasText: /Override #\d+ saved/ }).waitFor();
  await detail.getByTestId("override-in-force").filter({ hasText: "override: unhelpful" }).waitFor();
  await row.getByText("override: unhelpful").waitFor();
  step("override saved and shown in the list");

  await page.getByLabel("Label filter").selectOption("unhelpful");
  await page.getByTestId("caption-row").filter({ hasText: caption }).waitFor();
  step('listed under "unhelpful" now');
  await screenshot(page, "captions");
});
