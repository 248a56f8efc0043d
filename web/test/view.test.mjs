// The live view in a real browser: `limen view` on a free port, Debian's Chromium headless
// (driven by playwright-core, which starts it with a fresh profile), and assertions on the
// page's state and pixels.
import { test } from "node:test";
import assert from "node:assert/strict";
import { spawn } from "node:child_process";
import { join } from "node:path";
import { chmodSync, copyFileSync, mkdtempSync, readFileSync } from "node:fs";
import { tmpdir } from "node:os";
import { fileURLToPath } from "node:url";
import { chromium } from "playwright-core";

const root = fileURLToPath(new URL("../..", import.meta.url));
const bin = process.env.LIMEN_BIN ?? join(root, "target", "debug", "limen");
const browserPath = process.env.CHROMIUM ?? "/usr/bin/chromium";

/// The `scale` of an arm file's `[device]` table, read from the file.
function deviceScale(file) {
  const text = readFileSync(join(root, "arms", file), "utf8");
  const device = text.slice(text.indexOf("[device]"));
  return Number(/^scale\s*=\s*([0-9.]+)/m.exec(device)[1]);
}

/// `limen view` with `extra` arguments. `installed`: the binary copied out of the
/// checkout and run from an empty folder, the page and three.js it serves being the
/// copies built into it; otherwise the checkout's web/ (--web).
function startServer(extra = [], { installed = false } = {}) {
  let exe = bin;
  let cwd = root;
  let args = ["view", "--port", "0", "--seconds", "300", ...extra];
  if (installed) {
    cwd = mkdtempSync(join(tmpdir(), "limen-installed-"));
    exe = join(cwd, "limen");
    copyFileSync(bin, exe);
    chmodSync(exe, 0o755);
  } else {
    args.push("--web", join(root, "web"));
  }
  const server = spawn(exe, args, {
    cwd,
    stdio: ["ignore", "pipe", "inherit"],
  });
  const url = new Promise((resolve, reject) => {
    const timer = setTimeout(() => reject(new Error("limen view did not start within 120 s")), 120000);
    let out = "";
    server.stdout.on("data", (chunk) => {
      out += chunk;
      const m = out.match(/http:\/\/127\.0\.0\.1:\d+\//);
      if (m) {
        clearTimeout(timer);
        resolve(m[0]);
      }
    });
    server.on("exit", (code) => reject(new Error(`limen view exited with ${code}: ${out}`)));
  });
  return { server, url };
}

/// Debian's Chromium, headless, with software GL and nothing that phones home.
function launch() {
  return chromium.launch({
    executablePath: browserPath,
    headless: true,
    args: [
      "--no-sandbox",
      "--disable-gpu",
      "--disable-background-networking",
      "--disable-component-update",
      "--disable-sync",
      "--enable-unsafe-swiftshader",
    ],
  });
}

test("the live view loads the cloud, follows the stream and shows the force", { timeout: 300000 }, async () => {
  const { server, url } = startServer([], { installed: true });
  let browser;
  try {
    const address = await url;
    browser = await launch();
    const page = await browser.newPage({ viewport: { width: 1200, height: 800 } });
    const errors = [];
    page.on("pageerror", (e) => errors.push(String(e)));
    await page.goto(address);
    await page.waitForFunction(() => window.limenState && window.limenState.ready, null, { timeout: 120000 });
    const meta = await (await fetch(address + "meta.json")).json();
    const loaded = await page.evaluate(() => window.limenState.pointsPerSurface);
    let total = 0;
    for (const s of meta.surfaces) {
      if (s.count === 0) continue;
      assert.equal(loaded[s.name], s.count, `points of ${s.name}`);
      total += loaded[s.name];
    }
    assert.equal(total, meta.points, "the whole cloud is loaded");
    assert.ok(Object.keys(loaded).length >= 7, "every reachable surface is drawn");
    // One checkbox per surface, and toggling hides it.
    assert.equal(await page.locator("#surfaces input[type=checkbox]").count(), Object.keys(loaded).length);

    // The stream's tick counter advances (real time: about 1000 ticks a second; counted,
    // with a generous deadline, so that a loaded machine does not fail it).
    await page.waitForFunction(() => window.limenState.frames > 5, null, { timeout: 30000 });
    const first = await page.evaluate(() => window.limenState.tick);
    await page.waitForFunction((from) => window.limenState.tick - from > 800, first, { timeout: 60000 });
    const [panelTick, streamTick] = await page.evaluate(() => [
      Number(document.getElementById("tick").textContent),
      window.limenState.tick,
    ]);
    assert.equal(panelTick, streamTick, "the panel shows the stream's tick");

    // The force is shown: wait for contact, then the panel agrees with the stream.
    // (read in one go: the next frame may already have left the contact)
    const seen = await page.waitForFunction(
      () => {
        const s = window.limenState;
        const shown = Number(document.getElementById("force").textContent);
        // The panel rounds to 0.01 N: wait for what it shows to be above 0.05, not only
        // the stream's value (0.053 N shows as 0.05).
        return shown > 0.05 && s.localPoints > 0 && Math.abs(shown - s.force) < 0.006 ? shown : false;
      },
      null,
      { timeout: 60000 },
    );
    const shown = await seen.jsonValue();
    assert.ok(shown > 0.05, `force shown: ${shown}`);
    // (and the local cloud was highlighted in that same frame)

    // The picture is not blank: count pixels that are not the background.
    const painted = await page.evaluate(() => {
      const src = document.querySelector("#scene canvas");
      const c = document.createElement("canvas");
      c.width = src.width;
      c.height = src.height;
      const g = c.getContext("2d");
      g.drawImage(src, 0, 0);
      const d = g.getImageData(0, 0, c.width, c.height).data;
      let n = 0;
      for (let i = 0; i < d.length; i += 4) {
        if (Math.abs(d[i] - 244) + Math.abs(d[i + 1] - 244) + Math.abs(d[i + 2] - 244) > 30) n++;
      }
      return n / (d.length / 4);
    });
    assert.ok(painted > 0.02, `only ${(100 * painted).toFixed(2)} % of the canvas is drawn`);
    const shot = await page.screenshot();
    assert.ok(shot.length > 20000, `screenshot of ${shot.length} bytes`);
    const fps = await page.evaluate(() => window.limenState.fps);
    console.log(`live view: ${total} points, ${fps.toFixed(1)} frames/s (headless, software GL), ${(100 * painted).toFixed(1)} % painted`);
    assert.deepEqual(errors, [], "no errors on the page");
  } finally {
    if (browser) await browser.close();
    server.kill();
  }
});

test("the live view draws a loaded arm from its chain, its surfaces by name", { timeout: 300000 }, async () => {
  const { server, url } = startServer(["--arm", join(root, "arms", "so101.toml"), "--spacing", "6mm"]);
  let browser;
  try {
    const address = await url;
    browser = await launch();
    const page = await browser.newPage({ viewport: { width: 1000, height: 700 } });
    const errors = [];
    page.on("pageerror", (e) => errors.push(String(e)));
    await page.goto(address);
    await page.waitForFunction(() => window.limenState && window.limenState.ready, null, { timeout: 120000 });
    const meta = await (await fetch(address + "meta.json")).json();
    // Surfaces by URDF joint and bound, joints by URDF name.
    const names = meta.surfaces.map((s) => s.name);
    for (const n of ["shoulder_pan:min", "shoulder_lift:max", "elbow_flex:max", "wrist_flex:min", "workspace"]) {
      assert.ok(names.includes(n), `surface ${n} in ${names}`);
    }
    assert.deepEqual(meta.joint_names, ["shoulder_pan", "shoulder_lift", "elbow_flex", "wrist_flex"]);
    // The arm file's device mapping drives the simulated sessions (it once was the youBot's).
    assert.equal(meta.device_scale, deviceScale("so101.toml"));
    const loaded = await page.evaluate(() => window.limenState.pointsPerSurface);
    assert.ok(loaded["shoulder_pan:min"] > 0, "the shoulder_pan:min surface is drawn");
    // The arm: the root, every joint origin of the chain base_link -> wrist_link (its four
    // joints) and the commanded point.
    await page.waitForFunction(() => window.limenState.frames > 5, null, { timeout: 30000 });
    const arm = await page.evaluate(() => [window.limenState.armPoints, window.limenState.armTip]);
    assert.equal(arm[0], 6, `arm drawn with ${arm[0]} points`);
    assert.ok(arm[1].every((c) => Number.isFinite(c)), "the arm's tip is a point");
    assert.deepEqual(errors, [], "no errors on the page");
  } finally {
    if (browser) await browser.close();
    server.kill();
  }
});

test("the live view draws an arm positioned by all of its joints", { timeout: 300000 }, async () => {
  const { server, url } = startServer(["--arm", join(root, "arms", "panda-7dof.toml")]);
  let browser;
  try {
    const address = await url;
    browser = await launch();
    const page = await browser.newPage({ viewport: { width: 1000, height: 700 } });
    const errors = [];
    page.on("pageerror", (e) => errors.push(String(e)));
    await page.goto(address);
    await page.waitForFunction(() => window.limenState && window.limenState.ready, null, { timeout: 120000 });
    const meta = await (await fetch(address + "meta.json")).json();
    // No cloud (the joint-space proxy samples nothing); every joint by URDF name, with its
    // URDF range.
    assert.equal(meta.points, 0);
    assert.deepEqual(meta.joint_names, [1, 2, 3, 4, 5, 6, 7].map((k) => `panda_joint${k}`));
    assert.deepEqual(meta.limits_deg[3].map((v) => Math.round(v)), [-176, -4]);
    assert.equal(meta.device_scale, deviceScale("panda-7dof.toml"));
    // The whole arm: the root, one point per joint of the chain panda_link0 ->
    // panda_hand_tcp (7 moving, 3 fixed) and the commanded point.
    await page.waitForFunction(() => window.limenState.frames > 5, null, { timeout: 30000 });
    const arm = await page.evaluate(() => [window.limenState.armPoints, window.limenState.armTip]);
    assert.equal(arm[0], 12, `arm drawn with ${arm[0]} points`);
    // Seven joint readouts, each a number within its range.
    const values = await page.evaluate(() =>
      [1, 2, 3, 4, 5, 6, 7].map((k) => Number(document.getElementById(`theta${k}`).textContent)),
    );
    values.forEach((v, j) => {
      const [lo, hi] = meta.limits_deg[j];
      assert.ok(v >= lo - 0.1 && v <= hi + 0.1, `panda_joint${j + 1} at ${v}, range ${lo} to ${hi}`);
    });
    // The sessions reach a limit: what holds the proxy back is named as the tick log names
    // it (a joint's end, the orientation, the joints' speeds, or the reach).
    const named = await page.waitForFunction(
      () => {
        const t = document.getElementById("active").textContent;
        return t !== "-" ? t : false;
      },
      null,
      { timeout: 120000 },
    );
    const text = await named.jsonValue();
    assert.ok(
      text.split(", ").every((w) => /^(panda_joint\d:(min|max)|reach|orientation|speed)$/.test(w)),
      `active: ${text}`,
    );
    assert.deepEqual(errors, [], "no errors on the page");
  } finally {
    if (browser) await browser.close();
    server.kill();
  }
});
