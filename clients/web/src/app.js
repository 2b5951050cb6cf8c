// The relit lighting page: connects to the server that served it (WebSocket /ws), opens a
// cache, holds the session's rig as the page's model, sends each change as the protocol's
// messages (LightDelta, AddLight, RemoveLight, SetRig, PlaceHighlight, ...) and paints the
// subscribed frames. Every state the page shows comes from the server's replies and frames;
// on a lost connection it reconnects and restores the session (cache, rig, subscription).
import { Connection, PixelFormat, ShadowState, value } from "./protocol.js";
import { BLOCKER, COMPONENTS, GENERAL } from "./fields.js";
import defaultRig from "relit-default-rig";

const $ = (id) => document.getElementById(id);
const state = {
  conn: null,
  session: 0,
  width: 0,
  height: 0,
  rig: JSON.parse(defaultRig),
  selected: null,
  editId: 0,
  sent: new Map(), // edit id -> time sent (performance.now)
  latencies: [],
  frames: 0,
  lastFrame: null, // { edit, settled, pixels (Uint8ClampedArray) }
  lastPreview: null, // the last frame-budget preview shown: { light, factor, text }
  shadows: {},
  undo: [],
  redo: [],
  exposure: 0,
  picked: null, // the object last hovered: { id, name }
  snapshot: null, // the A/B wipe's A: { pixels, width, height, label }
  wipe: 0.5, // where the wipe divides A (left) from the live frame, 0..1
  wantOpen: false,
  reconnectTimer: null,
};
window.relit = state; // for the browser tests and the console

function status(text, bad = false) {
  $("status").textContent = text;
  $("status").classList.toggle("bad", bad);
}

function showError(e) {
  const box = $("error");
  box.textContent = e ? String(e.message || e) : "";
  box.hidden = !e;
  if (e) console.warn(e);
}

function wsUrl() {
  const proto = location.protocol === "https:" ? "wss:" : "ws:";
  return `${proto}//${location.host}/ws`;
}

// -- connection ---------------------------------------------------------------------------

async function connect() {
  clearTimeout(state.reconnectTimer);
  status("connecting…");
  try {
    state.conn = await Connection.open(wsUrl(), $("token").value, onPush, onClose);
    const h = state.conn.hello;
    status(`connected to ${h.server} on ${h.device}`);
    showError(null);
    if (state.wantOpen) await openCache();
  } catch (e) {
    state.conn = null;
    showError(e);
    // A refusal stands until the user changes something (the token): no retry loop.
    state.refused = e.code === "AUTH" || e.code === "VERSION";
    status(e.code === "AUTH" ? "refused: wrong or missing token (enter it and press Open)" : "disconnected", true);
    if (!state.refused) scheduleReconnect();
  }
}

function onClose() {
  if (state.refused) return; // the server closed after refusing the handshake
  state.conn = null;
  state.session = 0;
  status("disconnected — reconnecting…", true);
  scheduleReconnect();
}

function scheduleReconnect() {
  clearTimeout(state.reconnectTimer);
  state.reconnectTimer = setTimeout(connect, 1000);
}

async function call(name, message) {
  if (!state.conn) throw new Error("disconnected");
  return state.conn.call(name, message);
}

/** Runs a request, showing a refusal as a readable message instead of throwing. */
async function attempt(f) {
  try {
    const r = await f();
    showError(null);
    return r;
  } catch (e) {
    showError(e);
    return undefined;
  }
}

async function openCache() {
  state.wantOpen = true;
  const opened = await call("open_session", { cache: $("cache").value });
  // Another cache replaces the session (the rig carries over): the old one is closed.
  if (state.session) await call("close_session", { session: state.session }).catch(() => {});
  state.session = Number(opened.session);
  state.width = opened.width;
  state.height = opened.height;
  const canvas = $("canvas");
  canvas.width = opened.width;
  canvas.height = opened.height;
  fit();
  await call("set_rig", { session: state.session, rig_json: JSON.stringify(state.rig) });
  await subscribe();
  await markEdit();
  renderLights();
  status(`${$("cache").value}: ${opened.width} x ${opened.height}, ${state.rig.lights.length} lights — ${state.conn.hello.server}`);
}

function subscribe() {
  return call("subscribe", {
    session: state.session,
    enabled: true,
    request: { session: state.session, format: PixelFormat.RGBA8, exposure: state.exposure },
  });
}

/** The cache browser: the folders and EXR files of `dir` under the server's root (ListCaches);
 * a cache opens on a click, a file that is not one says why. */
async function browse(dir) {
  const list = await attempt(() => call("list_caches", { dir }));
  if (!list) return;
  $("browser").hidden = false;
  $("browser-dir").textContent = `root/${list.dir}`;
  const body = $("browser-list");
  body.replaceChildren();
  const row = (cells, cls, onclick, path) => {
    const tr = document.createElement("tr");
    tr.className = cls;
    if (path !== undefined) tr.dataset.path = path;
    for (const c of cells) {
      const td = document.createElement("td");
      td.textContent = c;
      tr.append(td);
    }
    if (onclick) tr.onclick = onclick;
    body.append(tr);
    return tr;
  };
  const mb = (b) => (b >= 1 << 20 ? `${(b / (1 << 20)).toFixed(1)} MB` : `${Math.ceil(b / 1024)} KB`);
  if (list.dir) row(["..", "up", ""], "entry", () => browse(list.dir.split("/").slice(0, -1).join("/")), "..");
  for (const e of list.entries) {
    const name = e.path.split("/").pop();
    if (e.folder) row([`${name}/`, "folder", ""], "entry", () => browse(e.path), e.path);
    else if (e.error) row([name, "not a cache", e.error], "bad", null, e.path).title = e.error;
    else {
      const size = `${e.width} × ${e.height}${Number(e.fragments) ? `, ${e.fragments} fragments` : ""}`;
      row([name, size, mb(Number(e.bytes))], "entry", () => {
        $("cache").value = e.path;
        $("browser").hidden = true;
        attempt(openCache);
      }, e.path);
    }
  }
  if (list.truncated) row(["…", `only the first ${list.entries.length} entries`, ""], "bad");
}

// -- frames -------------------------------------------------------------------------------

function onPush(which, body) {
  if (which === "frame") paint(body);
  else if (which === "error") showError(new Error(body.message));
}

/** Sizes the canvas to fill the view (less its bar) at the frame's aspect. */
function fit() {
  const c = $("canvas");
  const view = $("view");
  const w = view.clientWidth - 16;
  const h = view.clientHeight - $("viewbar").offsetHeight - 24;
  if (w <= 0 || h <= 0) return;
  const scale = Math.min(w / c.width, h / c.height);
  c.style.width = `${Math.floor(c.width * scale)}px`;
  c.style.height = `${Math.floor(c.height * scale)}px`;
}
window.addEventListener("resize", () => {
  fit();
  draw();
});

function paint(f) {
  if (Number(f.session) !== state.session) return;
  const px = new Uint8ClampedArray(f.pixels.buffer, f.pixels.byteOffset, f.pixels.byteLength).slice();
  // RGBA8 frames hold colour premultiplied by coverage: shown over black, alpha is done.
  for (let i = 3; i < px.length; i += 4) px[i] = 255;
  const canvas = $("canvas");
  if (canvas.width !== f.width || canvas.height !== f.height) {
    canvas.width = f.width;
    canvas.height = f.height;
    fit();
  }
  state.lastFrame = { edit: Number(f.last_edit_id), settled: f.settled, pixels: px };
  draw();
  const edit = Number(f.last_edit_id);
  const now = performance.now();
  for (const [id, t] of state.sent) {
    if (id <= edit) {
      state.latencies.push(now - t);
      state.sent.delete(id);
      $("latency").textContent = `edit → paint: ${(now - t).toFixed(1)} ms`;
    }
  }
  state.frames += 1;
  for (const s of f.shadows || []) state.shadows[s.light] = ShadowState[s.state] || "SHADOW_OFF";
  canvas.dataset.frames = String(state.frames);
  canvas.dataset.lastEdit = String(edit);
  canvas.dataset.settled = String(!!f.settled);
  // The frame budget's preview (docs/web.md): which light was reduced, by what factor.
  const factor = Number(f.reduced_factor || 0);
  canvas.dataset.reduced = String(factor);
  const quality = factor > 1 ? `preview: ${f.reduced_light} at 1/${factor}` : f.settled ? "full quality" : "";
  $("quality").textContent = quality;
  if (factor > 1) state.lastPreview = { light: f.reduced_light, factor, text: quality };
  renderShadowStates();
}

/** Puts the last frame on the canvas: with the A/B wipe on, the snapshot (A) left of the
 * divider and the live frame right of it. */
function draw() {
  const canvas = $("canvas");
  const f = state.lastFrame;
  if (!f) return;
  const { width: w, height: h } = canvas;
  const a = state.snapshot;
  const wiping = $("wipe-on").checked && a && a.width === w && a.height === h;
  let px = f.pixels;
  if (wiping) {
    const split = Math.round(state.wipe * w);
    px = px.slice();
    for (let y = 0; y < h; y++) px.set(a.pixels.subarray(y * w * 4, (y * w + split) * 4), y * w * 4);
  }
  canvas.getContext("2d").putImageData(new ImageData(px, w, h), 0, 0);
  placeWipeLine(wiping);
}

/** The divider over the canvas, where the wipe splits it. */
function placeWipeLine(show) {
  const line = $("wipe-line");
  line.hidden = !show;
  if (!show) return;
  const c = $("canvas");
  const view = $("view").getBoundingClientRect();
  const r = c.getBoundingClientRect();
  line.style.left = `${r.left - view.left + state.wipe * r.width - 1}px`;
  line.style.top = `${r.top - view.top}px`;
  line.style.height = `${r.height}px`;
}

/** Keeps the frame on the canvas as A for the wipe. */
function takeSnapshot() {
  const f = state.lastFrame;
  if (!f) return showError(new Error("no frame to keep yet: open a cache"));
  const c = $("canvas");
  state.snapshot = { pixels: f.pixels.slice(), width: c.width, height: c.height, label: new Date().toLocaleTimeString() };
  $("snap-label").textContent = `A: ${state.snapshot.label}`;
  $("wipe-on").checked = true;
  draw();
}

function setWipe(x) {
  state.wipe = Math.min(1, Math.max(0, x));
  $("wipe").value = String(state.wipe);
  draw();
}

// -- the rig model and edits ---------------------------------------------------------------

const light = (name) => state.rig.lights.find((l) => l.name === name);

function snapshot() {
  state.undo.push(JSON.stringify(state.rig));
  if (state.undo.length > 200) state.undo.shift();
  state.redo = [];
}

/** Sets `fields` of light `name` (null clears a field) in the model and on the server. */
async function edit(name, fields) {
  const l = light(name);
  for (const [k, v] of Object.entries(fields)) {
    if (v === null) delete l[k];
    else l[k] = v;
  }
  const id = ++state.editId;
  state.sent.set(id, performance.now());
  const wire = {};
  for (const [k, v] of Object.entries(fields)) wire[k] = value(v);
  return attempt(() => call("light_delta", { session: state.session, light: name, fields: wire, edit_id: id }));
}

async function replaceRig(rig) {
  const ok = await attempt(() => call("set_rig", { session: state.session, rig_json: JSON.stringify(rig) }));
  if (ok !== undefined) {
    state.rig = rig;
    if (state.selected && !light(state.selected)) state.selected = null;
    renderLights();
    await markEdit();
  }
  return ok !== undefined;
}

/** SetRig carries no edit id: an empty delta after it does, so the frames that include the
 * new rig are known (their last_edit_id reaches it), for the latency readout and the tests. */
async function markEdit() {
  if (!state.rig.lights.length) return;
  const id = ++state.editId;
  state.sent.set(id, performance.now());
  await attempt(() => call("light_delta", { session: state.session, light: state.rig.lights[0].name, fields: {}, edit_id: id }));
}

/** Brings the session to `target`: as deltas of the changed fields when the lights are the
 * same ones in the same order (only those lights re-render, shadows that did not change are
 * kept, as for any edit), else as a whole new rig (SetRig). */
async function applyRig(target) {
  const names = (r) => r.lights.map((l) => `${l.name}/${l.type}`).join("\n");
  const groups = (r) => JSON.stringify(r.light_groups || {});
  if (names(target) !== names(state.rig) || groups(target) !== groups(state.rig)) return replaceRig(target);
  const pending = [];
  target.lights.forEach((want, i) => {
    const have = state.rig.lights[i];
    const fields = {};
    for (const k of new Set([...Object.keys(have), ...Object.keys(want)])) {
      if (JSON.stringify(have[k]) !== JSON.stringify(want[k])) fields[k] = k in want ? want[k] : null;
    }
    if (Object.keys(fields).length) pending.push(edit(want.name, fields));
  });
  await Promise.all(pending);
  state.rig = target;
  renderLights();
  return true;
}

async function undo() {
  if (!state.undo.length) return;
  const before = state.undo.pop();
  state.redo.push(JSON.stringify(state.rig));
  await applyRig(JSON.parse(before));
}

async function redo() {
  if (!state.redo.length) return;
  const after = state.redo.pop();
  state.undo.push(JSON.stringify(state.rig));
  await applyRig(JSON.parse(after));
}

// -- the light list and inspector ---------------------------------------------------------

function renderLights() {
  const body = $("lights").tBodies[0];
  body.replaceChildren();
  for (const l of state.rig.lights) {
    const tr = document.createElement("tr");
    tr.dataset.light = l.name;
    tr.classList.toggle("selected", l.name === state.selected);
    const name = document.createElement("td");
    name.className = "name";
    name.textContent = `${l.name} (${l.type})`;
    name.onclick = () => select(l.name);
    name.ondblclick = () => rename(l.name);
    tr.append(name);
    for (const flag of ["mute", "solo"]) {
      const td = document.createElement("td");
      const box = document.createElement("input");
      box.type = "checkbox";
      box.checked = !!l[flag];
      box.dataset.flag = flag;
      box.onchange = () => {
        snapshot();
        edit(l.name, { [flag]: box.checked });
      };
      td.append(box);
      tr.append(td);
    }
    const sh = document.createElement("td");
    sh.className = "shadow";
    tr.append(sh);
    body.append(tr);
  }
  renderShadowStates();
  renderInspector();
}

function renderShadowStates() {
  for (const tr of $("lights").tBodies[0].rows) {
    const st = state.shadows[tr.dataset.light] || "SHADOW_OFF";
    const word = st.replace("SHADOW_", "").toLowerCase();
    const td = tr.querySelector("td.shadow");
    td.textContent = word;
    td.className = `shadow shadow-${word}`;
  }
}

function select(name) {
  state.selected = name;
  renderLights();
}

async function rename(name) {
  const to = prompt(`Rename ${name} to`, name);
  if (!to || to === name) return;
  snapshot();
  const rig = JSON.parse(JSON.stringify(state.rig));
  rig.lights.find((l) => l.name === name).name = to;
  if (await replaceRig(rig)) select(to);
}

/** The control for field `f` of light `l` (its value, or the field's default). */
function control(l, f) {
  const current = l[f.name] !== undefined ? l[f.name] : f.def;
  let dragging = false;
  return fieldControl(f, current, {
    // A slider's drag is one undo step: a snapshot at its first input event.
    live: (v) => {
      if (!dragging) snapshot();
      dragging = true;
      edit(l.name, { [f.name]: v });
    },
    done: () => (dragging = false),
    commit: (v) => {
      snapshot();
      dragging = false;
      edit(l.name, { [f.name]: v }).then(() => ["links", "blockers"].includes(f.kind) && renderInspector());
    },
    light: l,
  });
}

/** A labelled control for a field of kind f.kind holding `current`; `on.live(v)` while a slider
 * moves, `on.done()` when it is let go, `on.commit(v)` for a finished change. */
function fieldControl(f, current, on) {
  // Lists of buttons are not one control: a label would pass its clicks to the first button.
  const label = document.createElement(["links", "blockers"].includes(f.kind) ? "div" : "label");
  label.className = "field";
  const span = document.createElement("span");
  span.textContent = f.name;
  label.append(span);
  if (f.kind === "number" || f.kind === "integer") {
    const slider = document.createElement("input");
    Object.assign(slider, { type: "range", min: f.min, max: f.max, step: f.step, value: Math.min(f.max, current) });
    slider.dataset.field = f.name;
    const num = document.createElement("input");
    Object.assign(num, { type: "number", step: f.step, value: current });
    num.dataset.number = f.name;
    slider.oninput = () => {
      num.value = slider.value;
      on.live(Number(slider.value));
    };
    slider.onchange = () => on.done();
    num.onchange = () => {
      slider.value = num.value;
      on.commit(Number(num.value));
    };
    label.append(slider, num);
  } else if (f.kind === "color") {
    const pick = document.createElement("input");
    pick.type = "color";
    const hex = (c) => "#" + c.map((v) => Math.round(Math.min(1, Math.max(0, v)) ** (1 / 2.2) * 255).toString(16).padStart(2, "0")).join("");
    pick.value = hex(current);
    pick.dataset.field = f.name;
    pick.oninput = () => on.live([1, 3, 5].map((i) => (parseInt(pick.value.slice(i, i + 2), 16) / 255) ** 2.2));
    pick.onchange = () => on.done();
    label.append(pick);
  } else if (f.kind === "vec3" || f.kind === "vec2") {
    const wrap = document.createElement("span");
    const n = f.kind === "vec3" ? 3 : 2;
    const inputs = [];
    for (let i = 0; i < n; i++) {
      const num = document.createElement("input");
      Object.assign(num, { type: "number", step: f.step, value: current[i] });
      num.onchange = () => on.commit(inputs.map((x) => Number(x.value)));
      inputs.push(num);
      wrap.append(num);
    }
    wrap.dataset.field = f.name;
    label.append(wrap);
  } else if (f.kind === "flag") {
    const box = document.createElement("input");
    box.type = "checkbox";
    box.checked = !!current;
    box.dataset.field = f.name;
    box.onchange = () => on.commit(box.checked);
    label.append(box);
  } else if (f.kind === "choice" || f.kind === "light") {
    // A choice, or another light of the rig (shadowfrom: none clears the field).
    const sel = document.createElement("select");
    sel.dataset.field = f.name;
    const choices = f.kind === "choice" ? f.choices : ["", ...state.rig.lights.map((x) => x.name).filter((n) => n !== on.light.name)];
    for (const c of choices) sel.append(new Option(c || "(none)", c, false, c === current));
    sel.onchange = () => on.commit(f.kind === "light" && !sel.value ? null : sel.value);
    label.append(sel);
  } else if (f.kind === "links") {
    label.append(linksControl(f, current, on));
  } else if (f.kind === "blockers") {
    label.append(blockersControl(current, on));
  } else {
    const text = document.createElement("input");
    text.value = current;
    text.dataset.field = f.name;
    text.onchange = () => on.commit(text.value === "" && f.name !== "name" ? null : text.value);
    label.append(text);
  }
  return label;
}

/** A linking list (include, exclude, shadownoncasters): object names, globs and ids as chips;
 * type one to add it (a number is an id), or add the object last hovered in the image. */
function linksControl(f, current, on) {
  const wrap = document.createElement("span");
  wrap.className = "links";
  wrap.dataset.field = f.name;
  current.forEach((item, i) => {
    const chip = document.createElement("button");
    chip.className = "chip";
    chip.textContent = `${item} ×`;
    chip.title = `remove ${item}`;
    chip.onclick = (ev) => {
      ev.preventDefault();
      on.commit(current.filter((_, k) => k !== i));
    };
    wrap.append(chip);
  });
  const add = document.createElement("input");
  add.placeholder = "name, glob or id";
  add.size = 12;
  add.onchange = () => {
    const t = add.value.trim();
    if (t) on.commit([...current, /^\d+$/.test(t) ? Number(t) : t]);
  };
  const picked = document.createElement("button");
  picked.textContent = "+ picked";
  picked.title = "add the object last hovered in the image";
  picked.onclick = (ev) => {
    ev.preventDefault();
    const p = state.picked;
    if (!p) return showError(new Error("hover over an object in the image first"));
    on.commit([...current, p.name || p.id]);
  };
  wrap.append(add, picked);
  return wrap;
}

/** The light's blockers: a fieldset of controls per blocker, add and remove. Every change sends
 * the whole list (one field, as a rig file holds it). */
function blockersControl(current, on) {
  const wrap = document.createElement("div");
  wrap.className = "blockers";
  wrap.dataset.field = "blockers";
  const list = current.map((b) => ({ ...b }));
  const withChanged = (i, k, v) => list.map((b, j) => (j === i ? Object.fromEntries(Object.entries({ ...b, [k]: v }).filter(([, x]) => x !== null)) : b));
  list.forEach((b, i) => {
    const fs = document.createElement("fieldset");
    fs.dataset.blocker = String(i);
    const legend = document.createElement("legend");
    legend.textContent = b.name || `blocker ${i + 1}`;
    const remove = document.createElement("button");
    remove.textContent = "remove";
    remove.onclick = (ev) => {
      ev.preventDefault();
      on.commit(list.filter((_, j) => j !== i));
    };
    legend.append(" ", remove);
    fs.append(legend);
    for (const f of BLOCKER) {
      const value = b[f.name] !== undefined ? b[f.name] : f.def;
      fs.append(
        fieldControl(f, value, {
          live: (v) => {
            list[i] = withChanged(i, f.name, v)[i];
            on.live(list.map((x) => ({ ...x })));
          },
          done: on.done,
          commit: (v) => on.commit(withChanged(i, f.name, v)),
          light: on.light,
        }),
      );
    }
    wrap.append(fs);
  });
  const add = document.createElement("button");
  add.textContent = "Add blocker";
  add.dataset.action = "add-blocker";
  add.onclick = (ev) => {
    ev.preventDefault();
    on.commit([...list, newBlocker(on.light, list.length)]);
  };
  wrap.append(add);
  return wrap;
}

/** A blocker halfway between the light and where it aims, facing it. */
function newBlocker(l, n) {
  const from = l.position || [0, 3, 3];
  const to = l.aim || [0, 0, 0];
  const center = from.map((v, i) => (v + to[i]) / 2);
  const d = to.map((v, i) => v - from[i]);
  // x axis: horizontal, across the beam; y axis: completes the frame.
  let x = [d[2], 0, -d[0]];
  if (Math.hypot(...x) < 1e-6) x = [1, 0, 0];
  const y = [d[1] * x[2] - d[2] * x[1], d[2] * x[0] - d[0] * x[2], d[0] * x[1] - d[1] * x[0]];
  const unit = (v) => v.map((c) => +(c / Math.hypot(...v)).toFixed(4));
  return { name: `blocker${n + 1}`, center: center.map((c) => +c.toFixed(3)), xaxis: unit(x), yaxis: unit(y), width: 0.25, height: 0.25 };
}

function renderInspector() {
  const box = $("inspector");
  box.replaceChildren();
  const l = state.selected && light(state.selected);
  if (!l) {
    box.textContent = "Select a light.";
    return;
  }
  const general = document.createElement("fieldset");
  general.innerHTML = `<legend>${l.name}: ${l.type}</legend>`;
  for (const f of GENERAL) if (!f.types || f.types.includes(l.type)) general.append(control(l, f));
  box.append(general);
  for (const c of COMPONENTS) {
    if (!c.types.includes(l.type)) continue;
    const fs = document.createElement("fieldset");
    const fields = c.fields.filter((f) => !f.types || f.types.includes(l.type));
    const given = (f) => l[f.name] !== undefined && !(f.name === "shadow" && l.shadow === false) && !(f.name === "blockers" && !l.blockers.length);
    const on = fields.some(given);
    const legend = document.createElement("legend");
    const toggle = document.createElement("input");
    toggle.type = "checkbox";
    toggle.checked = on;
    toggle.dataset.component = c.name;
    toggle.onchange = () => {
      snapshot();
      // A component is on exactly when one of its fields is given (docs/rig.md).
      const first = fields[0];
      // Linking switches on as an empty exclude list (everything still lit), blockers as one
      // blocker in the beam.
      const start = c.name === "linking" ? { exclude: [] } : c.name === "blockers" ? { blockers: [newBlocker(l, 0)] } : { [first.name]: first.kind === "flag" ? true : first.def };
      if (toggle.checked) edit(l.name, start);
      else edit(l.name, Object.fromEntries(fields.map((f) => [f.name, null]))).then(renderInspector);
      if (toggle.checked) renderInspector();
    };
    legend.append(toggle, ` ${c.name}`);
    fs.append(legend);
    if (on) for (const f of fields) fs.append(control(l, f));
    box.append(fs);
  }
}

// -- direct manipulation -------------------------------------------------------------------

function pixelOf(ev) {
  const c = $("canvas");
  const r = c.getBoundingClientRect();
  return {
    x: Math.min(c.width - 1, Math.max(0, Math.floor(((ev.clientX - r.left) / r.width) * c.width))),
    y: Math.min(c.height - 1, Math.max(0, Math.floor(((ev.clientY - r.top) / r.height) * c.height))),
  };
}

/** Whether a press at `ev` grabs the wipe's divider (within 6 screen pixels of it). */
function onWipeLine(ev) {
  if ($("wipe-line").hidden) return false;
  const r = $("canvas").getBoundingClientRect();
  return Math.abs(ev.clientX - (r.left + state.wipe * r.width)) <= 6;
}

let pressed = null;
let wipeDrag = false;
$("canvas").addEventListener("mousedown", (ev) => {
  wipeDrag = onWipeLine(ev);
  pressed = wipeDrag ? null : pixelOf(ev);
});
window.addEventListener("mousemove", (ev) => {
  if (!wipeDrag) return;
  const r = $("canvas").getBoundingClientRect();
  setWipe((ev.clientX - r.left) / r.width);
});
window.addEventListener("mouseup", () => (wipeDrag = false));
$("canvas").addEventListener("mouseup", async (ev) => {
  if (wipeDrag) return;
  const to = pixelOf(ev);
  const from = pressed || to;
  pressed = null;
  if (!state.session || !state.selected) return showError(state.session ? new Error("select a light to place") : null);
  snapshot();
  const id = ++state.editId;
  state.sent.set(id, performance.now());
  const placed = $("place-shadow").checked
    ? await attempt(() => call("place_shadow", { session: state.session, light: state.selected, from_x: from.x, from_y: from.y, to_x: to.x, to_y: to.y, edit_id: id }))
    : await attempt(() => call("place_highlight", { session: state.session, light: state.selected, x: to.x, y: to.y, edit_id: id }));
  if (placed === undefined) return state.undo.pop();
  await refreshRig();
});

let hoverTimer = null;
$("canvas").addEventListener("mousemove", (ev) => {
  if (!state.session) return;
  clearTimeout(hoverTimer);
  hoverTimer = setTimeout(async () => {
    const p = pixelOf(ev);
    const r = await call("pick", { session: state.session, x: p.x, y: p.y }).catch(() => null);
    if (!r) return;
    state.picked = r.object_id ? { id: r.object_id, name: r.object_name } : null;
    $("pick").textContent = r.object_id ? `${r.object_name || "object " + r.object_id}: ${r.lights.slice(0, 3).join(", ")}` : "no surface";
  }, 60);
});

/** Reads the session's rig back (GetRig): what manipulation or another client changed. */
async function refreshRig() {
  const r = await attempt(() => call("get_rig", { session: state.session }));
  if (r) {
    state.rig = JSON.parse(r.rig_json);
    renderLights();
  }
  return r;
}

// -- the bars and keys ----------------------------------------------------------------------

$("open").onclick = async () => {
  state.wantOpen = true;
  state.refused = false;
  if (!state.conn) return connect();
  await attempt(openCache);
};
$("browse").onclick = () => (state.conn ? browse($("cache").value.split("/").slice(0, -1).join("/")) : showError(new Error("not connected")));
$("browser-close").onclick = () => ($("browser").hidden = true);
$("snap").onclick = takeSnapshot;
$("wipe-on").onchange = draw;
$("wipe").oninput = () => setWipe(Number($("wipe").value));
$("exposure").oninput = () => {
  state.exposure = Number($("exposure").value);
  $("exposure-value").textContent = $("exposure").value;
  if (state.session) attempt(subscribe);
};
$("add").onclick = async () => {
  const type = $("new-type").value;
  let n = 1;
  while (light(`${type}${n}`)) n++;
  const l = { name: `${type}${n}`, type };
  if (type !== "dome") l.position = [0, 3, 3];
  if (["spot", "distant", "rect"].includes(type)) l.aim = [0, 0, 0];
  if (type === "dome") l.environment_color = [0.2, 0.2, 0.25];
  snapshot();
  const ok = await attempt(() => call("add_light", { session: state.session, light_json: JSON.stringify(l), edit_id: ++state.editId }));
  if (ok !== undefined) {
    state.rig.lights.push(l);
    select(l.name);
  } else state.undo.pop();
};
$("remove").onclick = async () => {
  if (!state.selected) return;
  snapshot();
  const name = state.selected;
  const ok = await attempt(() => call("remove_light", { session: state.session, light: name, edit_id: ++state.editId }));
  if (ok !== undefined) {
    state.rig.lights = state.rig.lights.filter((l) => l.name !== name);
    state.selected = null;
    renderLights();
  } else state.undo.pop();
};
$("undo").onclick = undo;
$("redo").onclick = redo;
$("save").onclick = async () => {
  const r = await refreshRig();
  if (!r) return;
  const a = document.createElement("a");
  a.href = URL.createObjectURL(new Blob([r.rig_json], { type: "application/json" }));
  a.download = "rig.json";
  a.click();
};
$("load").onchange = async () => {
  const file = $("load").files[0];
  if (!file) return;
  let rig;
  try {
    rig = JSON.parse(await file.text());
  } catch (e) {
    return showError(new Error(`${file.name}: not JSON (${e.message})`));
  }
  snapshot();
  if (!(await replaceRig(rig))) state.undo.pop();
};
const help = (show) => ($("help").hidden = !show);
$("help-button").onclick = () => help($("help").hidden);
$("help-close").onclick = () => help(false);
document.addEventListener("keydown", (ev) => {
  if (ev.target.tagName === "INPUT" && ev.target.type !== "range" && ev.target.type !== "checkbox") return;
  const key = ev.key.toLowerCase();
  if ((ev.ctrlKey || ev.metaKey) && key === "z") {
    ev.preventDefault();
    return ev.shiftKey ? redo() : undo();
  }
  if ((ev.ctrlKey || ev.metaKey) && key === "y") return redo();
  if (ev.key === "?") return help($("help").hidden);
  if (ev.key === "Escape") {
    $("browser").hidden = true;
    return help(false);
  }
  if (key === "a" && !ev.ctrlKey && !ev.metaKey) return takeSnapshot();
  if (key === "w" && !ev.ctrlKey && !ev.metaKey) {
    $("wipe-on").checked = !$("wipe-on").checked;
    return draw();
  }
  const l = state.selected && light(state.selected);
  if (l && (key === "m" || key === "s")) {
    const flag = key === "m" ? "mute" : "solo";
    snapshot();
    edit(l.name, { [flag]: !l[flag] }).then(renderLights);
  }
  if (ev.key === "ArrowDown" || ev.key === "ArrowUp") {
    const names = state.rig.lights.map((x) => x.name);
    const i = names.indexOf(state.selected);
    const j = Math.max(0, Math.min(names.length - 1, i + (ev.key === "ArrowDown" ? 1 : -1)));
    if (names.length) select(names[j]);
  }
});

// What the browser tests (tests/web) and the console may call.
window.relitApi = {
  getRig: async () => (await call("get_rig", { session: state.session })).rig_json,
  pixels: () => (state.lastFrame ? Array.from(state.lastFrame.pixels) : null),
};

// The token can come in the address (#token=...), so a link opens a ready page.
const hash = new URLSearchParams(location.hash.slice(1));
if (hash.get("token")) $("token").value = hash.get("token");
if (hash.get("cache")) $("cache").value = hash.get("cache");
fit();
connect();
