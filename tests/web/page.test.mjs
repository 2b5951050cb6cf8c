// The browser client in a real headless browser (Debian's Chromium through puppeteer-core,
// no browser download) against a real `relit serve --http 127.0.0.1:0`: the page opens the
// demo cache, a dragged slider changes the canvas, mute/solo and shadow switches change it and
// switching back gives the same settled frame bit for bit, a click places the highlight (GetRig
// reads the light's new position), undo returns the previous frame bit for bit, the saved rig
// rendered by `relit render` equals the page's settled frame, a wrong token is shown, and a
// killed server shows "disconnected" and is reconnected to when it is back. Each test saves a
// screenshot into RELIT_WEB_SHOTS. Run by ctest (`web_page`): node --test tests/web.
import assert from "node:assert/strict";
import { spawn, spawnSync } from "node:child_process";
import { mkdirSync, mkdtempSync, readFileSync, rmSync, writeFileSync } from "node:fs";
import { createRequire } from "node:module";
import { tmpdir } from "node:os";
import { join } from "node:path";
import { after, before, test } from "node:test";

const RELIT = process.env.RELIT_BIN;
const MODULES = process.env.RELIT_WEB_NODE_MODULES;
const SHOTS = process.env.RELIT_WEB_SHOTS || join(tmpdir(), "relit-web-shots");
const CHROMIUM = process.env.RELIT_CHROMIUM || "/usr/bin/chromium";
assert.ok(RELIT && MODULES, "RELIT_BIN and RELIT_WEB_NODE_MODULES must be set (ctest sets them)");
const require = createRequire(join(MODULES, "noop.js"));
const puppeteer = require("puppeteer-core");
const { PNG } = require("pngjs");

const root = mkdtempSync(join(tmpdir(), "relit-web-"));
mkdirSync(SHOTS, { recursive: true });
let browser;

function relit(args) {
  const r = spawnSync(RELIT, args, { encoding: "utf8" });
  assert.equal(r.status, 0, `relit ${args.join(" ")}:\n${r.stdout}${r.stderr}`);
  return r.stdout;
}

/** Starts `relit serve --http ADDR` on the root; resolves to { proc, url }. */
function serve(extra = [], addr = "127.0.0.1:0", env = {}) {
  return new Promise((resolve, reject) => {
    const proc = spawn(RELIT, ["serve", "--http", addr, "--root", root, ...extra], {
      stdio: ["ignore", "pipe", "pipe"],
      env: { ...process.env, ...env },
    });
    let out = "";
    const timer = setTimeout(() => reject(new Error(`relit serve did not start:\n${out}`)), 60000);
    proc.stdout.on("data", (d) => {
      out += d;
      const m = out.match(/web client at (http:\/\/[^ ]+\/)/);
      if (m) {
        clearTimeout(timer);
        resolve({ proc, url: m[1] });
      }
    });
    proc.stderr.on("data", (d) => (out += d));
    proc.on("exit", (code) => reject(new Error(`relit serve exited ${code}:\n${out}`)));
  });
}

function stop(server) {
  return new Promise((resolve) => {
    if (server.proc.exitCode !== null) return resolve();
    server.proc.removeAllListeners("exit");
    server.proc.on("exit", () => resolve());
    server.proc.kill("SIGKILL");
  });
}

before(async () => {
  relit(["bake", "--quiet", "--scene", "demo", "--res", "96x40", "--spp", "1", "--ao-samples", "0", "--out", join(root, "demo.exr")]);
  browser = await puppeteer.launch({
    executablePath: CHROMIUM,
    headless: true,
    args: ["--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage"],
  });
});

after(async () => {
  if (browser) await browser.close();
  rmSync(root, { recursive: true, force: true });
});

async function openPage(url, hash = "cache=demo.exr") {
  const page = await browser.newPage();
  await page.setViewport({ width: 1280, height: 720 });
  page.on("pageerror", (e) => console.error("page error:", e.message));
  await page.goto(`${url}#${hash}`);
  return page;
}

/** Runs `body(page)` on the page of a fresh `relit serve --http`; closes both after. */
async function withPage(body, serveArgs = [], env = {}) {
  const server = await serve(serveArgs, "127.0.0.1:0", env);
  const page = await openPage(server.url);
  try {
    await body(page);
  } finally {
    await page.close();
    await stop(server);
  }
}

const frames = (page) => page.$eval("#canvas", (c) => Number(c.dataset.frames));

/** Waits for a settled frame that includes every edit sent so far; returns its pixels. */
async function settled(page) {
  await page.waitForFunction(
    () => window.relit.lastFrame && window.relit.lastFrame.settled && window.relit.lastFrame.edit >= window.relit.editId,
    { timeout: 60000 },
  );
  return page.evaluate(() => window.relitApi.pixels());
}

async function opened(page) {
  await page.waitForFunction(() => document.getElementById("status").textContent.startsWith("connected"), { timeout: 30000 });
  await page.click("#open");
  await page.waitForFunction(() => Number(document.getElementById("canvas").dataset.frames) > 0, { timeout: 60000 });
  return settled(page);
}

async function selectLight(page, name) {
  await page.click(`#lights tr[data-light="${name}"] td.name`);
  await page.waitForSelector(`#inspector input[data-field="intensity"]`);
}

const shot = (page, name) => page.screenshot({ path: join(SHOTS, `${name}.png`) });
const differ = (a, b) => a.length === b.length && a.some((v, i) => v !== b[i]);
/** Bit for bit, with a short message (how many bytes differ, the first) instead of a dump. */
function same(actual, expected, what) {
  assert.equal(actual.length, expected.length, `${what}: sizes`);
  const bad = actual.reduce((n, v, i) => n + (v !== expected[i]), 0);
  const first = actual.findIndex((v, i) => v !== expected[i]);
  assert.equal(bad, 0, `${what}: ${bad} bytes differ, the first at byte ${first} (${actual[first]} vs ${expected[first]})`);
}

test("open the demo cache, drag the intensity slider, the canvas changes; undo returns the frame bit for bit", () =>
  withPage(async (page) => {
    const first = await opened(page);
    await shot(page, "opened");
    await selectLight(page, "key");
    const slider = await page.$(`#inspector input[data-field="intensity"]`);
    const box = await slider.boundingBox();
    // A real drag: press on the thumb's side, move in steps, release.
    await page.mouse.move(box.x + 2, box.y + box.height / 2);
    await page.mouse.down();
    for (let i = 1; i <= 8; i++) await page.mouse.move(box.x + (box.width * i) / 10, box.y + box.height / 2);
    await page.mouse.up();
    const dragged = await settled(page);
    assert.ok(differ(first, dragged), "the drag changed the canvas");
    await shot(page, "dragged");
    await page.click("#undo");
    const undone = await settled(page);
    same(undone, first, "undo gives the frame before the drag, bit for bit");
    await page.click("#redo");
    same(await settled(page), dragged, "redo gives the dragged frame again");
  }));

test("mute, solo and the shadow switch change the frame; switching back restores it", () =>
  withPage(async (page) => {
    const first = await opened(page);
    for (const flag of ["mute", "solo"]) {
      await page.click(`#lights tr[data-light="key"] input[data-flag="${flag}"]`);
      const on = await settled(page);
      assert.ok(differ(first, on), `${flag} changed the frame`);
      await shot(page, flag);
      await page.click(`#lights tr[data-light="key"] input[data-flag="${flag}"]`);
      same(await settled(page), first, `un-${flag} restores the frame`);
    }
    await selectLight(page, "key");
    await page.click(`#inspector input[data-component="shadow"]`);
    const unshadowed = await settled(page);
    assert.ok(differ(first, unshadowed), "switching the key's shadow off changed the frame");
    await shot(page, "shadow-off");
    await page.click("#undo");
    same(await settled(page), first, "undoing it brings the shadow back");
  }));

test("a click places the highlight; GetRig has the new position; the saved rig renders the page's frame", () =>
  withPage(async (page) => {
    await opened(page);
    await selectLight(page, "key");
    const before = JSON.parse(await page.evaluate(() => window.relitApi.getRig()));
    const canvas = await page.$("#canvas");
    const box = await canvas.boundingBox();
    // The painted sphere of the demo (pixel (20, 18) of 96 x 40).
    await page.mouse.click(box.x + ((20 + 0.5) / 96) * box.width, box.y + ((18 + 0.5) / 40) * box.height);
    await page.waitForFunction(() => window.relit.undo.length > 0, { timeout: 30000 });
    const frame = await settled(page);
    const after = JSON.parse(await page.evaluate(() => window.relitApi.getRig()));
    const pos = (rig) => rig.lights.find((l) => l.name === "key").position;
    assert.notDeepEqual(pos(after), pos(before), "the key moved");
    await shot(page, "placed");
    // The saved rig, rendered by relit render, is the page's settled frame.
    writeFileSync(join(root, "saved.json"), JSON.stringify(after));
    relit(["render", "--cache", join(root, "demo.exr"), "--rig", join(root, "saved.json"), "--out", join(root, "render.png")]);
    // The page holds RGBA8 with colour premultiplied (shown with alpha 255); relit render's
    // PNG has straight alpha: where coverage is full (alpha 255) they are the same bytes.
    const png = PNG.sync.read(readFileSync(join(root, "render.png")));
    assert.equal(png.width * png.height * 4, frame.length);
    let full = 0;
    for (let i = 0; i < frame.length; i += 4) {
      if (png.data[i + 3] !== 255) continue;
      full++;
      for (let c = 0; c < 3; c++) assert.equal(frame[i + c], png.data[i + c], `pixel ${i / 4} channel ${c}`);
    }
    assert.ok(full > (0.9 * frame.length) / 4, `${full} fully covered pixels compared`);
  }));

test("a wrong token is shown as the server's refusal", async () => {
  const server = await serve(["--token", "sesame"]);
  const page = await openPage(server.url, "token=wrong&cache=demo.exr");
  try {
    await page.waitForFunction(() => document.getElementById("status").textContent.includes("token"), { timeout: 30000 });
    const error = await page.$eval("#error", (e) => e.textContent);
    assert.match(error, /AUTH/);
    await shot(page, "wrong-token");
    // The right token works.
    const ok = await openPage(server.url, "token=sesame&cache=demo.exr");
    await opened(ok);
    await ok.close();
  } finally {
    await page.close();
    await stop(server);
  }
});

test("a killed server shows disconnected; the page reconnects and restores the session", async () => {
  let server = await serve();
  const addr = server.url.replace("http://", "").replace(/\/$/, "");
  const page = await openPage(server.url);
  try {
    const first = await opened(page);
    await stop(server);
    await page.waitForFunction(() => document.getElementById("status").textContent.includes("disconnected"), { timeout: 30000 });
    await shot(page, "disconnected");
    server = await serve([], addr);
    await page.waitForFunction(() => window.relit.session > 0 && document.getElementById("status").textContent.includes("lights"), { timeout: 60000 });
    const n = await frames(page);
    same(await settled(page), first, "the restored session renders the same frame");
    assert.ok((await frames(page)) >= n);
    await shot(page, "reconnected");
  } finally {
    await page.close();
    await stop(server);
  }
});

const canvasPixels = (page) =>
  page.evaluate(() => {
    const c = document.getElementById("canvas");
    return Array.from(c.getContext("2d").getImageData(0, 0, c.width, c.height).data);
  });

test("the A/B wipe shows the snapshot left of the divider and the live frame right of it", () =>
  withPage(async (page) => {
    const a = await opened(page);
    await page.click("#snap");
    await page.click(`#lights tr[data-light="key"] input[data-flag="mute"]`);
    const live = await settled(page);
    assert.ok(differ(a, live), "muting the key changed the frame");
    // The divider at 30 % of the width (its slider), then dragged to 70 % with the mouse.
    for (const [how, at] of [["slider", 0.3], ["drag", 0.7]]) {
      if (how === "slider") {
        await page.$eval("#wipe", (s, v) => {
          s.value = String(v);
          s.dispatchEvent(new Event("input", { bubbles: true }));
        }, at);
      } else {
        const box = await (await page.$("#canvas")).boundingBox();
        const undo = await page.evaluate(() => window.relit.undo.length);
        await page.mouse.move(box.x + 0.3 * box.width, box.y + box.height / 2);
        await page.mouse.down();
        for (let i = 1; i <= 4; i++) await page.mouse.move(box.x + (0.3 + (0.4 * i) / 4) * box.width, box.y + box.height / 2);
        await page.mouse.up();
        assert.equal(await page.evaluate(() => window.relit.undo.length), undo, "dragging the divider places no light");
      }
      const wipe = await page.evaluate(() => window.relit.wipe);
      assert.ok(Math.abs(wipe - at) < 0.02, `${how}: the wipe is at ${wipe}, wanted ${at}`);
      const shown = await canvasPixels(page);
      const split = Math.round(wipe * 96);
      const expected = a.map((v, i) => ((i / 4) % 96 < split ? v : live[i]));
      same(shown, expected, `${how}: A left of column ${split}, the live frame right of it`);
      await shot(page, `wipe-${how}`);
    }
    // Off: the live frame alone.
    await page.click("#wipe-on");
    same(await canvasPixels(page), live, "the wipe off shows the live frame");
  }));

test("the cache browser lists folders and caches under the root; a click opens another cache", async () => {
  mkdirSync(join(root, "shots", "sq010"), { recursive: true });
  relit(["bake", "--quiet", "--scene", "demo", "--res", "64x32", "--spp", "1", "--ao-samples", "0", "--out", join(root, "shots", "sq010", "other.exr")]);
  // A rendered frame is an EXR but no cache: listed, and said to be none.
  writeFileSync(join(root, "shots", "rig.json"), JSON.stringify({ relit_rig: 1, lights: [{ name: "k", type: "omni", position: [0, 3, 3] }] }));
  relit(["render", "--cache", join(root, "demo.exr"), "--rig", join(root, "shots", "rig.json"), "--out", join(root, "shots", "frame.exr")]);
  const server = await serve();
  const page = await openPage(server.url);
  try {
    await opened(page);
    await page.click("#browse");
    await page.waitForSelector('#browser-list tr[data-path="shots"]');
    const top = await page.$$eval("#browser-list tr", (rows) => rows.map((r) => r.dataset.path));
    assert.ok(top.includes("demo.exr") && top.indexOf("shots") < top.indexOf("demo.exr"), `folders first: ${top}`);
    await page.click('#browser-list tr[data-path="shots"]');
    await page.waitForSelector('#browser-list tr[data-path="shots/frame.exr"]');
    const bad = await page.$eval('#browser-list tr[data-path="shots/frame.exr"]', (r) => [r.className, r.textContent]);
    assert.equal(bad[0], "bad", "a frame is not a cache");
    assert.match(bad[1], /not a cache/);
    await shot(page, "browser");
    await page.click('#browser-list tr[data-path="shots/sq010"]');
    await page.waitForSelector('#browser-list tr[data-path="shots/sq010/other.exr"]');
    const info = await page.$eval('#browser-list tr[data-path="shots/sq010/other.exr"]', (r) => r.textContent);
    assert.match(info, /64 × 32/);
    await page.click('#browser-list tr[data-path="shots/sq010/other.exr"]');
    await page.waitForFunction(() => document.getElementById("canvas").width === 64 && window.relit.lastFrame.pixels.length === 64 * 32 * 4, { timeout: 60000 });
    await settled(page);
    assert.match(await page.$eval("#status", (e) => e.textContent), /shots\/sq010\/other\.exr: 64 x 32/);
    assert.ok(await page.$eval("#browser", (e) => e.hidden), "the browser closes");
    await shot(page, "browsed");
  } finally {
    await page.close();
    await stop(server);
  }
});

test("blockers and linking are edited with controls: a blocker darkens, a picked object is excluded", () =>
  withPage(async (page) => {
    const first = await opened(page);
    await selectLight(page, "key");
    const rig = async () => JSON.parse(await page.evaluate(() => window.relitApi.getRig())).lights.find((l) => l.name === "key");
    await page.click('#inspector input[data-component="blockers"]');
    await page.waitForSelector('#inspector fieldset[data-blocker="0"]');
    const blocked = await settled(page);
    assert.ok(differ(first, blocked), "a blocker in the beam changed the frame");
    // Wider: the number field of the first blocker's width.
    const width = await page.$('#inspector fieldset[data-blocker="0"] input[data-number="width"]');
    await width.click({ clickCount: 3 });
    await width.type("0.8");
    await width.press("Tab");
    await page.waitForFunction(() => window.relit.rig.lights.find((l) => l.name === "key").blockers[0].width === 0.8);
    const wider = await settled(page);
    assert.ok(differ(blocked, wider), "a wider blocker changed the frame");
    assert.equal((await rig()).blockers[0].width, 0.8, "GetRig has the blocker's new width");
    await shot(page, "blocker");
    // Remove it: the frame is the first one again.
    await page.click('#inspector fieldset[data-blocker="0"] legend button');
    await page.waitForFunction(() => !window.relit.rig.lights.find((l) => l.name === "key").blockers.length);
    same(await settled(page), first, "without the blocker the frame is the first one");
    // Linking: hover the sphere, switch linking on, exclude the picked object.
    const box = await (await page.$("#canvas")).boundingBox();
    await page.mouse.move(box.x + ((20 + 0.5) / 96) * box.width, box.y + ((18 + 0.5) / 40) * box.height);
    await page.waitForFunction(() => window.relit.picked && window.relit.picked.id > 0, { timeout: 30000 });
    const picked = await page.evaluate(() => window.relit.picked);
    await page.click('#inspector input[data-component="linking"]');
    await page.waitForSelector('#inspector .links[data-field="exclude"] button');
    same(await settled(page), first, "an empty exclude list changes nothing");
    await page.$$eval('#inspector .links[data-field="exclude"] button', (bs) => bs.find((b) => b.textContent === "+ picked").click());
    await page.waitForFunction(() => (window.relit.rig.lights.find((l) => l.name === "key").exclude || []).length === 1);
    const excluded = await settled(page);
    assert.ok(differ(first, excluded), "excluding the sphere from the key changed the frame");
    assert.deepEqual((await rig()).exclude, [picked.name || picked.id], "GetRig has the excluded object");
    await shot(page, "linking");
  }));

test("under a frame budget a dragged light is previewed and the page says so; at rest the frame is full quality", () =>
  withPage(
    async (page) => {
      const first = await opened(page);
      assert.equal(await page.$eval("#quality", (q) => q.textContent), "full quality");
      await selectLight(page, "key");
      const slider = await page.$(`#inspector input[data-field="intensity"]`);
      const box = await slider.boundingBox();
      await page.mouse.move(box.x + 2, box.y + box.height / 2);
      await page.mouse.down();
      for (let i = 1; i <= 4; i++) await page.mouse.move(box.x + (box.width * i) / 10, box.y + box.height / 2);
      // 0.001 ms: no frame fits; RELIT_PREVIEW_FACTOR (for tests) makes every frame of the drag
      // a preview at 1/8, whichever factor this machine's timings would choose. (The page keeps
      // the last preview it showed: the settle may replace it before a poll sees it.)
      await page.waitForFunction(() => window.relit.lastPreview, { timeout: 30000 });
      assert.deepEqual(await page.evaluate(() => window.relit.lastPreview), { light: "key", factor: 8, text: "preview: key at 1/8" });
      await shot(page, "budget-preview");
      await page.mouse.up();
      const rested = await settled(page);
      assert.equal(await page.$eval("#canvas", (c) => c.dataset.reduced), "0");
      assert.equal(await page.$eval("#quality", (q) => q.textContent), "full quality");
      assert.ok(differ(first, rested), "the drag changed the frame");
    },
    ["--frame-budget-ms", "0.001"],
    { RELIT_PREVIEW_FACTOR: "8" },
  ));
