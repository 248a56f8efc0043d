// The live view of a real bridge session: `limen serve --view 0`, a device replayed from
// this process over UDP (protocol v4, no key, loopback), the page in headless Chromium
// following the bridge's own ticks.
import { test } from "node:test";
import assert from "node:assert/strict";
import { spawn } from "node:child_process";
import { createSocket } from "node:dgram";
import { randomBytes } from "node:crypto";
import { join } from "node:path";
import { fileURLToPath } from "node:url";
import { chromium } from "playwright-core";

const root = fileURLToPath(new URL("../..", import.meta.url));
const bin = process.env.LIMEN_BIN ?? join(root, "target", "debug", "limen");
const browserPath = process.env.CHROMIUM ?? "/usr/bin/chromium";
const MAGIC = 0x4e4d494c;
const VERSION = 4;

/// A header, the body and a zero trailer (session, tag), docs/protocol.md.
function datagram(kind, seq, bodyLength, session) {
  const b = Buffer.alloc(12 + bodyLength + 24);
  b.writeUInt32LE(MAGIC, 0);
  b.writeUInt8(VERSION, 4);
  b.writeUInt8(kind, 5);
  b.writeUInt16LE(0, 6);
  b.writeUInt32LE(seq >>> 0, 8);
  b.writeBigUInt64LE(session, b.length - 24);
  return b;
}

test("limen serve --view shows the device's live session", { timeout: 300000 }, async () => {
  const server = spawn(bin, ["serve", "--bind", "127.0.0.1:0", "--view", "0", "--renderer", "cloud", "--spacing", "5mm"], {
    stdio: ["ignore", "pipe", "inherit"],
    env: Object.fromEntries(Object.entries(process.env).filter(([k]) => k !== "LIMEN_KEY")),
  });
  const device = createSocket("udp4");
  let browser;
  try {
    const { udp, view } = await new Promise((resolve, reject) => {
      const timer = setTimeout(() => reject(new Error("limen serve did not print its addresses within 120 s")), 120000);
      let out = "";
      server.stdout.on("data", (chunk) => {
        out += chunk;
        const u = out.match(/udp:\/\/(127\.0\.0\.1):(\d+)/);
        const v = out.match(/view: open (http:\/\/127\.0\.0\.1:\d+\/)/);
        if (u && v) {
          clearTimeout(timer);
          resolve({ udp: { host: u[1], port: Number(u[2]) }, view: v[1] });
        }
      });
      server.on("exit", (code) => reject(new Error(`limen serve exited with ${code}: ${out}`)));
    });
    await new Promise((resolve) => device.bind(0, "127.0.0.1", resolve));
    const replies = [];
    let helloReply = null;
    device.on("message", (m) => {
      if (m.readUInt32LE(0) !== MAGIC || m.readUInt8(4) !== VERSION) return;
      if (m.readUInt8(5) === 7) helloReply = m;
      // Replies to states (not the watchdog's, flag bit 0).
      if (m.readUInt8(5) === 2 && (m.readUInt8(151) & 1) === 0) replies.push(m.readUInt32LE(8));
    });
    // The hello: ask until the session comes.
    const nonce = randomBytes(8).readBigUInt64LE(0);
    const hello = datagram(6, 0, 8, 0n);
    hello.writeBigUInt64LE(nonce, 12);
    for (let k = 0; k < 200 && !helloReply; k++) {
      device.send(hello, udp.port, udp.host);
      await new Promise((r) => setTimeout(r, 50));
    }
    assert.ok(helloReply, "no hello reply");
    assert.equal(helloReply.readBigUInt64LE(12), nonce);
    const session = helloReply.readBigUInt64LE(helloReply.length - 24);

    browser = await chromium.launch({
      executablePath: browserPath,
      headless: true,
      args: ["--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update", "--disable-sync", "--enable-unsafe-swiftshader"],
    });
    const page = await browser.newPage({ viewport: { width: 1000, height: 700 } });
    const errors = [];
    page.on("pageerror", (e) => errors.push(String(e)));
    await page.goto(view);
    await page.waitForFunction(() => window.limenState && window.limenState.ready, null, { timeout: 120000 });

    // The device: at rest 1.5 s while the arm comes over from home, then out through the
    // workspace limit (device -z is the robot's +x), one state a millisecond or so.
    let seq = 1;
    const started = Date.now();
    let pushedHip = null;
    const sendUntil = async (ms, z) => {
      while (Date.now() - started < ms) {
        const s = datagram(1, seq, 32, session);
        s.writeBigUInt64LE(BigInt(seq) * 1000n, 12);
        s.writeDoubleLE(0, 20);
        s.writeDoubleLE(0, 28);
        s.writeDoubleLE(z(Date.now() - started), 36);
        device.send(s, udp.port, udp.host);
        seq++;
        await new Promise((r) => setTimeout(r, 1));
      }
    };
    await sendUntil(1500, () => 0);
    const restHip = await page.evaluate(() => window.limenState.hip);
    assert.equal(await page.evaluate(() => window.limenState.session), "bridge", "the page shows the bridge's session");
    // Pushing for up to a minute while the page is watched (stopped once it has seen it).
    let watching = true;
    const pushing = (async () => {
      const until = Date.now() - started + 60000;
      while (watching && Date.now() - started < until) {
        await sendUntil(Date.now() - started + 100, (t) => -0.07 * Math.min(1, (t - 1500) / 600));
      }
    })();
    // The page follows: the HIP pushed out (robot +x), a force shown.
    const seen = await page.waitForFunction(
      (x0) => {
        const s = window.limenState;
        const shown = Number(document.getElementById("force").textContent);
        return s.hip && s.hip[0] > x0 + 0.2 && s.force > 0.1 && Math.abs(shown - s.force) < 0.006 ? s.hip : false;
      },
      restHip[0],
      { timeout: 60000 },
    );
    pushedHip = await seen.jsonValue();
    watching = false;
    await pushing;
    assert.ok(pushedHip[0] > restHip[0] + 0.2, `the HIP went from ${restHip} to ${pushedHip}`);
    // The bridge answered the device all along (the page never held it up).
    const sent = seq - 1;
    await new Promise((r) => setTimeout(r, 300));
    const answered = new Set(replies).size;
    assert.ok(answered >= sent - 5, `${answered} of ${sent} states answered`);
    assert.deepEqual(errors, [], "no errors on the page");
    console.log(`serve --view: ${sent} states, ${answered} answered; HIP ${restHip} -> ${pushedHip}`);
  } finally {
    if (browser) await browser.close();
    device.close();
    server.kill();
  }
});
