// zing3d viewer: shows a view model (format "zing3d-viewer-model", version 1) with three.js.
//
// The side panel (hierarchy, search, details) is plain DOM and works without WebGL. The 3D view is built
// after three.js is imported from a blob URL: an ES module cannot be loaded from file:// with src=, so the
// library sits in a type="text/plain" script. State for tests: #object-count holds the number of objects
// listed, body[data-ready] becomes "1" after the first frame (or once the page knows it cannot draw),
// body[data-webgl] is "1" or "0", body[data-room-regions] lists the rooms drawn as regions of floor
// ("id:triangles ..."), body[data-room-extents] counts those drawn as extents, body[data-doorways] the
// doorways drawn, body[data-cloud-points] the fused cloud's points drawn (those of the objects on the
// floor shown). URL hash options: #search=TEXT, #select=OBJECT_ID, #floor=N, #overlays=0.
//
// Two modes. Static: the model is embedded in the page. Live (body[data-live="1"], made by
// live_viewer_html): the page starts from an empty model, loads a session's model from the zing3d server
// at body[data-live-api], follows its event stream and updates the scene in place, and asks queries
// (see live.js; #token=T authenticates).
//
// The app is six files joined in this order into the page's one inline module (src/page.rs), so they
// share one scope: common.js (the model, its lookups, the UI state, DOM and text helpers), panel.js (the
// side panel: hierarchy, search, inspector, legend, layer toggles), scene.js (what three.js draws from
// the model, and its styles), view.js (renderer, camera, render loop, picking and hover, the viewport's
// message, starting the 3D view), live.js (live mode against the server), main.js (a new model or query,
// and the wiring). The others only declare functions and set up their state; main.js starts the page.

let model = JSON.parse(document.getElementById('zing3d-model').textContent);
const $ = (id) => document.getElementById(id);
const LIVE = document.body.dataset.live === '1';

// A query's path and target: a colour no relation status uses.
const QUERY_COLOR = '#ff5fd2';
// The pose a query starts from (the live page's "from"): another such colour.
const POSE_COLOR = '#4fd1ff';
const STATUS_COLORS = {
  consistent: '#5cc98a',
  unchecked: '#8fa3bf',
  indeterminate: '#e5b454',
  contradicted: '#e06464',
};
const CLEAR_COLOR = 0x14171d;
const DEFAULT_TITLE = 'zing3d scene graph';

// Lookups over the model, rebuilt by indexModel whenever the model is replaced.
let objects = [];
let objectById = new Map();
let roomById = new Map();
let relationsByObject = new Map();
function indexModel() {
  objects = model.objects;
  objectById = new Map(objects.map((o) => [o.id, o]));
  roomById = new Map(model.rooms.map((r) => [r.id, r]));
  relationsByObject = new Map();
  model.relations.forEach((r, i) => {
    r.index = i;
    for (const id of [r.source, r.target]) {
      if (!relationsByObject.has(id)) relationsByObject.set(id, []);
      relationsByObject.get(id).push(r);
    }
  });
}
indexModel();

const state = {
  query: '',
  floor: null, // the floor shown (a room's `floor`), null for all; see floorsOf
  selected: null, // { kind: 'object' | 'room' | 'relation' | 'building', id }
  hovered: null,
  // Where the live page's queries start: the robot's position [x, y, z], world frame, metres, or null
  // (live.js: #pose=, or picked on the floor); the scene marks it.
  pose: null,
  collapsed: new Set(),
  show: {
    labels: true, boxes: true, relations: true, contradicted: false, rooms: true, cloud: true,
    cloudByRoom: false, grid: true, history: true,
  },
};
let view = null; // the 3D view, once built

// ---------------------------------------------------------------------------------------------------
// Small helpers. Text from the graph only ever goes through textContent / text nodes.

function h(tag, props, ...children) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(props || {})) {
    if (v == null || v === false) continue;
    if (k === 'class') e.className = v;
    else if (k === 'style') e.style.cssText = v;
    else if (k === 'dataset') Object.assign(e.dataset, v);
    else if (k.startsWith('on')) e.addEventListener(k.slice(2), v);
    else e.setAttribute(k, v === true ? '' : v);
  }
  for (const c of children.flat(Infinity)) {
    if (c != null && c !== false) e.append(c instanceof Node ? c : String(c));
  }
  return e;
}
const fmt = (v, digits = 2, unit = '') =>
  v == null || !Number.isFinite(v) ? '—' : v.toFixed(digits) + unit;
const fmtVec = (v, digits = 2) => (v ? v.map((x) => x.toFixed(digits)).join(', ') : '—');
const plural = (n, one, many) => `${n} ${n === 1 ? one : many || one + 's'}`;
const roomName = (id) => (id == null ? 'no room' : roomById.get(id)?.name ?? `room ${id}`);
const objectName = (id) => objectById.get(id)?.label || `object ${id}`;
const queryTerms = () => state.query.toLowerCase().split(/\s+/).filter(Boolean);

// Floors. A room may carry a floor index (`rooms[].floor`, an integer) once the graph has a floor layer;
// with rooms on two floors or more the panel offers a floor selector, and the scene and the list show
// the floor chosen (objects in no room, and rooms with no floor, on every floor).

/** The distinct floors of the model's rooms, ascending. */
function floorsOf() {
  return [...new Set(model.rooms.map((r) => r.floor).filter(Number.isInteger))].sort((a, b) => a - b);
}

/** Whether the room with this id (or no room: null) is on the floor shown. */
function roomOnFloor(id) {
  if (state.floor == null || id == null) return true;
  const floor = roomById.get(id)?.floor;
  return !Number.isInteger(floor) || floor === state.floor;
}

function matches(o, terms) {
  if (!terms.length) return true;
  const hay = `${o.label} ${o.category}`.toLowerCase();
  return terms.every((t) => hay.includes(t));
}

/** `text` with the first occurrence of each query term wrapped in <mark>. */
function highlighted(text, terms) {
  if (!terms.length || !text) return [text];
  const lower = text.toLowerCase();
  const spans = [];
  for (const t of terms) {
    const i = lower.indexOf(t);
    if (i >= 0) spans.push([i, i + t.length]);
  }
  spans.sort((a, b) => a[0] - b[0]);
  const out = [];
  let at = 0;
  for (const [s, e] of spans) {
    if (s < at) continue;
    out.push(text.slice(at, s), h('mark', {}, text.slice(s, e)));
    at = e;
  }
  out.push(text.slice(at));
  return out;
}

const link = (text, onclick) =>
  h('span', { class: 'link', role: 'link', tabindex: '0', onclick, onkeydown: (e) => e.key === 'Enter' && onclick() }, text);
const objectLink = (id) => link(objectName(id), () => select({ kind: 'object', id }, { focus: true }));
const statusTag = (status) => h('span', { class: `status ${status}` }, status);

