// The vendored three.js (what the binary embeds) is the locked npm version, byte for byte.
import { test } from "node:test";
import assert from "node:assert/strict";
import { readFileSync } from "node:fs";

const pairs = [
  ["vendor/three/three.module.js", "node_modules/three/build/three.module.js"],
  ["vendor/three/three.core.js", "node_modules/three/build/three.core.js"],
  ["vendor/three/addons/controls/OrbitControls.js", "node_modules/three/examples/jsm/controls/OrbitControls.js"],
  ["vendor/three/LICENSE", "node_modules/three/LICENSE"],
];

test("the vendored three.js is the locked version", () => {
  const locked = JSON.parse(readFileSync(new URL("../package-lock.json", import.meta.url)));
  const version = locked.packages["node_modules/three"].version;
  assert.equal(JSON.parse(readFileSync(new URL("../node_modules/three/package.json", import.meta.url))).version, version);
  for (const [ours, theirs] of pairs) {
    const a = readFileSync(new URL("../" + ours, import.meta.url));
    const b = readFileSync(new URL("../" + theirs, import.meta.url));
    assert.ok(a.equals(b), `${ours} differs from three ${version}'s ${theirs}: run web/vendor/update.sh`);
  }
});
