// Compare two seed groups whose runs have unequal lengths (one seed crashed): both centre curves
// with their bands over the whole range, n per point, the crashed seed marked; switch the band
// (IQM), per-run lines, log y, group by a config field, several metrics as a grid, the axis and
// smoothing; read the series and runs tables. Then a run page: its axis and smoothing, and a
// resume without a checkpoint refused with the reason.
//   node frontend/e2e/compare_groups.mjs <base-url> <group-a> <group-b> <cancelled-run>  (env ONI_ADMIN_TOKEN)
import { enterToken, run, screenshot, step, waitUntil } from "./browser.mjs";

const [groupA, groupB, cancelledRun] = process.argv.slice(3).map(Number);
const plotSel = '[data-testid="compare-plot"]';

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
  const fills = await page.locator(`${plotSel} path.js-fill`).count();
  const lines = await page.locator(`${plotSel} path.js-line`).count();
  step(`plot: ${fills} band fills, ${lines} lines`);
  if (fills < 2) throw new Error(`expected a band per group, got ${fills} fills`);
  const points = await page.getByTestId("compare-points").innerText();
  step(`points: ${points}`);
  if (!/shown \/ [\d,]+ stored/.test(points)) throw new Error(`no points shown / stored: ${points}`);

  // The crashed seed: listed as failed, its stop marked on the plot, the band's n down to 2.
  const runsTable = page.getByTestId("compare-runs");
  const failedRows = await runsTable.locator("tr.failed-row").count();
  const marks = await page.locator(`${plotSel} .scatterlayer .points path`).count();
  const firstRow = (await legend.locator("tbody tr").first().innerText()).replace(/\s+/g, " ");
  step(`crashed: ${failedRows} failed row(s), ${marks} marker(s); ${firstRow}`);
  if (failedRows !== 1 || marks < 1) throw new Error("the crashed seed is not visible");
  if (!/3 \/ 2/.test(firstRow)) throw new Error(`expected n 3 at most and 2 at the end: ${firstRow}`);

  await page.getByLabel("Band").selectOption("iqm");
  await page.waitForURL(/band=iqm/);
  await page.getByTestId("compare-plot").waitFor();
  const final = await legend.locator('[data-testid="series-final"]').first().innerText();
  step(`IQM final: ${final}`);
  if (!/\[.*,.*\]/.test(final)) throw new Error(`no interval on the final value: ${final}`);

  await page.getByLabel("Per-run lines").check();
  await page.waitForURL(/seeds=1/);
  await page.getByTestId("compare-plot").waitFor();
  await waitUntil(async () => (await page.locator(`${plotSel} path.js-line`).count()) >= lines + 6, "six per-run lines");
  step(`per-run lines: ${await page.locator(`${plotSel} path.js-line`).count()} lines`);

  await page.getByLabel("Log y").check();
  await page.waitForURL(/log=1/);
  await waitUntil(async () => (await page.locator(plotSel).getAttribute("data-log-y")) === "true", "a log y axis");

  await page.getByTestId("group-by").getByLabel("method").check();
  await page.waitForURL(/by=method/);
  await waitUntil(async () => (await legend.locator("tbody tr").count()) === 2, "two series grouped by method");
  const grouped = (await legend.locator("tbody").innerText()).replace(/\s+/g, " ");
  step(`grouped: ${grouped}`);
  if (!grouped.includes("method=none") || !grouped.includes("method=retrieval")) throw new Error(grouped);

  await page.getByLabel("Metrics").selectOption(["reward", "success"]);
  await page.waitForURL(/key=success/);
  await page.getByTestId("compare-plot-success").waitFor();
  await page.getByLabel("Axis").selectOption("relative_time");
  await page.waitForURL(/axis=relative_time/);
  const slider = page.getByLabel("Smoothing");
  await slider.focus();
  for (let i = 0; i < 12; i += 1) await slider.press("ArrowRight");
  await page.waitForURL(/smooth=0\.6/);
  await page.getByTestId("compare-plot").waitFor();
  await waitUntil(async () => !(await page.getByText("Loading comparison").count()), "the smoothed comparison");
  step(`view: ${page.url().split("?")[1]}`);
  await screenshot(page, "compare");
  await runsTable.scrollIntoViewIfNeeded();
  await screenshot(page, "compare-tables");
  // Two series (grouped by method) for each of the two metrics.
  console.log(`SERIES_ROWS=${await legend.locator("tbody tr").count()}`);

  // The run page: the same axis and smoothing choices, and the resume that cannot be one.
  await page.goto(`${baseUrl}/#/runs/${cancelledRun}`);
  await page.getByTestId("plot-return").waitFor();
  await page.getByLabel("X axis").selectOption("relative_time");
  await waitUntil(async () => (await page.locator('[data-testid="plot-return"] .xtitle').textContent()) === "relative time (s)", "the relative-time axis");
  const runSlider = page.getByLabel("Smoothing");
  await runSlider.focus();
  for (let i = 0; i < 12; i += 1) await runSlider.press("ArrowRight");
  await enterToken(page, process.env.ONI_ADMIN_TOKEN ?? "");
  await page.getByRole("button", { name: "Resume" }).click();
  const refusal = page.getByText(/Could not resume/);
  await refusal.waitFor();
  step(`resume: ${await refusal.innerText()}`);
  if (!/no checkpoint/.test(await refusal.innerText())) throw new Error("the refusal gives no reason");
  await screenshot(page, "run-detail-curves");
  console.log("RESUME_REFUSED");
});
