// Drives hemibake's web page in a real browser (Debian's chromium, through playwright-core):
// uploads the Cornell box with the keyboard, waits for `succeeded`, checks the colours of the
// preview image and of a screenshot of the WebGL view (red wall left, green right, not
// blank), submits a broken file and checks the problem's title and detail on the page,
// cancels and deletes a running job, sees a job submitted by another client, and fails on
// any JavaScript error or console error.
//
//   node page.mjs BASE_URL SCENES_DIR OUT_DIR [TOKEN_BASE_URL TOKEN]
//
// SCENES_DIR holds cornell_box.glb, cornell_box.gltf with its buffer "cornell box.bin" (the
// .gltf names it buffers/cornell%20box.bin), and long.glb (a scene that runs for a while); OUT_DIR
// receives page.png (the README's screenshot) and viewer.png. With TOKEN_BASE_URL (a server
// started with --require-token) and its TOKEN, the page is also used there: it asks for the
// token, then submits and shows a preview fetched with it. tests/browser.rs runs it against
// servers of its own.

import { launch } from "./launch.mjs";
import { readFileSync, mkdirSync, writeFileSync } from "node:fs";
import { join } from "node:path";

const [base, scenes, out, tokenBase, token] = process.argv.slice(2);
if (!base || !scenes || !out) {
  console.error("usage: node page.mjs BASE_URL SCENES_DIR OUT_DIR");
  process.exit(2);
}
mkdirSync(out, { recursive: true });
const LONG = 120_000;

function check(condition, what) {
  if (!condition) throw new Error(`check failed: ${what}`);
  console.log(`ok: ${what}`);
}

const browser = await launch();

const errors = [];
// The one console error the test provokes on purpose: Chromium logs the 422 answer to the
// broken upload as "Failed to load resource" (a network message, not the page's own).
const expected = [/Failed to load resource: the server responded with a status of 422/];
let failure = null;
try {
  const context = await browser.newContext({ viewport: { width: 1280, height: 1000 } });
  const page = await context.newPage();
  page.on("pageerror", (e) => errors.push(`page error: ${e.message}`));
  page.on("console", (m) => {
    if (m.type() !== "error") return;
    const i = expected.findIndex((re) => re.test(m.text()));
    if (i >= 0) expected.splice(i, 1);
    else errors.push(`console error: ${m.text()} (${JSON.stringify(m.location())})`);
  });
  page.on("requestfailed", (r) => {
    // An event stream the page closes, or an image of a deleted card, is aborted by the page.
    const aborted = /ERR_ABORTED/.test(r.failure()?.errorText || "");
    if (!aborted) errors.push(`request failed: ${r.url()} ${r.failure()?.errorText}`);
  });
  page.on("request", (r) => {
    if (!r.url().startsWith(base) && !r.url().startsWith("blob:") && !r.url().startsWith("data:")) {
      errors.push(`request to another host: ${r.url()}`);
    }
  });

  await page.goto(base + "/");
  check((await page.title()) === "hemibake", "the page loads with its title");

  // A job submitted by another client (curl's request, from node) is listed.
  const cornell = readFileSync(join(scenes, "cornell_box.glb"));
  const other = await fetch(`${base}/v1/jobs?quality=draft&output=json`, {
    method: "POST",
    headers: { "content-type": "model/gltf-binary" },
    body: cornell,
  });
  check(other.status === 202, "a job posted outside the page is accepted");
  const otherId = (await other.json()).id;
  await page.locator(`li[data-job="${otherId}"]`).waitFor({ timeout: LONG });
  check(
    (await page.locator(`li[data-job="${otherId}"] .job-name`).textContent()) === "(submitted elsewhere)",
    "the page lists a job submitted elsewhere, with its id",
  );

  // Submit the Cornell box with the keyboard alone (but for the file chooser).
  await page.setInputFiles("#scene", join(scenes, "cornell_box.glb"));
  await page.focus("#scene");
  await page.keyboard.press("Tab");
  check(await page.evaluate(() => document.activeElement.id === "quality"), "Tab goes from the file to the preset");
  await page.keyboard.press("ArrowUp");
  check((await page.inputValue("#quality")) === "draft", "the arrow keys pick the draft preset");
  await page.keyboard.press("Tab");
  await page.keyboard.press("Enter");
  check(await page.evaluate(() => document.getElementById("more").open), "Enter opens the other parameters");
  await page.keyboard.press("Tab");
  await page.keyboard.press("Tab");
  check(await page.evaluate(() => document.activeElement.id === "p-resolution"), "Tab reaches resolution");
  await page.keyboard.type("64");
  await page.focus("#submit");
  await page.keyboard.press("Enter");
  const submitted = page.locator("#message.info .detail");
  await submitted.waitFor({ timeout: LONG });
  const id = (await submitted.textContent()).replace("job ", "").trim();
  check(/^[0-9a-f]{32}$/.test(id), `the page says the job's id (${id})`);
  const job = page.locator(`li[data-job="${id}"]`);
  await page.locator(`li[data-job="${id}"][data-status="succeeded"]`).waitFor({ timeout: LONG });
  check(true, "the job reaches succeeded on the page");
  const status = await (await fetch(`${base}/v1/jobs/${id}`)).json();
  check(status.params.quality === "draft" && status.params.resolution === 64, "the job has the parameters chosen");
  const factsText = await job.locator(".job-facts").textContent();
  check(factsText.includes(status.stats.elements.toLocaleString("en")) && factsText.includes("shots"), "its statistics are shown");

  // The preview: left wall red, right wall green.
  const img = job.locator("img");
  await img.waitFor();
  await page.waitForFunction((sel) => {
    const i = document.querySelector(sel);
    return i && i.complete && i.naturalWidth > 0;
  }, `li[data-job="${id}"] img`, { timeout: LONG });
  const preview = await colours(page, await img.screenshot());
  console.log("preview colours:", JSON.stringify(preview));
  walls(preview, "the preview");

  // The 3-D view, from a screenshot of its canvas.
  await job.getByRole("button", { name: "View in 3-D" }).click();
  await page.locator(`#viewer[data-job="${id}"]`).waitFor({ timeout: LONG });
  await page.evaluate(() => new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(r))));
  const shot = await page.locator("#viewer").screenshot();
  writeFileSync(join(out, "viewer.png"), shot);
  const view = await colours(page, shot);
  console.log("3-D view colours:", JSON.stringify(view));
  walls(view, "the WebGL view");
  // Orbit with the keyboard: the picture changes, Home brings it back.
  await page.focus("#viewer");
  await page.keyboard.press("ArrowRight");
  await page.keyboard.press("ArrowRight");
  await page.evaluate(() => new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(r))));
  const turned = await page.locator("#viewer").screenshot();
  check(!turned.equals(shot), "the arrow keys orbit the view");
  await page.screenshot({ path: join(out, "page.png"), fullPage: true });

  // A .gltf with its buffer beside it, chosen together: one multipart upload, the buffer
  // sent as the part its (nested, percent-encoded) URI names.
  await page.setInputFiles("#scene", [join(scenes, "cornell_box.gltf"), join(scenes, "cornell box.bin")]);
  await page.selectOption("#quality", "draft");
  await page.fill("#p-resolution", "32");
  await page.click("#submit");
  await page.locator("#message.info .title", { hasText: "Submitted cornell_box.gltf" }).waitFor({ timeout: LONG });
  const gltfId = (await page.locator("#message.info .detail").textContent()).replace("job ", "").trim();
  await page.locator(`li[data-job="${gltfId}"][data-status="succeeded"]`).waitFor({ timeout: LONG });
  check(true, "a .gltf chosen with its buffer file bakes (a multipart upload)");

  // A broken file: the problem's title and detail, as the API gives them, on the page.
  const broken = Buffer.from("glTF this is not a binary glTF file at all");
  const answer = await fetch(`${base}/v1/jobs`, {
    method: "POST",
    headers: { "content-type": "model/gltf-binary" },
    body: broken,
  });
  const problem = await answer.json();
  check(answer.status === 422 && problem.title && problem.detail, `the API refuses the broken file (${problem.title})`);
  await page.setInputFiles("#scene", { name: "broken.glb", mimeType: "model/gltf-binary", buffer: broken });
  await page.click("#submit");
  await page.locator("#message.error").waitFor({ timeout: LONG });
  const message = await page.locator("#message").textContent();
  check(message.includes(problem.title) && message.includes(problem.detail), `the page shows "${message}"`);
  check((await page.locator("#message").getAttribute("role")) === "alert", "the error is announced (role=alert)");

  // Cancel a running job, then delete it.
  await page.setInputFiles("#scene", join(scenes, "long.glb"));
  await page.selectOption("#quality", "high");
  await page.fill("#p-resolution", "");
  await page.click("#submit");
  await page.locator("#message.info .detail").waitFor({ timeout: LONG });
  const longId = (await page.locator("#message.info .detail").textContent()).replace("job ", "").trim();
  const longJob = page.locator(`li[data-job="${longId}"]`);
  await page.locator(`li[data-job="${longId}"][data-status="running"]`).waitFor({ timeout: LONG });
  await longJob.locator("progress").waitFor();
  check(true, "the long job runs, with a progress bar");
  await longJob.getByRole("button", { name: `Cancel job ${longId}` }).click();
  await page.locator(`li[data-job="${longId}"][data-status="cancelled"]`).waitFor({ timeout: LONG });
  check(true, "Cancel ends it as cancelled");
  await longJob.getByRole("button", { name: `Delete job ${longId}` }).click();
  await longJob.waitFor({ state: "detached", timeout: LONG });
  const gone = await fetch(`${base}/v1/jobs/${longId}`);
  check(gone.status === 404, "Delete removes it from the server");

  check(expected.length === 0, "the broken upload's 422 was the one network error logged");

  if (tokenBase) await withToken(context);
} catch (e) {
  failure = e;
} finally {
  await browser.close();
}
if (errors.length) {
  console.error(`${errors.length} error(s) in the page:\n${errors.join("\n")}`);
}
if (failure) {
  console.error(failure.stack || String(failure));
}
if (failure || errors.length) process.exit(1);
console.log("browser test passed");

/** The share of red and green pixels in the left and right thirds of a PNG screenshot,
 *  decoded by the browser itself (through a blob: URL, which the page's policy allows),
 *  and how many distinct colours it holds. */
async function colours(page, png) {
  return page.evaluate(async (b64) => {
    const bytes = Uint8Array.from(atob(b64), (c) => c.charCodeAt(0));
    const bitmap = await createImageBitmap(new Blob([bytes], { type: "image/png" }));
    const canvas = new OffscreenCanvas(bitmap.width, bitmap.height);
    const g = canvas.getContext("2d");
    g.drawImage(bitmap, 0, 0);
    const { data, width, height } = g.getImageData(0, 0, bitmap.width, bitmap.height);
    const share = { left: { red: 0, green: 0 }, right: { red: 0, green: 0 } };
    const distinct = new Set();
    let n = { left: 0, right: 0 };
    for (let y = Math.floor(height * 0.2); y < height * 0.8; y++) {
      for (let x = 0; x < width; x++) {
        const side = x < width / 3 ? "left" : x >= (2 * width) / 3 ? "right" : null;
        const [r, gr, b] = [data[(y * width + x) * 4], data[(y * width + x) * 4 + 1], data[(y * width + x) * 4 + 2]];
        distinct.add((r >> 3) * 1024 + (gr >> 3) * 32 + (b >> 3));
        if (!side) continue;
        n[side]++;
        if (r > 40 && r > 1.6 * gr && r > 1.6 * b) share[side].red++;
        if (gr > 40 && gr > 1.3 * r && gr > 1.3 * b) share[side].green++;
      }
    }
    for (const side of ["left", "right"]) {
      share[side].red /= n[side];
      share[side].green /= n[side];
    }
    return { ...share, distinct: distinct.size, width, height };
  }, png.toString("base64"));
}

/** The page on a server that requires a token: it asks for it, and once given uses it for
 *  every request (no event streams then: the list's polling follows the job). */
async function withToken(context) {
  const page = await context.newPage();
  page.on("pageerror", (e) => errors.push(`page error: ${e.message}`));
  page.on("console", (m) => {
    // Until the token is given, every poll's 401 is logged by Chromium as a failed load.
    if (m.type() !== "error" || /status of 401/.test(m.text())) return;
    errors.push(`console error (token page): ${m.text()}`);
  });
  await page.goto(tokenBase + "/");
  await page.locator("#token-panel:not([hidden])").waitFor({ timeout: LONG });
  check(await page.evaluate(() => document.activeElement.id === "token"), "a 401 asks for the token, focused");
  const message = await page.locator("#message").textContent();
  check(message.includes("Token required"), `the 401's problem is shown ("${message}")`);
  await page.keyboard.type(token);
  await page.keyboard.press("Enter");
  await page.locator("#token-panel[hidden]").waitFor({ state: "attached", timeout: LONG });
  await page.setInputFiles("#scene", join(scenes, "cornell_box.glb"));
  await page.selectOption("#quality", "draft");
  await page.click("#submit");
  const submitted = page.locator("#message.info .detail");
  await page.locator("#message.info .title", { hasText: "Submitted" }).waitFor({ timeout: LONG });
  const id = (await submitted.textContent()).replace("job ", "").trim();
  await page.locator(`li[data-job="${id}"][data-status="succeeded"]`).waitFor({ timeout: LONG });
  check(true, "with the token, a job is submitted and followed to succeeded");
  await page.waitForFunction((sel) => {
    const i = document.querySelector(sel);
    return i && i.complete && i.naturalWidth > 0 && i.src.startsWith("blob:");
  }, `li[data-job="${id}"] img`, { timeout: LONG });
  const img = page.locator(`li[data-job="${id}"] img`);
  walls(await colours(page, await img.screenshot()), "the preview fetched with the token");
  await page.close();
}

function walls(c, what) {
  check(c.distinct > 20, `${what} is not blank (${c.distinct} distinct colours)`);
  check(c.left.red > 0.15 && c.left.green < 0.02, `${what}: the left wall is red`);
  check(c.right.green > 0.15 && c.right.red < 0.02, `${what}: the right wall is green`);
}
