// shelftote annotate: 6D pose annotator and affordance painter (served locally; three.js ships with the package).
import * as THREE from "three";
import { OrbitControls } from "three/addons/controls/OrbitControls.js";

const $ = (id) => document.getElementById(id);
const api = async (url, opts) => {
  const r = await fetch(url, opts);
  const ct = r.headers.get("Content-Type") || "";
  const body = ct.includes("json") ? await r.json() : await r.arrayBuffer();
  if (!r.ok) throw new Error(body.error || `HTTP ${r.status}`);
  return body;
};
let token = "";  // the server's per-session write token (from /api/info)
const post = (url, obj) => api(url, { method: "POST", headers: { "Content-Type": "application/json", "X-Shelftote-Token": token }, body: JSON.stringify(obj) });
const setStatus = (el, msg, err = false) => { el.textContent = msg; el.classList.toggle("error", err); };

// ---------------------------------------------------------------------------------------------- matrices
// poses are row-major 4x4 nested arrays (meters), as in scene_info.json
const mat4 = (rows) => new THREE.Matrix4().set(...rows.flat());
const rows = (m) => { const e = m.elements; return [0, 1, 2, 3].map((r) => [0, 1, 2, 3].map((c) => e[c * 4 + r])); };
const invRows = (T) => rows(mat4(T).invert());

// ---------------------------------------------------------------------------------------------- pose tool
const pose = { scene: null, index: -1, T: null, models: {}, cloudCentroid: [0, 0, 0], dirty: false };
window.app = { pose };
let three = null;

function init3d() {
  const el = $("canvas3d");
  try {
    const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
    renderer.setSize(el.clientWidth, el.clientHeight);
    el.appendChild(renderer.domElement);
    const scene = new THREE.Scene();
    const camera = new THREE.PerspectiveCamera(50, el.clientWidth / el.clientHeight, 0.01, 20);
    camera.up.set(0, 0, 1);
    const controls = new OrbitControls(camera, renderer.domElement);
    scene.add(new THREE.AmbientLight(0xffffff, 0.6));
    const light = new THREE.DirectionalLight(0xffffff, 0.8); light.position.set(1, -1, 2); scene.add(light);
    three = { renderer, scene, camera, controls, cloud: null, model: null };
    const loop = () => { controls.update(); renderer.render(scene, camera); requestAnimationFrame(loop); };
    loop();
    let drag = null;
    renderer.domElement.addEventListener("pointerdown", (e) => {
      if (!e.shiftKey || !pose.T) return;
      controls.enabled = false; drag = { x: e.clientX, y: e.clientY };
    });
    window.addEventListener("pointerup", () => { drag = null; if (three) three.controls.enabled = true; });
    renderer.domElement.addEventListener("pointermove", (e) => {
      if (!drag) return;
      const dx = e.clientX - drag.x, dy = e.clientY - drag.y; drag = { x: e.clientX, y: e.clientY };
      const dist = camera.position.distanceTo(controls.target);
      const scale = (2 * dist * Math.tan((camera.fov * Math.PI) / 360)) / el.clientHeight;
      const right = new THREE.Vector3().setFromMatrixColumn(camera.matrixWorld, 0).multiplyScalar(dx * scale);
      const up = new THREE.Vector3().setFromMatrixColumn(camera.matrixWorld, 1).multiplyScalar(-dy * scale);
      translate(right.add(up).toArray());
    });
  } catch (err) {
    el.textContent = `3D view unavailable (${err.message}); keys and the RGB projection still work`;
    el.style.color = "#fff";
  }
}

async function loadScenes() {
  const scenes = await api("/api/scenes");
  $("scene-select").innerHTML = scenes.map((s, i) =>
    `<option value="${i}">${s.split}/${String(s.scene_id).padStart(6, "0")} ${s.environment} (${s.n_objects})</option>`).join("");
  $("scene-select").onchange = () => openScene(scenes[+$("scene-select").value]);
  if (scenes.length) await openScene(scenes[0]);
  else setStatus($("status"), "no scenes in this dataset");
}

async function openScene(s) {
  const sc = await api(`/api/scene/${s.split}/${s.scene_id}`);
  pose.scene = sc;
  $("object-list").innerHTML = sc.objects.map((o, i) =>
    `<label><input type="radio" name="obj" value="${i}"> ${o.obj_id} ${o.name}${o.obj_to_world ? "" : " (no pose)"}</label>`).join("");
  document.querySelectorAll("#object-list input").forEach((el) => { el.onchange = () => selectObject(+el.value); });
  $("view-select").innerHTML = sc.frames.map((f, i) => `<option value="${i}">view ${f.im_id}</option>`).join("");
  $("view-select").value = String(Math.floor(sc.frames.length / 2));
  $("view-select").onchange = draw2d;
  const buf = await api(`/api/scene/${s.split}/${s.scene_id}/cloud?stride=4`);
  const data = new Float32Array(buf);
  const n = data.length / 6;
  const pos = new Float32Array(n * 3), col = new Float32Array(n * 3);
  const c = [0, 0, 0];
  for (let i = 0; i < n; i++) {
    for (let k = 0; k < 3; k++) { pos[3 * i + k] = data[6 * i + k]; col[3 * i + k] = data[6 * i + 3 + k]; c[k] += data[6 * i + k] / n; }
  }
  pose.cloudCentroid = c;
  if (three) {
    if (three.cloud) three.scene.remove(three.cloud);
    const g = new THREE.BufferGeometry();
    g.setAttribute("position", new THREE.BufferAttribute(pos, 3));
    g.setAttribute("color", new THREE.BufferAttribute(col, 3));
    three.cloud = new THREE.Points(g, new THREE.PointsMaterial({ size: 0.003, vertexColors: true }));
    three.scene.add(three.cloud);
    const f = sc.frames[Math.floor(sc.frames.length / 2)].cam_to_world;
    three.camera.position.set(f[0][3], f[1][3], f[2][3]);
    three.controls.target.set(...c);
  }
  setStatus($("status"), `scene ${sc.split}/${sc.scene_id}: ${sc.objects.length} objects, ${n} points, ${sc.history} edits in history`);
  selectObject(0);
}

async function selectObject(i) {
  const o = pose.scene.objects[i];
  pose.index = i;
  document.querySelectorAll("#object-list input").forEach((el) => { el.checked = +el.value === i; });
  if (!pose.models[o.obj_id]) pose.models[o.obj_id] = await api(`/api/model/${o.obj_id}`);
  if (pose.index !== i) return;  // another object was chosen while this model loaded
  const T = o.obj_to_world || [[1, 0, 0, pose.cloudCentroid[0]], [0, 1, 0, pose.cloudCentroid[1]], [0, 0, 1, pose.cloudCentroid[2]], [0, 0, 0, 1]];
  pose.T = T.map((r) => r.slice());
  pose.dirty = false;
  if (three) {
    if (three.model) three.scene.remove(three.model);
    const m = pose.models[o.obj_id];
    const g = new THREE.BufferGeometry();
    g.setAttribute("position", new THREE.BufferAttribute(new Float32Array(m.vertices), 3));
    g.setIndex(m.faces);
    g.computeVertexNormals();
    // a saturated colour of its own, lit from within, drawn over the cloud, with its edges outlined
    const model = new THREE.Group();
    model.add(new THREE.Mesh(g, new THREE.MeshStandardMaterial({ color: 0xff00c8, emissive: 0x66004f, flatShading: true, transparent: true,
      opacity: 0.8, depthTest: false })));
    model.add(new THREE.LineSegments(new THREE.EdgesGeometry(g, 30), new THREE.LineBasicMaterial({ color: 0xffffff, depthTest: false })));
    model.renderOrder = 1; model.children.forEach((c) => { c.renderOrder = 1; });
    three.model = model;
    three.model.matrixAutoUpdate = false;
    three.scene.add(three.model);
  }
  update();
}

function update() {
  if (three && three.model) { three.model.matrix.copy(mat4(pose.T)); three.model.matrixWorldNeedsUpdate = true; }
  $("pose-matrix").textContent = pose.T.map((r) => r.map((v) => v.toFixed(4).padStart(8)).join(" ")).join("\n");
  draw2d();
}

function translate(d) { for (let k = 0; k < 3; k++) pose.T[k][3] += d[k]; pose.dirty = true; update(); }

function rotate(axis, deg) {
  // about the object's own centre, in the world axes
  const a = (deg * Math.PI) / 180;
  const R = new THREE.Matrix4().makeRotationAxis(new THREE.Vector3(...axis), a);
  const M = mat4(pose.T);
  const t = new THREE.Vector3().setFromMatrixPosition(M);
  M.setPosition(0, 0, 0).premultiply(R).setPosition(t);
  pose.T = rows(M); pose.dirty = true; update();
}

const img2d = new Image();
const SILHOUETTE = "rgb(255,0,200)";  // a colour the shelf and tote scenes do not have

// the selected model's triangles projected into view f, filled into an offscreen mask (opaque, so overlaps
// do not add up), then laid over the image half transparent with a 2-pixel outline around it
function silhouette(f, m, P, w, h) {
  const mask = document.createElement("canvas"); mask.width = w; mask.height = h;
  const mc = mask.getContext("2d");
  mc.fillStyle = SILHOUETTE; mc.strokeStyle = SILHOUETTE; mc.lineWidth = 0.75;  // the stroke closes seams
  const K = f.K, sx = w / f.width, sy = h / f.height, v = new THREE.Vector3();
  const n = m.vertices.length / 3, uv = new Float32Array(2 * n), front = new Uint8Array(n);
  for (let i = 0; i < n; i++) {
    v.set(m.vertices[3 * i], m.vertices[3 * i + 1], m.vertices[3 * i + 2]).applyMatrix4(P);
    front[i] = v.z > 1e-3 ? 1 : 0;
    uv[2 * i] = ((K[0][0] * v.x) / v.z + K[0][2]) * sx; uv[2 * i + 1] = ((K[1][1] * v.y) / v.z + K[1][2]) * sy;
  }
  let drawn = 0;
  for (let t = 0; t < m.faces.length; t += 3) {
    const a = m.faces[t], b = m.faces[t + 1], c = m.faces[t + 2];
    if (!(front[a] && front[b] && front[c])) continue;
    mc.beginPath(); mc.moveTo(uv[2 * a], uv[2 * a + 1]); mc.lineTo(uv[2 * b], uv[2 * b + 1]); mc.lineTo(uv[2 * c], uv[2 * c + 1]);
    mc.closePath(); mc.fill(); mc.stroke(); drawn++;
  }
  const ring = document.createElement("canvas"); ring.width = w; ring.height = h;
  const rc = ring.getContext("2d");
  for (const [dx, dy] of [[-2, 0], [2, 0], [0, -2], [0, 2], [-1, -1], [1, 1], [-1, 1], [1, -1]]) rc.drawImage(mask, dx, dy);
  rc.globalCompositeOperation = "source-in"; rc.fillStyle = "#ffffff"; rc.fillRect(0, 0, w, h);  // the dilated mask, white
  rc.globalCompositeOperation = "destination-out"; rc.drawImage(mask, 0, 0);  // minus the mask: the outline
  return { mask, ring, drawn };
}

function draw2d() {
  const sc = pose.scene; if (!sc) return;
  const f = sc.frames[+$("view-select").value || 0];
  const ctx = $("view2d").getContext("2d");
  const paint = () => {
    ctx.globalAlpha = 1;
    ctx.drawImage(img2d, 0, 0, 640, 480);
    const o = pose.scene.objects[pose.index]; const m = o && pose.models[o.obj_id];
    if (!m || !pose.T) return;
    const P = mat4(invRows(f.cam_to_world)).multiply(mat4(pose.T));
    const s = silhouette(f, m, P, 640, 480);
    ctx.globalAlpha = 0.45; ctx.drawImage(s.mask, 0, 0);
    ctx.globalAlpha = 1; ctx.drawImage(s.ring, 0, 0);
    $("view2d").dataset.faces = String(s.drawn);
  };
  if (img2d.dataset.src !== f.rgb) { img2d.onload = paint; img2d.dataset.src = f.rgb; img2d.src = f.rgb; } else if (img2d.complete) paint();
}

async function savePose() {
  const sc = pose.scene;
  try {
    const r = await post(`/api/scene/${sc.split}/${sc.scene_id}/pose`, { index: pose.index, obj_to_world: pose.T });
    sc.objects[pose.index].obj_to_world = pose.T.map((x) => x.slice());
    pose.dirty = false;
    setStatus($("status"), `saved ${sc.objects[pose.index].name} (${r.history} edits in history)`);
  } catch (e) { setStatus($("status"), `save failed: ${e.message}`, true); }
}

async function undoPose() {
  const sc = pose.scene;
  try {
    const r = await post(`/api/scene/${sc.split}/${sc.scene_id}/undo`, {});
    const fresh = await api(`/api/scene/${sc.split}/${sc.scene_id}`);
    pose.scene.objects = fresh.objects;
    setStatus($("status"), `undone (${r.history} edits left)`);
    selectObject(pose.index);
  } catch (e) { setStatus($("status"), `undo failed: ${e.message}`, true); }
}

function poseKeys(e) {
  if (!pose.T || e.target.tagName === "SELECT" || e.target.tagName === "INPUT") return;
  if (e.ctrlKey && e.key === "s") { e.preventDefault(); return savePose(); }
  if (e.ctrlKey && e.key === "z") { e.preventDefault(); return undoPose(); }
  const s = e.shiftKey ? 5 : 1, d = 0.005 * s, r = 2 * s;
  const moves = { ArrowRight: [d, 0, 0], ArrowLeft: [-d, 0, 0], ArrowUp: [0, d, 0], ArrowDown: [0, -d, 0],
                  PageUp: [0, 0, d], PageDown: [0, 0, -d] };
  const turns = { a: [[1, 0, 0], r], d: [[1, 0, 0], -r], w: [[0, 1, 0], r], s: [[0, 1, 0], -r], q: [[0, 0, 1], r], e: [[0, 0, 1], -r] };
  if (moves[e.key]) { e.preventDefault(); translate(moves[e.key]); }
  const k = e.key.toLowerCase();
  if (turns[k]) { e.preventDefault(); rotate(...turns[k]); }
}

// ---------------------------------------------------------------------------------------------- painter
const paint = { items: [], item: null, strokes: [], labels: null, label: "positive", diameter: 20, angle: 0, length: 24, width: 8, img: new Image() };
window.app.paint = paint;
const COLORS = { positive: "rgba(34,197,94,0.55)", negative: "rgba(239,68,68,0.55)", erase: "rgba(255,255,255,0.5)" };

function brushInfo() {
  $("brush-info").textContent = paint.item && paint.item.kind === "grasp"
    ? `grasp rectangle ${paint.length}x${paint.width} px at ${paint.angle.toFixed(1)}°` : `suction circle, diameter ${paint.diameter} px`;
  $("label-info").textContent = paint.label;
}

async function loadItems() {
  paint.items = await api("/api/affordance");
  $("item-select").innerHTML = paint.items.map((it, i) => `<option value="${i}">${it.kind}: ${it.name}</option>`).join("");
  $("item-select").onchange = () => openItem(paint.items[+$("item-select").value]);
  if (paint.items.length) openItem(paint.items[0]);
}

function loadLabels() {
  // the labels already saved for this image (green positive, red negative), drawn under the new strokes
  const it = paint.item, img = new Image();
  img.onload = () => { if (paint.item === it) { paint.labels = img; redraw(); } };
  img.onerror = () => setStatus($("paint-status"), `cannot show the saved labels of ${it.name}`, true);
  img.src = `/api/affordance/${it.kind}/${it.name}/labels?v=${Date.now()}`;
}

function openItem(it) {
  paint.item = it; paint.strokes = []; paint.labels = null;
  paint.img.onload = () => { const c = $("paint-canvas"); c.width = paint.img.width; c.height = paint.img.height; redraw(); loadLabels(); };
  paint.img.src = it.image;
  brushInfo();
}

function redraw() {
  const c = $("paint-canvas"), ctx = c.getContext("2d");
  ctx.drawImage(paint.img, 0, 0);
  if (paint.labels) ctx.drawImage(paint.labels, 0, 0);
  for (const s of paint.strokes) {
    ctx.fillStyle = COLORS[s.label];
    if (paint.item.kind === "suction") { ctx.beginPath(); ctx.arc(s.x, s.y, s.radius, 0, 2 * Math.PI); ctx.fill(); }
    else {
      ctx.save(); ctx.translate(s.x, s.y); ctx.rotate((-s.angle_deg * Math.PI) / 180);
      ctx.fillRect(-s.length / 2, -s.width / 2, s.length, s.width); ctx.restore();
    }
  }
}

function addStroke(e) {
  const c = $("paint-canvas"), b = c.getBoundingClientRect();
  const x = ((e.clientX - b.left) * c.width) / b.width, y = ((e.clientY - b.top) * c.height) / b.height;
  paint.strokes.push(paint.item.kind === "suction"
    ? { x, y, radius: paint.diameter / 2, label: paint.label }
    : { x, y, angle_deg: paint.angle, length: paint.length, width: paint.width, label: paint.label });
  redraw();
}

async function saveLabels() {
  try {
    const r = await post(`/api/affordance/${paint.item.kind}/${paint.item.name}`, { strokes: paint.strokes });
    setStatus($("paint-status"), `saved ${paint.strokes.length} strokes (${r.labelled_px} labelled pixels)`);
    paint.strokes = [];
    loadLabels();
  } catch (e) { setStatus($("paint-status"), `save failed: ${e.message}`, true); }
}

function paintKeys(e) {
  const keys = { "1": () => (paint.label = "positive"), "2": () => (paint.label = "negative"), "0": () => (paint.label = "erase"),
    "[": () => (paint.diameter = Math.max(2, paint.diameter - 2)), "]": () => (paint.diameter += 2),
    ",": () => (paint.angle = (paint.angle + 360 - 22.5) % 360), ".": () => (paint.angle = (paint.angle + 22.5) % 360),
    "-": () => (paint.length = Math.max(4, paint.length - 4)), "=": () => (paint.length += 4) };
  if (keys[e.key]) { keys[e.key](); brushInfo(); redraw(); }
}

// ---------------------------------------------------------------------------------------------- start
function showTab(which) {
  $("pose-tool").hidden = which !== "pose"; $("paint-tool").hidden = which !== "paint";
  $("tab-pose").classList.toggle("active", which === "pose"); $("tab-paint").classList.toggle("active", which === "paint");
}

async function main() {
  const info = await api("/api/info");
  token = info.token;
  $("root").textContent = info.root;
  $("tab-pose").onclick = () => showTab("pose");
  $("tab-paint").onclick = () => showTab("paint");
  $("save").onclick = savePose; $("undo").onclick = undoPose;
  $("paint-save").onclick = saveLabels; $("paint-clear").onclick = () => { paint.strokes = []; redraw(); };
  let down = false;
  $("paint-canvas").addEventListener("pointerdown", (e) => { down = true; addStroke(e); });
  $("paint-canvas").addEventListener("pointermove", (e) => { if (down && e.buttons) addStroke(e); });
  window.addEventListener("pointerup", () => { down = false; });
  window.addEventListener("keydown", (e) => ($("pose-tool").hidden ? paintKeys(e) : poseKeys(e)));
  if (info.scenes) { init3d(); await loadScenes(); } else { $("tab-pose").disabled = true; }
  if (info.affordance) await loadItems(); else $("tab-paint").disabled = true;
  if (!info.scenes) showTab("paint");
  document.body.dataset.ready = "1";
}
main().catch((e) => { setStatus($("status"), e.message, true); document.body.dataset.ready = "error"; });
