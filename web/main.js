// The live view: the joint-limit cloud coloured by surface, the arm at the current
// command, the HIP, the proxy, the force and the local cloud, from `limen view`.
import * as THREE from "three";
import { OrbitControls } from "three/addons/controls/OrbitControls.js";

// What a test (or a curious user) can read: window.limenState.
const state = { ready: false, pointsPerSurface: {}, frames: 0, tick: 0, force: 0, fps: 0, armPoints: 0, armTip: null };
window.limenState = state;

const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
renderer.setPixelRatio(window.devicePixelRatio);
renderer.setSize(window.innerWidth, window.innerHeight);
renderer.setClearColor(0xf4f4f4);
document.getElementById("scene").appendChild(renderer.domElement);
const scene = new THREE.Scene();
const camera = new THREE.PerspectiveCamera(45, window.innerWidth / window.innerHeight, 0.01, 10);
camera.up.set(0, 0, 1); // the arm's frame: z up
camera.position.set(0.9, -0.7, 0.6);
const controls = new OrbitControls(camera, renderer.domElement);
controls.target.set(0.05, 0, 0.15);
controls.update();
scene.add(new THREE.AmbientLight(0xffffff, 0.8));
const light = new THREE.DirectionalLight(0xffffff, 1.2);
light.position.set(1, -1, 2);
scene.add(light);
scene.add(new THREE.AxesHelper(0.1));
const grid = new THREE.GridHelper(1, 20, 0xbbbbbb, 0xdddddd);
grid.rotation.x = Math.PI / 2;
scene.add(grid);

window.addEventListener("resize", () => {
  camera.aspect = window.innerWidth / window.innerHeight;
  camera.updateProjectionMatrix();
  renderer.setSize(window.innerWidth, window.innerHeight);
});

// The arm, the HIP, the proxy, the force, the local cloud.
const armLine = new THREE.Line(new THREE.BufferGeometry(), new THREE.LineBasicMaterial({ color: 0x333333 }));
// Up to 24 points: every joint origin of the chain from the root, and the point.
const MAX_ARM_POINTS = 24;
armLine.geometry.setAttribute("position", new THREE.BufferAttribute(new Float32Array(3 * MAX_ARM_POINTS), 3));
scene.add(armLine);
const jointBalls = [];
for (let k = 0; k < MAX_ARM_POINTS; k++) {
  const m = new THREE.Mesh(new THREE.SphereGeometry(0.008), new THREE.MeshStandardMaterial({ color: 0x555555 }));
  scene.add(m);
  jointBalls.push(m);
}
const hip = new THREE.Mesh(new THREE.SphereGeometry(0.006), new THREE.MeshStandardMaterial({ color: 0xd62728 }));
const proxy = new THREE.Mesh(new THREE.SphereGeometry(0.006), new THREE.MeshStandardMaterial({ color: 0x1f77b4 }));
scene.add(hip, proxy);
const arrow = new THREE.ArrowHelper(new THREE.Vector3(0, 0, 1), new THREE.Vector3(), 0.001, 0x222222);
scene.add(arrow);
const localGeometry = new THREE.BufferGeometry();
localGeometry.setAttribute("position", new THREE.BufferAttribute(new Float32Array(3 * 3000), 3));
localGeometry.setDrawRange(0, 0);
const local = new THREE.Points(localGeometry, new THREE.PointsMaterial({ color: 0xffcc00, size: 6, sizeAttenuation: false }));
scene.add(local);

async function loadCloud() {
  const meta = await (await fetch("/meta.json")).json();
  const bytes = await (await fetch("/cloud.bin")).arrayBuffer();
  const n = new DataView(bytes).getUint32(0, true);
  const xyz = new Float32Array(bytes, 4, 3 * n);
  const codes = new Uint8Array(bytes, 4 + 12 * n, n);
  const panel = document.getElementById("surfaces");
  for (const s of meta.surfaces) {
    if (s.count === 0) continue;
    const positions = new Float32Array(3 * s.count);
    let k = 0;
    for (let i = 0; i < n; i++) {
      if (codes[i] === s.code) {
        positions[3 * k] = xyz[3 * i];
        positions[3 * k + 1] = xyz[3 * i + 1];
        positions[3 * k + 2] = xyz[3 * i + 2];
        k++;
      }
    }
    const g = new THREE.BufferGeometry();
    g.setAttribute("position", new THREE.BufferAttribute(positions, 3));
    const material = new THREE.PointsMaterial({ color: s.colour, size: 1.5, sizeAttenuation: false, transparent: true, opacity: 0.45, depthWrite: false });
    const points = new THREE.Points(g, material);
    scene.add(points);
    state.pointsPerSurface[s.name] = k;
    const label = document.createElement("label");
    label.innerHTML = `<input type="checkbox" checked data-surface="${s.name}"> <span class="swatch" style="background:${s.colour}"></span>${s.name} <span style="color:#888">(${k})</span>`;
    label.querySelector("input").addEventListener("change", (e) => { points.visible = e.target.checked; });
    panel.appendChild(label);
  }
  const joints = document.getElementById("joints");
  meta.limits_deg.forEach((lim, j) => {
    joints.insertAdjacentHTML("beforeend",
      `<div class="row"><span>${meta.joint_names[j]}</span><span><span id="theta${j + 1}">0</span> deg</span></div>` +
      `<div class="bar" title="${lim[0]} to ${lim[1]} deg"><span id="mark${j + 1}"></span></div>`);
  });
  state.limits = meta.limits_deg;
  state.ready = true;
  document.getElementById("status").textContent = `${n} points, w = ${meta.spacing_m * 1000} mm, frame ${meta.frame}`;
}

function applyFrame(f) {
  state.frames++;
  state.tick = f.tick;
  state.force = f.force_n;
  state.session = f.session;
  state.hip = f.hip;
  document.getElementById("tick").textContent = f.tick;
  document.getElementById("session").textContent = f.session;
  document.getElementById("state").textContent = f.state;
  document.getElementById("force").textContent = f.force_n.toFixed(2);
  document.getElementById("active").textContent = f.active.length ? f.active.join(", ") : "-";
  const a = armLine.geometry.attributes.position;
  const shown = Math.min(f.joints.length, MAX_ARM_POINTS);
  f.joints.slice(0, shown).forEach((p, k) => { a.setXYZ(k, p[0], p[1], p[2]); jointBalls[k].position.set(p[0], p[1], p[2]); });
  jointBalls.forEach((b, k) => { b.visible = k < shown; });
  armLine.geometry.setDrawRange(0, shown);
  state.armPoints = shown;
  state.armTip = f.joints[shown - 1];
  a.needsUpdate = true;
  hip.position.set(...f.hip);
  proxy.position.set(...f.proxy);
  const force = new THREE.Vector3(...f.force_robot);
  const length = force.length();
  if (length > 1e-3) {
    arrow.visible = true;
    arrow.position.set(...f.proxy);
    arrow.setDirection(force.clone().normalize());
    arrow.setLength(0.03 * length + 0.01, 0.008, 0.005);
  } else {
    arrow.visible = false;
  }
  const lp = localGeometry.attributes.position;
  const count = Math.min(f.local.length / 3, 3000);
  for (let i = 0; i < 3 * count; i++) lp.array[i] = f.local[i];
  lp.needsUpdate = true;
  localGeometry.setDrawRange(0, count);
  state.localPoints = count;
  if (state.limits) {
    f.theta_deg.forEach((t, j) => {
      const [lo, hi] = state.limits[j];
      document.getElementById(`theta${j + 1}`).textContent = t.toFixed(1);
      const x = Math.max(0, Math.min(1, (t - lo) / (hi - lo)));
      document.getElementById(`mark${j + 1}`).style.left = `${(100 * x).toFixed(1)}%`;
    });
  }
}

let lastFrameTime = performance.now();
let framesSince = 0;
function animate(now) {
  framesSince++;
  if (now - lastFrameTime > 1000) {
    state.fps = (1000 * framesSince) / (now - lastFrameTime);
    framesSince = 0;
    lastFrameTime = now;
  }
  renderer.render(scene, camera);
  requestAnimationFrame(animate);
}
requestAnimationFrame(animate);

loadCloud().then(() => {
  const events = new EventSource("/events");
  events.onmessage = (e) => applyFrame(JSON.parse(e.data));
});
