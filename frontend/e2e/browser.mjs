// Browser-test harness: Debian's Chromium (never a downloaded browser) driven by playwright-core,
// one page at 1280×800, screenshots into docs/screenshots/. Flows import `run` and get a page.
//
//   node frontend/e2e/<flow>.mjs <base-url>   (env ONI_ADMIN_TOKEN: the admin token)
import { mkdtempSync, mkdirSync, rmSync } from "node:fs";
import { tmpdir } from "node:os";
import { dirname, join, resolve } from "node:path";
import { fileURLToPath } from "node:url";
import { chromium } from "playwright-core";

const HERE = dirname(fileURLToPath(import.meta.url));
export const SCREENSHOTS = resolve(process.env.ONI_SCREENSHOT_DIR ?? join(HERE, "..", "..", "docs", "screenshots"));
export const VIEWPORT = { width: 1280, height: 800 };
const EXECUTABLE = process.env.CHROMIUM ?? "/usr/bin/chromium";
// What works on these machines: no sandbox (root in a container), no GPU, nothing phoning home.
const FLAGS = [
  "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
  "--disable-background-networking", "--disable-component-update", "--disable-sync",
];

/** Log a step with the time since start: the Python test prints this output when a flow fails. */
const started = Date.now();
export function step(message) {
  console.log(`[${((Date.now() - started) / 1000).toFixed(1)}s] ${message}`);
}

/** Save the page (the viewport, 1280×800) as docs/screenshots/<name>.png. */
export async function screenshot(page, name) {
  mkdirSync(SCREENSHOTS, { recursive: true });
  const path = join(SCREENSHOTS, `${name}.png`);
  await page.screenshot({ path });
  step(`screenshot ${path}`);
}

/** Type the admin token into the header field, as a person would, once per session. */
export async function enterToken(page, token) {
  await page.getByLabel("Admin token").fill(token);
  await page.getByRole("button", { name: "Save" }).click();
  await page.getByTestId("token-set").waitFor();
}

/** Poll `fn` until it returns a truthy value (or throw after `timeoutMs` with `what`). */
export async function waitUntil(fn, what, timeoutMs = 30000, everyMs = 500) {
  const deadline = Date.now() + timeoutMs;
  for (;;) {
    const value = await fn();
    if (value) return value;
    if (Date.now() > deadline) throw new Error(`timed out after ${timeoutMs} ms waiting for ${what}`);
    await new Promise((r) => setTimeout(r, everyMs));
  }
}

/**
 * Run a flow: `flow({ page, baseUrl, token })`. Page errors and failed API calls are logged; a
 * thrown error saves `<name>-failure.png` beside the screenshots and exits 1.
 */
export async function run(name, flow) {
  const baseUrl = process.argv[2] ?? process.env.ONI_BASE_URL;
  const token = process.env.ONI_ADMIN_TOKEN ?? "";
  if (!baseUrl) {
    console.error(`usage: node ${name}.mjs <base-url>  (env ONI_ADMIN_TOKEN)`);
    process.exit(2);
  }
  const profile = mkdtempSync(join(tmpdir(), "oni-chromium-"));
  const context = await chromium.launchPersistentContext(profile, {
    executablePath: EXECUTABLE, args: FLAGS, headless: true, viewport: VIEWPORT,
  });
  const page = context.pages()[0] ?? (await context.newPage());
  page.setDefaultTimeout(20000);
  const pageErrors = [];
  page.on("pageerror", (err) => {
    pageErrors.push(err.message);
    step(`page error: ${err.message}`);
  });
  page.on("console", (msg) => msg.type() === "error" && step(`console error: ${msg.text()}`));
  page.on("response", (r) => r.status() >= 400 && step(`HTTP ${r.status()} ${r.request().method()} ${r.url()}`));
  let code = 0;
  try {
    await flow({ page, baseUrl, token });
    if (pageErrors.length) throw new Error(`uncaught page errors: ${pageErrors.join(" | ")}`);
    step("OK");
  } catch (err) {
    code = 1;
    console.error(`FAILED: ${err?.stack ?? err}`);
    // Failure shots go to the test's own folder, never among the docs screenshots.
    const failure = join(process.env.ONI_ARTIFACT_DIR ?? tmpdir(), `${name}-failure.png`);
    await page.screenshot({ path: failure }).then(() => step(`failure screenshot ${failure}`), () => undefined);
  } finally {
    await context.close();
    rmSync(profile, { recursive: true, force: true });
  }
  process.exit(code);
}
