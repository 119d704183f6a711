// Compare two seed groups: pick them, see both mean curves with their 95% bands, switch the axis
// and smoothing, and read "points shown / stored".
//   node frontend/e2e/compare_groups.mjs <base-url> <group-a> <group-b>
import { run, screenshot, step, waitUntil } from "./browser.mjs";

const [groupA, groupB] = process.argv.slice(3).map(Number);

await run("compare_groups", async ({ page, baseUrl }) => {
  await page.goto(`${baseUrl}/#/compare`);
  const picker = page.getByTestId("group-picker");
  await picker.getByLabel(new RegExp(`^#${groupA} `)).check();
  await picker.getByLabel(new RegExp(`^#${groupB} `)).check();
  await page.getByTestId("compare-plot").waitFor();
  const legend = page.getByTestId("compare-legend");
  await waitUntil(async () => (await legend.locator("tbody tr").count()) === 2, "two series in the legend");
  step(`series: ${(await legend.locator("tbody").innerText()).replace(/\s+/g, " ")}`);
  // Plotly drew both bands (filled polygons) and both means.
  const fills = await page.locator('[data-testid="compare-plot"] path.js-fill').count();
  const lines = await page.locator('[data-testid="compare-plot"] path.js-line').count();
  step(`plot: ${fills} band fills, ${lines} lines`);
  if (fills < 2) throw new Error(`expected a band per group, got ${fills} fills`);
  const points = await page.getByTestId("compare-points").innerText();
  step(`points: ${points}`);
  if (!/shown \/ [\d,]+ stored/.test(points)) throw new Error(`no points shown / stored: ${points}`);

  await page.getByLabel("Axis").selectOption("wall_time");
  await page.waitForURL(/axis=wall_time/);
  await page.getByTestId("compare-plot").waitFor();
  await page.getByLabel("Axis").selectOption("env_step");
  const slider = page.getByLabel("Smoothing");
  await slider.focus();
  for (let i = 0; i < 12; i += 1) await slider.press("ArrowRight");
  await page.waitForURL(/smooth=0\.6/);
  await page.getByTestId("compare-plot").waitFor();
  await waitUntil(async () => !(await page.getByText("Loading comparison").count()), "the smoothed comparison");
  step(`smoothed: ${page.url().split("?")[1]}`);
  await screenshot(page, "compare");
  console.log(`SERIES=${await legend.locator("tbody tr").count()}`);
});
