// Opens a lightmapped bake (output=lightmap) in three.js, in a real browser (Debian's chromium
// through playwright-core), the way a three.js-based viewer does: GLTFLoader with a plugin for
// MOZ_lightmap (lightMap = the texture on its texCoord set, lightMapIntensity = intensity, the
// texture sRGB), no lights in the scene. Checks that the lightmap is what lights it (the same
// view without lightmaps is dark but for the emitter), that the red wall is on the left and the
// green one on the right, and that nothing failed; writes the picture to OUT_DIR/lightmap.png.
//
//   node lightmap.mjs BAKED.glb FRAMING.json OUT_DIR
//
// FRAMING.json is where the service's preview looks from (GET /v1/jobs/{id}/camera's answer:
// camera.eye, camera.forward, camera.up, camera.yfov, radius).
// Everything is served to the page through playwright's request routing from this folder's
// node_modules and the file given: the page reaches no network.

import { launch } from "./launch.mjs";
import { readFileSync, mkdirSync, writeFileSync } from "node:fs";
import { join, dirname } from "node:path";
import { fileURLToPath } from "node:url";

const [glbPath, framingPath, out] = process.argv.slice(2);
if (!glbPath || !framingPath || !out) {
  console.error("usage: node lightmap.mjs BAKED.glb FRAMING.json OUT_DIR");
  process.exit(2);
}
mkdirSync(out, { recursive: true });
const here = dirname(fileURLToPath(import.meta.url));
const ORIGIN = "http://hemibake.test";

function check(condition, what) {
  if (!condition) throw new Error(`check failed: ${what}`);
  console.log(`ok: ${what}`);
}

const PAGE = `<!doctype html>
<html><head><meta charset="utf-8"><title>lightmap</title>
<script type="importmap">{"imports": {"three": "/three/build/three.module.js",
  "three/addons/": "/three/examples/jsm/"}}</script>
<style>body { margin: 0; background: #000 }</style></head>
<body><script type="module">
import * as THREE from "three";
import { GLTFLoader } from "three/addons/loaders/GLTFLoader.js";

// MOZ_lightmap as three.js-based viewers read it.
class MozLightmap {
  constructor(parser) { this.parser = parser; this.name = "MOZ_lightmap"; }
  async extendMaterialParams(index, params) {
    const ext = this.parser.json.materials[index].extensions?.MOZ_lightmap;
    if (!ext) return;
    const texture = await this.parser.getDependency("texture", ext.index);
    texture.channel = ext.texCoord ?? 0;
    texture.colorSpace = THREE.SRGBColorSpace;
    params.lightMap = texture;
    params.lightMapIntensity = ext.intensity ?? 1;
  }
}

const W = 512, H = 512;
const renderer = new THREE.WebGLRenderer({ antialias: false, preserveDrawingBuffer: true });
renderer.setSize(W, H);
document.body.appendChild(renderer.domElement);
const gltf = await new GLTFLoader().register((p) => new MozLightmap(p)).loadAsync("/baked.glb");
const scene = gltf.scene;
const f = await (await fetch("/framing.json")).json();
const camera = new THREE.PerspectiveCamera((f.camera.yfov * 180) / Math.PI, 1, f.radius / 100, f.radius * 20);
camera.position.set(...f.camera.eye);
camera.up.set(...f.camera.up);
camera.lookAt(f.camera.eye[0] + f.camera.forward[0], f.camera.eye[1] + f.camera.forward[1],
  f.camera.eye[2] + f.camera.forward[2]);
camera.aspect = W / H;
camera.updateProjectionMatrix();
scene.updateMatrixWorld(true);

const gl = renderer.getContext();
function stats() {
  renderer.render(scene, camera);
  const px = new Uint8Array(W * H * 4);
  gl.readPixels(0, 0, W, H, gl.RGBA, gl.UNSIGNED_BYTE, px);
  // Means of the left and right fifths of the middle rows, and of the whole view.
  const mean = (x0, x1, y0, y1) => {
    const s = [0, 0, 0]; let n = 0;
    for (let y = y0; y < y1; y++) for (let x = x0; x < x1; x++) {
      const i = 4 * (y * W + x);
      for (let k = 0; k < 3; k++) s[k] += px[i + k];
      n++;
    }
    return s.map((v) => v / n);
  };
  return {
    left: mean(0, Math.floor(W / 5), H / 4, (3 * H) / 4),
    right: mean(Math.floor((4 * W) / 5), W, H / 4, (3 * H) / 4),
    all: mean(0, W, 0, H),
  };
}
// Each material once (meshes share them).
const lightmaps = [...new Set((() => {
  const found = [];
  scene.traverse((o) => { if (o.material?.lightMap) found.push(o.material); });
  return found;
})())];
const lit = stats();
for (const m of lightmaps) { m.userData.lightMap = m.lightMap; m.lightMap = null; m.needsUpdate = true; }
const dark = stats();
for (const m of lightmaps) { m.lightMap = m.userData.lightMap; m.needsUpdate = true; }
stats();
window.result = { materials: lightmaps.length, lit, dark };
</script></body></html>`;

const browser = await launch();
const errors = [];
let failure = null;
try {
  const page = await browser.newPage({ viewport: { width: 512, height: 512 } });
  page.on("pageerror", (e) => errors.push(`page error: ${e.message}`));
  page.on("console", (m) => {
    if (m.type() === "error") errors.push(`console error: ${m.text()}`);
  });
  await page.route("**/*", (route) => {
    const url = new URL(route.request().url());
    if (url.origin !== ORIGIN) return route.abort();
    if (url.pathname === "/") return route.fulfill({ contentType: "text/html", body: PAGE });
    if (url.pathname === "/framing.json") {
      return route.fulfill({ contentType: "application/json", body: readFileSync(framingPath) });
    }
    if (url.pathname === "/baked.glb") {
      return route.fulfill({ contentType: "model/gltf-binary", body: readFileSync(glbPath) });
    }
    if (url.pathname.startsWith("/three/") && !url.pathname.includes("..")) {
      const file = join(here, "node_modules", url.pathname);
      return route.fulfill({ contentType: "text/javascript", body: readFileSync(file) });
    }
    return route.fulfill({ status: 404, body: "" });
  });
  await page.goto(ORIGIN + "/");
  await page.waitForFunction(() => window.result || null, null, { timeout: 120_000 });
  const r = await page.evaluate(() => window.result);
  console.log(JSON.stringify(r));
  check(r.materials > 0, `${r.materials} materials have a lightMap`);
  const sum = (c) => c[0] + c[1] + c[2];
  check(sum(r.lit.all) > 3 * sum(r.dark.all), "the lightmaps light the view (3× brighter than without)");
  writeFileSync(join(out, "lightmap.png"), await page.locator("canvas").screenshot());
  check(r.lit.left[0] > 1.5 * r.lit.left[1], "the left wall is red");
  check(r.lit.right[1] > 1.2 * r.lit.right[0], "the right wall is green");
  check(errors.length === 0, `no errors (${errors.join("; ")})`);
} catch (e) {
  failure = e;
} finally {
  await browser.close();
}
if (failure) {
  console.error(failure.stack || String(failure));
  process.exit(1);
}
