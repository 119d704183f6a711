// Flow: a caption and a raw LLM answer that carry HTML and script are shown as text on the
// Captions page: the markup is visible literally, no element is made from it, no script runs,
// no dialog opens. Saves docs/screenshots/escaping.png.
//
//   node frontend/e2e/escape_html.mjs <base-url> <caption text>
import { enterToken, run, screenshot, step } from "./browser.mjs";

const caption = process.argv[3];
if (!caption) throw new Error("usage: escape_html.mjs <base-url> <caption text>");

await run("escape_html", async ({ page, baseUrl, token }) => {
  const dialogs = [];
  page.on("dialog", async (dialog) => {
    dialogs.push(dialog.message());
    await dialog.dismiss();
  });
  const pwned = () => page.evaluate(() => window.__pwned !== undefined);
  const injected = () => page.locator('img[src="x"], [onerror]').count();

  await page.goto(`${baseUrl}/#/captions`);
  await enterToken(page, token);
  await page.getByRole("table", { name: "Captions" }).waitFor();
  const row = page.getByTestId("caption-row").filter({ hasText: caption });
  await row.waitFor();
  const shown = await row.textContent();
  if (!shown.includes(caption)) throw new Error(`the caption is not shown literally: ${shown}`);
  step(`caption shown as text: ${JSON.stringify(caption)}`);

  await row.getByRole("button", { name: caption }).click();
  const detail = page.getByRole("article", { name: "Caption detail" });
  await detail.getByTestId("llm-answer").first().waitFor();
  await detail.getByText("raw answer").first().click();
  const raw = await detail.locator(".raw-answer").first().textContent();
  if (!raw.includes(caption)) throw new Error(`the raw answer is not shown literally: ${raw}`);
  step(`raw answer shown as text: ${JSON.stringify(raw)}`);
  await page.waitForTimeout(500); // an onerror handler would have fired by now

  if (await pwned()) throw new Error("a script from a caption or an answer ran");
  if (dialogs.length) throw new Error(`dialogs opened: ${dialogs.join(" | ")}`);
  const elements = await injected();
  if (elements) throw new Error(`${elements} elements were made from caption or answer markup`);
  step("no script ran, no dialog, no element made from the markup");
  await screenshot(page, "escaping");
});
