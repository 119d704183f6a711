// The run page's live stream survives a cut connection without losing or repeating a point:
// the page talks to the backend through a TCP proxy this flow owns; mid-run the proxy drops
// every connection and refuses new ones while the run reports more points (two episodes at one
// env step among them) and is cancelled; when it comes back, EventSource reconnects with
// Last-Event-ID, and every curve must equal the database point for point and the status must be
// the current one. Then the run page's, Compare's and Captions' downloads are fetched as a
// person would, by clicking them.
//   node frontend/e2e/live_reconnect.mjs <base-url> <run-id>   (env ONI_ADMIN_TOKEN)
import { readFileSync } from "node:fs";
import net from "node:net";
import { run, screenshot, step, waitUntil } from "./browser.mjs";

const runId = Number(process.argv[3]);

/** A TCP proxy to the backend that can drop every connection and refuse new ones. */
async function proxy(target) {
  const sockets = new Set();
  const server = net.createServer((client) => {
    const upstream = net.connect(Number(target.port), target.hostname);
    for (const s of [client, upstream]) {
      sockets.add(s);
      s.on("close", () => sockets.delete(s));
      s.on("error", () => s.destroy());
    }
    client.pipe(upstream);
    upstream.pipe(client);
  });
  await new Promise((resolve) => server.listen(0, "127.0.0.1", resolve));
  const port = server.address().port;
  return {
    url: `http://127.0.0.1:${port}`,
    async cut() {
      await new Promise((resolve) => {
        server.close(resolve);
        for (const s of sockets) s.destroy();
      });
    },
    async restore() {
      await new Promise((resolve) => server.listen(port, "127.0.0.1", resolve));
    },
    async close() {
      for (const s of sockets) s.destroy();
      await new Promise((resolve) => server.close(() => resolve()));
    },
  };
}

await run("live_reconnect", async ({ page, baseUrl, token }) => {
  const headers = { Authorization: `Bearer ${token}`, "Content-Type": "application/json" };
  let batch = 0;
  let step_ = 0;
  /** Report `episodes` episode records and one FPS point through ingest, as a trainer does. */
  async function report(episodes, sameStep = false) {
    const metrics = [];
    for (let i = 0; i < episodes; i++) {
      if (!(sameStep && i > 0)) step_ += 100;
      const wall = 1e9 + step_ / 100 + i / 1000;
      metrics.push({ key: "reward", env_step: step_, wall_time: wall, value: (step_ % 700) / 100 + i });
      metrics.push({ key: "success", env_step: step_, wall_time: wall, value: i % 2 });
    }
    metrics.push({ key: "fps", env_step: step_, wall_time: 1e9 + step_, value: 900 + batch });
    const response = await fetch(`${baseUrl}/api/runs/${runId}/ingest`, {
      method: "POST", headers, body: JSON.stringify({ batch_id: `e2e-${batch++}`, metrics }),
    });
    if (!response.ok) throw new Error(`ingest: HTTP ${response.status} ${await response.text()}`);
  }
  async function stored(key) {
    const response = await fetch(`${baseUrl}/api/exports/metrics?run=${runId}&key=${key}&format=jsonl`);
    const lines = (await response.text()).split("\n").filter(Boolean).map((l) => JSON.parse(l));
    return { x: lines.map((p) => p.env_step), y: lines.map((p) => p.value) };
  }
  /** The drawn line of a panel: Plotly's own data on the page. */
  async function drawn(panel) {
    return page.evaluate((id) => {
      const plot = document.querySelector(`[data-testid="plot-${id}"] .js-plotly-plot`);
      const line = plot?.data?.find((t) => t.mode === "lines" && t.showlegend !== false) ?? plot?.data?.[0];
      return line ? { x: Array.from(line.x), y: Array.from(line.y) } : { x: [], y: [] };
    }, panel);
  }
  const same = (a, b) => JSON.stringify(a) === JSON.stringify(b);
  async function curvesMatch(what) {
    for (const [panel, key] of [["return", "reward"], ["success", "success"], ["fps", "fps"]]) {
      const want = await stored(key);
      await waitUntil(async () => same(await drawn(panel), want), `${what}: the ${panel} curve to equal the ${want.x.length} stored ${key} points`, 30000);
    }
  }

  await report(5);
  const relay = await proxy(new URL(baseUrl));
  const resumes = [];
  let historyLoads = 0;
  page.on("request", async (request) => {
    if (request.url().includes(`/api/runs/${runId}/metrics?`)) historyLoads++;
    if (!request.url().includes(`/api/runs/${runId}/stream`)) return;
    const id = (await request.allHeaders())["last-event-id"];
    resumes.push(id ?? null);
  });
  await page.goto(`${relay.url}/#/runs/${runId}`);
  await page.getByTestId("stream-state").filter({ hasText: "live" }).waitFor({ timeout: 60000 });
  await report(4, true); // four episodes ending at one env step
  await report(3);
  await curvesMatch("live");
  step("live curves equal the database");

  await relay.cut();
  await page.getByTestId("stream-state").filter({ hasText: "reconnecting" }).waitFor({ timeout: 30000 });
  step("connection cut: the page says it is reconnecting");
  for (let i = 0; i < 3; i++) await report(3, i === 1);
  const cancelled = await fetch(`${baseUrl}/api/runs/${runId}/cancel`, { method: "POST", headers });
  if (!cancelled.ok) throw new Error(`cancel: HTTP ${cancelled.status}`);
  step("while cut off: 9 more episodes and the run cancelled");
  await new Promise((r) => setTimeout(r, 1500));
  await relay.restore();

  await page.getByTestId("run-status").filter({ hasText: "cancelled" }).waitFor({ timeout: 60000 });
  await page.getByTestId("stream-state").filter({ hasText: "final" }).waitFor();
  await curvesMatch("after the reconnect");
  const resumed = resumes.filter((id) => id !== null);
  if (!resumed.length) throw new Error(`no stream request carried Last-Event-ID: ${JSON.stringify(resumes)}`);
  // Drawn from the resumed stream alone: the history was never loaded again.
  if (historyLoads !== 1) throw new Error(`the curves were loaded ${historyLoads} times`);
  step(`reconnected with Last-Event-ID ${resumed[0]}: curves equal the database point for point, status cancelled`);
  console.log(`STREAM_REQUESTS=${resumes.length}`);

  // The downloads, clicked as a person would.
  async function openMenu() {
    const menu = page.getByTestId("downloads").first();
    if (!(await menu.evaluate((details) => details.open))) await menu.locator("summary").click();
  }
  async function download(testId) {
    await openMenu();
    const [file] = await Promise.all([page.waitForEvent("download"), page.getByTestId(testId).click()]);
    const text = readFileSync(await file.path(), "utf-8");
    return { name: file.suggestedFilename(), lines: text.split("\n").filter(Boolean) };
  }
  const points = (await stored("reward")).x.length + (await stored("success")).x.length + (await stored("fps")).x.length;
  await openMenu();
  await screenshot(page, "run-downloads");
  const metrics = await download("download-metrics-csv");
  if (metrics.lines.length !== points + 1) throw new Error(`metrics.csv has ${metrics.lines.length} lines, want ${points + 1}`);
  const episodes = await download("download-episodes-jsonl");
  const rewards = (await stored("reward")).x.length;
  if (episodes.lines.length !== rewards) throw new Error(`episodes.jsonl has ${episodes.lines.length} records, want ${rewards}`);
  step(`run page: downloaded ${metrics.name} (${points} points) and ${episodes.name} (${rewards} episodes)`);

  await page.goto(`${relay.url}/#/compare?run=${runId}&key=reward`);
  const compared = await download("download-metrics-jsonl");
  if (compared.lines.length !== points) throw new Error(`Compare's metrics export has ${compared.lines.length} points, want ${points}`);
  step(`Compare: downloaded ${compared.name}`);

  await page.goto(`${relay.url}/#/captions?q=gold`);
  const captions = await download("download-caption-search-csv");
  step(`Captions: downloaded ${captions.name}: ${captions.lines[0]}`);
  if (!captions.lines[0].startsWith("run_id,label_id,caption_id,caption")) throw new Error("not the captions export");
  await relay.close();
});
