// adaptive-autonomy headset page: the simulated cell in WebXR, the head and the proxy's
// controller sent to the console once per XR frame (docs/console.md, "Headset mode").
import * as THREE from "/xr/static/three.module.min.js";

const FRAME_VALUES = 24; // the console's FRAME_FORMAT: 24 little-endian float64
const PRESSED = 0.5;
const $ = (id) => document.getElementById(id);

const aa = {
  // Read by the tests and shown on the page.
  connected: false, reconnects: 0, framesSent: 0, rtt: null, hello: null, state: null,
  bells: [], picks: [], notices: [], entered: null, session: null, ws: null,
  dropHead: false, // a test's stand-in for lost tracking
  rejected: null, // the console's word on refused input: {count, why}
  proxy: null, // the input source that is the proxy: its handedness, a hand or not
};
window.__aaXr = aa;

// A session id that survives reconnects (not page reloads): the console keeps the
// headset's control and the trial across a dropped link.
const sessionId = (crypto.randomUUID ? crypto.randomUUID() : String(Math.random())).slice(0, 36);

// -- three.js scene -------------------------------------------------------------------
const renderer = new THREE.WebGLRenderer({ antialias: false, alpha: true });
renderer.setPixelRatio(1);
renderer.setSize(window.innerWidth, window.innerHeight);
renderer.xr.enabled = true;
renderer.xr.setReferenceSpaceType("local-floor");
document.body.appendChild(renderer.domElement);

const scene = new THREE.Scene();
const background = new THREE.Color(0x2b3038);
scene.background = background;
const camera = new THREE.PerspectiveCamera(70, window.innerWidth / window.innerHeight, 0.05, 50);
camera.position.set(0, 1.6, 0);
scene.add(camera);
scene.add(new THREE.HemisphereLight(0xffffff, 0x444444, 2.2));
const sun = new THREE.DirectionalLight(0xffffff, 1.5);
sun.position.set(1, 3, 1);
scene.add(sun);

// The robot's world (our axes: z up, x forward) inside the room (three.js: y up):
// its matrix is the placement the console sends.
const cell = new THREE.Group();
cell.matrixAutoUpdate = false;
scene.add(cell);
const floorGrid = new THREE.GridHelper(6, 12, 0x888888, 0x555555);
floorGrid.rotation.x = Math.PI / 2; // the grid in the world's xy plane
floorGrid.position.z = -0.75;
cell.add(floorGrid);
const bodies = new Map();

function geomMesh(g) {
  let geo;
  const [a, b, c] = g.size;
  if (g.type === "box") geo = new THREE.BoxGeometry(2 * a, 2 * b, 2 * c);
  else if (g.type === "sphere") geo = new THREE.SphereGeometry(a, 20, 14);
  else if (g.type === "cylinder") geo = new THREE.CylinderGeometry(a, a, 2 * b, 24).rotateX(Math.PI / 2);
  else if (g.type === "capsule") geo = new THREE.CapsuleGeometry(a, 2 * b, 6, 16).rotateX(Math.PI / 2);
  else return null;
  const [r, gg, bb, alpha] = g.rgba;
  const mat = new THREE.MeshStandardMaterial({
    color: new THREE.Color(r, gg, bb), transparent: alpha < 1, opacity: alpha, roughness: 0.7,
  });
  const mesh = new THREE.Mesh(geo, mat);
  mesh.position.set(...g.pos);
  const [w, x, y, z] = g.wxyz;
  mesh.quaternion.set(x, y, z, w);
  return mesh;
}

function buildCell(hello) {
  if (bodies.size) return; // a reconnect: the cell is built already
  for (const id of hello.bodies) {
    const group = new THREE.Group();
    bodies.set(id, group);
    cell.add(group);
  }
  for (const g of hello.geoms) {
    const mesh = geomMesh(g);
    if (mesh) bodies.get(g.body).add(mesh);
  }
}

// Markers (world coordinates, under the cell): the rays, their shortest segment, the
// inferred (red) and rubber (green) targets, the distractor sphere.
function line(colour) {
  const geo = new THREE.BufferGeometry().setFromPoints([new THREE.Vector3(), new THREE.Vector3()]);
  const l = new THREE.Line(geo, new THREE.LineBasicMaterial({ color: colour }));
  l.frustumCulled = false;
  l.visible = false;
  cell.add(l);
  return l;
}
function ball(colour, radius) {
  const m = new THREE.Mesh(new THREE.SphereGeometry(radius, 16, 12),
    new THREE.MeshStandardMaterial({ color: colour }));
  m.visible = false;
  cell.add(m);
  return m;
}
const markers = {
  head: line(0x4287f5), proxy: line(0xf5a623), segment: line(0x963cc8),
  target: ball(0xdc2828, 0.025), rubber: ball(0x28b446, 0.02),
};
const distractor = ball(0xff0000, 0.12);

function setLine(l, a, b) {
  const p = l.geometry.attributes.position;
  p.setXYZ(0, a[0], a[1], a[2]);
  p.setXYZ(1, b[0], b[1], b[2]);
  p.needsUpdate = true;
  l.visible = true;
}
function ray(l, v, length) {
  setLine(l, v.slice(0, 3), [0, 1, 2].map((i) => v[i] + length * v[3 + i]));
}

// -- the panel (status, experiment): buttons picked with the controller ray ------------
const panel = new THREE.Group();
scene.add(panel);
const PANEL_W = 0.9;
let buttons = [];
let panelKey = "";
const answers = { q1: null, q2: null };

function textTexture(lines, w, h, bg, fg) {
  const c = document.createElement("canvas");
  c.width = w; c.height = h;
  const ctx = c.getContext("2d");
  ctx.fillStyle = bg; ctx.fillRect(0, 0, w, h);
  ctx.fillStyle = fg;
  ctx.font = `${Math.round(h / Math.max(2.2, lines.length * 1.5))}px sans-serif`;
  ctx.textBaseline = "middle";
  lines.forEach((t, i) => ctx.fillText(t, 12, (h * (i + 0.5)) / lines.length, w - 24));
  const tex = new THREE.CanvasTexture(c);
  tex.colorSpace = THREE.SRGBColorSpace;
  return tex;
}
function plate(lines, w, h, x, y, action, bg = "#1f2933", fg = "#ffffff") {
  const mesh = new THREE.Mesh(new THREE.PlaneGeometry(w, h),
    new THREE.MeshBasicMaterial({ map: textTexture(lines, Math.round(w * 800), Math.round(h * 800), bg, fg) }));
  mesh.position.set(x, y, 0);
  mesh.userData.action = action;
  panel.add(mesh);
  if (action) buttons.push(mesh);
  return mesh;
}
function wrap(text, n) {
  const out = []; let cur = "";
  for (const word of text.split(" ")) {
    if ((cur + " " + word).trim().length > n) { out.push(cur.trim()); cur = ""; }
    cur += " " + word;
  }
  if (cur.trim()) out.push(cur.trim());
  return out;
}

const COLOUR_CSS = { red: "#e03131", green: "#2f9e44", blue: "#1c7ed6", yellow: "#f59f00" };

function buildPanel(s) {
  const e = s.exp;
  const status = `link ${aa.rtt === null ? "-" : aa.rtt.toFixed(0) + " ms"}` +
    (s.stale ? " · STALE: arm holds" : "") + (s.tracking ? " · tracking" : "") +
    (s.rejected ? ` · input refused: ${s.rejected.why}` : ""); // (its reason, not its count)
  const key = JSON.stringify([e && [e.state, e.trial, e.rung, e.answered], answers, status,
    s.alpha === undefined ? null : Math.round(s.alpha * 20)]);
  if (key === panelKey) return;
  panelKey = key;
  for (const m of [...panel.children]) { panel.remove(m); m.geometry.dispose(); m.material.map?.dispose(); m.material.dispose(); }
  buttons = [];
  let y = 0.42;
  const info = [status];
  if (!e && s.alpha !== undefined) info.push(`mode ${s.mode} · alpha ${s.alpha.toFixed(2)} · speed ${s.speed.toFixed(2)}`);
  if (e) {
    info.push({
      idle: "Experiment: enter the subject id on the page (before VR).",
      ready: `${e.label} ${e.trial} of ${e.trials}: pick Start trial, hold grip, reach the cup.`,
      running: `${e.label} ${e.trial} of ${e.trials}: reach the cup.` +
        (e.time_used === null ? "" : ` Time used: ${Math.round(10 * e.time_used) * 10} %`),
      questions: `${e.label} ${e.trial} of ${e.trials}: ${e.outcome} Answer both questions.`,
      done: `All ${e.trials} trials done. Thank you!`,
    }[e.state]);
  }
  plate(info, PANEL_W, 0.1, 0, y, null);
  y -= 0.09;
  if (e && e.state === "ready") { plate(["Start trial"], 0.4, 0.08, 0, y - 0.02, "begin", "#2b8a3e"); }
  if (e && e.rung && !e.answered && (e.state === "running" || e.state === "questions")) {
    plate(["Bell! Which colour is the sphere?"], PANEL_W, 0.06, 0, y, null, "#862e9c");
    y -= 0.08;
    e.colours.forEach((c, i) => plate([c], 0.2, 0.07, -0.33 + i * 0.22, y, "colour:" + c, COLOUR_CSS[c] || "#555"));
    y -= 0.1;
  }
  if (e && e.state === "questions") {
    for (const q of ["q1", "q2"]) {
      plate(wrap(e[q], 70), PANEL_W, 0.07, 0, y, null);
      y -= 0.075;
      for (let v = 1; v <= 5; v++) {
        plate([String(v)], 0.14, 0.06, -0.32 + (v - 1) * 0.16, y, `${q}:${v}`, answers[q] === v ? "#1971c2" : "#343a40");
      }
      y -= 0.08;
    }
    plate(["Submit answers"], 0.4, 0.07, 0, y, "submit", answers.q1 && answers.q2 ? "#2b8a3e" : "#495057");
  }
  if (!e || e.state === "idle" || e.state === "done") {
    plate(["Recenter"], 0.3, 0.06, -0.2, y - 0.02, "recenter", "#495057");
    plate(["Table up"], 0.18, 0.06, 0.07, y - 0.02, "raise:0.05", "#495057");
    plate(["down"], 0.14, 0.06, 0.25, y - 0.02, "raise:-0.05", "#495057");
  }
}

// The panel stands to the operator's front right, clear of the work, turned to the head.
const PANEL_WORLD = new THREE.Vector3(0.15, -1.2, 0.5);
panel.scale.setScalar(0.6);
function placePanel() {
  const p = PANEL_WORLD.clone().applyMatrix4(cell.matrix);
  panel.position.copy(p);
  const head = new THREE.Vector3();
  camera.getWorldPosition(head);
  const xrCam = renderer.xr.isPresenting ? renderer.xr.getCamera() : null;
  if (xrCam) xrCam.getWorldPosition(head);
  panel.lookAt(head.x, p.y, head.z);
}

function act(action) {
  aa.picks.push(action);
  const [what, value] = action.split(":");
  if (what === "begin") send({ type: "exp", action: "begin" });
  else if (what === "colour") send({ type: "exp", action: "colour", value });
  else if (what === "q1" || what === "q2") { answers[what] = Number(value); panelKey = ""; }
  else if (what === "submit" && answers.q1 && answers.q2) {
    send({ type: "exp", action: "submit", q1: answers.q1, q2: answers.q2 });
    answers.q1 = answers.q2 = null; panelKey = "";
  } else if (what === "recenter") send({ type: "recenter" });
  else if (what === "raise") send({ type: "raise", dz: Number(value) });
}

// The controller's laser, and what it points at.
const laser = new THREE.Line(new THREE.BufferGeometry().setFromPoints([new THREE.Vector3(), new THREE.Vector3(0, 0, -1)]),
  new THREE.LineBasicMaterial({ color: 0xffffff }));
laser.frustumCulled = false;
laser.visible = false;
scene.add(laser);
const handMesh = new THREE.Mesh(new THREE.BoxGeometry(0.04, 0.03, 0.12).translate(0, 0, 0.04),
  new THREE.MeshStandardMaterial({ color: 0x333a44 }));
handMesh.visible = false;
scene.add(handMesh);
const raycaster = new THREE.Raycaster();
function pointedButton(pos, quat) {
  const dir = new THREE.Vector3(0, 0, -1).applyQuaternion(quat);
  raycaster.set(pos, dir);
  panel.updateMatrixWorld(true);
  const hit = raycaster.intersectObjects(buttons, false)[0];
  laser.position.copy(pos);
  laser.quaternion.copy(quat);
  handMesh.position.copy(pos);
  handMesh.quaternion.copy(quat);
  handMesh.visible = true;
  laser.scale.set(1, 1, hit ? hit.distance : 2);
  laser.visible = true;
  return hit ? hit.object : null;
}

// For tests and for people: where a button is (room coordinates), and a pose that
// points a controller at it from `from`.
aa.buttonAt = (action) => {
  placePanel();
  panel.updateMatrixWorld(true);
  const b = buttons.find((m) => m.userData.action === action);
  if (!b) return null;
  const p = new THREE.Vector3();
  b.getWorldPosition(p);
  return [p.x, p.y, p.z];
};
aa.aim = (action, from) => {
  const p = aa.buttonAt(action);
  if (!p) return null;
  const m = new THREE.Matrix4().lookAt(new THREE.Vector3(...from), new THREE.Vector3(...p), new THREE.Vector3(0, 1, 0));
  const q = new THREE.Quaternion().setFromRotationMatrix(m);
  return [q.x, q.y, q.z, q.w];
};
aa.actions = () => buttons.map((b) => b.userData.action);

// -- the bell: spatial WebAudio at the sphere ------------------------------------------
let audio = null;
function audioContext() {
  if (!audio) {
    const Ctx = window.AudioContext || window.webkitAudioContext;
    if (Ctx) audio = new Ctx();
  }
  if (audio && audio.state === "suspended") audio.resume();
  return audio;
}
function ringBell(worldPos) {
  const ctx = audioContext();
  const room = new THREE.Vector3(...worldPos).applyMatrix4(cell.matrix);
  const entry = { t: performance.now(), at: [room.x, room.y, room.z], played: false };
  aa.bells.push(entry);
  if (!ctx) return;
  const head = new THREE.Vector3();
  (renderer.xr.isPresenting ? renderer.xr.getCamera() : camera).getWorldPosition(head);
  const l = ctx.listener;
  if (l.positionX) { l.positionX.value = head.x; l.positionY.value = head.y; l.positionZ.value = head.z; }
  const panner = new PannerNode(ctx, { panningModel: "HRTF", positionX: room.x, positionY: room.y, positionZ: room.z });
  const gain = ctx.createGain();
  gain.gain.setValueAtTime(0.6, ctx.currentTime);
  gain.gain.exponentialRampToValueAtTime(0.001, ctx.currentTime + 1.2);
  for (const f of [880, 1320]) {
    const o = ctx.createOscillator();
    o.frequency.value = f;
    o.connect(gain);
    o.start();
    o.stop(ctx.currentTime + 1.2);
  }
  gain.connect(panner).connect(ctx.destination);
  entry.played = true;
  entry.audio = ctx.state;
}

// -- the link --------------------------------------------------------------------------
let ws = null;
let backoff = 250;
function send(msg) {
  if (ws && ws.readyState === WebSocket.OPEN) ws.send(JSON.stringify(msg));
}
function showLink() {
  const el = $("link");
  el.textContent = aa.connected
    ? `connected${aa.rtt === null ? "" : `, round trip ${aa.rtt.toFixed(1)} ms`}`
    : (aa.reconnects ? "reconnecting…" : "connecting…");
  el.className = aa.connected ? "good" : "bad";
}
function connect() {
  const scheme = location.protocol === "https:" ? "wss:" : "ws:";
  ws = new WebSocket(`${scheme}//${location.host}/xr/ws`);
  aa.ws = ws;
  ws.binaryType = "arraybuffer";
  ws.onopen = () => { backoff = 250; ws.send(JSON.stringify({ type: "hello", session: sessionId })); };
  ws.onmessage = (ev) => {
    if (typeof ev.data !== "string") return;
    const msg = JSON.parse(ev.data);
    if (msg.type === "hello") {
      aa.hello = msg; aa.connected = true; buildCell(msg); showLink();
      $("subjectRow").hidden = !msg.experiment;
    } else if (msg.type === "state") onState(msg);
    else if (msg.type === "pong") {
      aa.rtt = performance.now() - msg.t;
      send({ type: "rtt", ms: aa.rtt });
      showLink();
    } else if (msg.type === "notice") { aa.notices.push(msg.text); $("notice").textContent = msg.text; }
  };
  ws.onclose = () => {
    const was = aa.connected;
    aa.connected = false;
    if (was) aa.reconnects += 1;
    showLink();
    setTimeout(connect, backoff);
    backoff = Math.min(2000, backoff * 2);
  };
  ws.onerror = () => {};
}
setInterval(() => send({ type: "ping", id: aa.framesSent, t: performance.now() }), 1000);

let lastRing = 0;
function onState(s) {
  aa.state = s;
  if (s.rejected && (!aa.rejected || aa.rejected.why !== s.rejected.why)) {
    $("notice").textContent = `The console refused this headset's input: ${s.rejected.why}.`;
  }
  aa.rejected = s.rejected || null;
  cell.matrix.fromArray(s.placement);
  cell.matrixWorldNeedsUpdate = true;
  let i = 0;
  for (const id of aa.hello ? aa.hello.bodies : []) {
    const g = bodies.get(id);
    g.position.set(s.xpos[3 * i], s.xpos[3 * i + 1], s.xpos[3 * i + 2]);
    g.quaternion.set(s.xquat[4 * i + 1], s.xquat[4 * i + 2], s.xquat[4 * i + 3], s.xquat[4 * i]);
    i += 1;
  }
  const m = s.markers;
  for (const k of ["head", "proxy", "segment", "target", "rubber"]) markers[k].visible = false;
  if (m) {
    const L = aa.hello.ray_length;
    ray(markers.head, m.head, L);
    ray(markers.proxy, m.proxy, L);
    if (m.segment) setLine(markers.segment, m.segment.slice(0, 3), m.segment.slice(3));
    if (m.target) { markers.target.position.set(...m.target); markers.target.visible = true; }
    if (m.rubber) { markers.rubber.position.set(...m.rubber); markers.rubber.visible = true; }
  }
  if (s.distractor) {
    distractor.position.set(...s.distractor.pos);
    distractor.material.color.setRGB(...s.distractor.rgb.map((c) => c / 255));
    distractor.visible = true;
  } else distractor.visible = false;
  const e = s.exp;
  if (e && e.rung && !e.answered && e.ring !== lastRing && s.distractor) {
    lastRing = e.ring;
    ringBell(s.distractor.pos);
  }
  if (e) {
    $("subjectRow").hidden = e.state !== "idle";
  }
  buildPanel(s);
}

// -- per XR frame: the head, the controller, its buttons -------------------------------
const buf = new Float64Array(FRAME_VALUES);
let seq = 0;
let lastTrigger = false;
// The proxy: the controller (or tracked hand) that holds Tracking. It stays the proxy
// until another one holds Tracking while it does not: a left-handed operator takes the
// arm with the left hand's grip, and the hand that is not working can rest. Before any
// Tracking, the right hand's controller (or the right hand); else any tracked pointer.
// Never a gaze or transient pointer: its ray is the head's, not the hand's.
let proxyChoice = null, proxyShown = null;
function proxySource(session) {
  const all = [...session.inputSources].filter((s) => s.targetRayMode === "tracked-pointer");
  if (proxyChoice && !all.includes(proxyChoice)) proxyChoice = null; // put down, lost
  const current = proxyChoice || all.find((s) => s.handedness === "right" && !s.hand)
    || all.find((s) => s.handedness === "right") || all[0] || null;
  if (!current || !inputs(current).tracking) {
    const taker = all.find((s) => s !== current && inputs(s).tracking);
    if (taker) proxyChoice = taker;
  }
  const chosen = proxyChoice || current;
  if (chosen !== proxyShown) { // for the tests and the panel: which one it is
    proxyShown = chosen;
    aa.proxy = chosen && { handedness: chosen.handedness, hand: !!chosen.hand };
  }
  return chosen;
}
// Select and squeeze as events, for inputs without a gamepad (hands, some pointers) and
// gamepads whose buttons are not laid out as "xr-standard" says.
const held = new Map();
function listenButtons(session) {
  const set = (k, v) => (e) => {
    const st = held.get(e.inputSource) || {};
    st[k] = v;
    held.set(e.inputSource, st);
  };
  session.addEventListener("selectstart", set("select", true));
  session.addEventListener("selectend", set("select", false));
  session.addEventListener("squeezestart", set("squeeze", true));
  session.addEventListener("squeezeend", set("squeeze", false));
}
// What an input source's buttons say, 0-1 each: trigger (closes the gripper; picks on
// the panel), grip and A (Tracking), B (recenter), the thumbstick's y. On an
// "xr-standard" gamepad by index (on the left controller X and Y stand where A and B
// do); a tracked hand: a pinch held is Tracking, a grab closes the gripper; any other
// gamepad or pointer: its select (trigger) and squeeze (grip) events, whose meaning the
// WebXR spec fixes where button indices it does not.
function inputs(src) {
  const gp = src.gamepad, ev = held.get(src) || {};
  const out = { trigger: 0, grip: 0, a: 0, b: 0, stick: 0 };
  if (src.hand) {
    const pinch = gp && gp.buttons[0] ? gp.buttons[0].value : 0;
    out.grip = Math.max(pinch, ev.select ? 1 : 0);
    out.trigger = ev.squeeze ? 1 : 0;
  } else if (gp && gp.mapping === "xr-standard") {
    const v = (i) => (gp.buttons[i] ? gp.buttons[i].value : 0);
    out.trigger = v(0); out.grip = v(1); out.a = v(4); out.b = v(5);
    out.stick = gp.axes.length > 3 ? gp.axes[3] : 0;
  } else {
    out.trigger = ev.select ? 1 : 0;
    out.grip = ev.squeeze ? 1 : 0;
  }
  out.tracking = out.grip > PRESSED || out.a > PRESSED;
  return out;
}

// Runtimes without "local-floor" get "local" (origin at the eyes): poses are lifted by
// an assumed standing eye height, so the floor stays at y = 0.
const EYE_HEIGHT_M = 1.6;
let lift = 0;

function sendFrame(time, frame) {
  const space = renderer.xr.getReferenceSpace();
  buf.fill(0);
  buf[0] = 1; buf[1] = ++seq; buf[2] = performance.timeOrigin + time;
  let flags = 0;
  const viewer = frame.getViewerPose(space); // null: tracking lost (the arm holds)
  if (viewer && !aa.dropHead) {
    const p = viewer.transform.position, o = viewer.transform.orientation;
    buf.set([p.x, p.y + lift, p.z, o.x, o.y, o.z, o.w], 4);
    flags |= 1;
  }
  let trigger = false;
  laser.visible = handMesh.visible = false;
  for (const src of [proxySource(frame.session)]) {
    if (!src) continue;
    const pose = frame.getPose(src.targetRaySpace, space);
    if (pose) {
      const p = pose.transform.position, o = pose.transform.orientation;
      buf.set([p.x, p.y + lift, p.z, o.x, o.y, o.z, o.w], 11);
      flags |= 2;
      const pointed = pointedButton(new THREE.Vector3(p.x, p.y, p.z), new THREE.Quaternion(o.x, o.y, o.z, o.w));
      trigger = inputs(src).trigger > PRESSED;
      if (trigger && !lastTrigger && pointed) act(pointed.userData.action);
    }
    const b = inputs(src);
    buf[18] = b.trigger; buf[19] = b.grip; buf[20] = b.a; buf[21] = b.b; buf[23] = b.stick;
  }
  lastTrigger = trigger;
  buf[3] = flags;
  buf[22] = performance.timeOrigin + performance.now();
  // Never queue: a frame behind a full buffer would only add latency.
  if (ws && ws.readyState === WebSocket.OPEN && ws.bufferedAmount < 4096) {
    ws.send(buf.buffer.slice(0));
    aa.framesSent += 1;
  }
}

renderer.setAnimationLoop((time, frame) => {
  if (frame) sendFrame(time, frame);
  placePanel();
  renderer.render(scene, camera);
});

// -- entering VR / AR ------------------------------------------------------------------
async function enter(mode) {
  audioContext(); // a user gesture: the bell may play
  const session = await navigator.xr.requestSession(mode, { optionalFeatures: ["local-floor", "hand-tracking"] });
  aa.session = session;
  listenButtons(session);
  scene.background = mode === "immersive-ar" ? null : background;
  floorGrid.visible = mode !== "immersive-ar";
  session.addEventListener("end", () => { aa.entered = null; scene.background = background; floorGrid.visible = true; });
  try {
    renderer.xr.setReferenceSpaceType("local-floor");
    await renderer.xr.setSession(session);
    lift = 0;
  } catch (e) { // no "local-floor" here
    renderer.xr.setReferenceSpaceType("local");
    await renderer.xr.setSession(session);
    lift = EYE_HEIGHT_M;
  }
  aa.space = lift ? "local" : "local-floor";
  aa.entered = mode;
}
aa.enter = enter;
async function offerXR() {
  if (!navigator.xr) { $("notice").textContent = "This browser has no WebXR (a headset's browser has)."; return; }
  // A runtime may reject the question rather than answer no (a polyfill outside a
  // secure context, a policy): then VR is offered and requestSession says why.
  if (await navigator.xr.isSessionSupported("immersive-vr").catch(() => true)) {
    $("enterVR").disabled = false;
    $("enterVR").onclick = () => enter("immersive-vr").catch((e) => { $("notice").textContent = String(e); });
  }
  if (await navigator.xr.isSessionSupported("immersive-ar").catch(() => false)) {
    $("enterAR").hidden = false;
    $("enterAR").onclick = () => enter("immersive-ar").catch((e) => { $("notice").textContent = String(e); });
  }
}
$("recenter").onclick = () => send({ type: "recenter" });
$("startExp").onclick = () => send({
  type: "exp", action: "start", subject: $("subject").value,
  handedness: $("handedness").value, age_range: $("age").value,
});
window.addEventListener("resize", () => {
  camera.aspect = window.innerWidth / window.innerHeight;
  camera.updateProjectionMatrix();
  renderer.setSize(window.innerWidth, window.innerHeight);
});
connect();
offerXR();
