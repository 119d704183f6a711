// Watch a recorded episode on the run page: the viewer lists the run's training and `oni eval`
// episodes, plays one back frame by frame and at speed with each step's captions and rewards
// beside the terminal and a strip chart under it, and a caption links to the caption browser.
//   node frontend/e2e/watch_episode.mjs <base-url> <run-id>  (env ONI_ADMIN_TOKEN)
import { enterToken, run, screenshot, step, waitUntil } from "./browser.mjs";

const [runId] = process.argv.slice(3).map(Number);

await run("watch_episode", async ({ page, baseUrl, token }) => {
  await page.goto(`${baseUrl}/#/runs/${runId}`);
  await enterToken(page, token);
  const viewer = page.getByTestId("episode-viewer");
  const picker = viewer.getByLabel("Episode");
  await picker.waitFor();
  const options = await picker.locator("option").allInnerTexts();
  step(`episodes: ${options.length}: ${options.join(" | ")}`);
  if (!options.some((o) => o.startsWith("eval-")) || !options.some((o) => o.startsWith("w000-"))) {
    throw new Error("expected both training and oni eval episodes");
  }
  const summary = viewer.getByTestId("episode-summary");
  await summary.waitFor();
  step(`shown: ${await summary.innerText()}`);

  const screen = viewer.getByTestId("episode-screen");
  const panel = viewer.getByTestId("episode-step");
  await waitUntil(async () => (await screen.innerText()).includes("Dlvl:"), "the terminal's status line");
  for (let i = 0; i < 3; i++) await viewer.getByRole("button", { name: "Next frame" }).click();
  await waitUntil(async () => (await panel.innerText()).includes("Frame 3 "), "frame 3");
  const rInt = await viewer.getByTestId("episode-r-int").innerText();
  step(`frame 3: r_int ${rInt}; ${(await panel.innerText()).split("\n").slice(0, 2).join(" / ")}`);
  if (!/^-?\d/.test(rInt)) throw new Error(`no r_int shown at frame 3: ${rInt}`);

  // At speed, then paused; then the slider to the end.
  await viewer.getByRole("button", { name: "Play" }).click();
  await waitUntil(async () => {
    const m = /Frame (\d+) /.exec(await panel.innerText());
    return m && Number(m[1]) >= 8;
  }, "playback to pass frame 8");
  await viewer.getByRole("button", { name: "Pause" }).click();
  step("played at speed and paused");
  const slider = viewer.getByRole("slider", { name: "Frame" });
  const last = await slider.getAttribute("max");
  await slider.fill(last);
  await waitUntil(async () => (await panel.innerText()).includes(`Frame ${last} `), "the last frame");
  const points = Number(await viewer.getByTestId("episode-rewards").getAttribute("data-points"));
  step(`last frame ${last}; strip chart ${points} points`);
  if (points < 3 * Number(last)) throw new Error(`strip chart has ${points} points for ${last} steps`);

  // The training episodes too, and the best of them by return.
  await picker.selectOption({ index: options.findIndex((o) => o.startsWith("w000-")) });
  await waitUntil(async () => (await summary.innerText()).startsWith("w000-"), "a training episode");
  await viewer.getByRole("button", { name: "Next frame" }).click();
  await waitUntil(async () => (await panel.innerText()).includes("Frame 1 "), "frame 1 of the training episode");
  await screenshot(page, "episode-viewer");
  step(`training episode: ${await summary.innerText()}`);
  await viewer.getByRole("button", { name: "Worst" }).click();
  await waitUntil(async () => (await summary.innerText()) !== "", "the worst episode");
  step(`worst: ${await summary.innerText()}`);

  // A caption leads to its row in the caption browser.
  await viewer.getByRole("button", { name: "First frame" }).click();
  const caption = panel.locator("li a").first();
  await caption.waitFor();
  const text = await caption.textContent(); // innerText would fold NetHack's double spaces
  await caption.click();
  await page.waitForURL(/#\/captions\?/);
  const url = new URL(page.url().replace("#/", ""));
  if (url.searchParams.get("q") !== text) throw new Error(`caption link ${page.url()} is not for ${text}`);
  step(`caption link: ${text}`);
  console.log("EPISODE_WATCHED");
});
