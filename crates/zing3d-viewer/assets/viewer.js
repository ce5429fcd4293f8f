// zing3d viewer: shows a view model (format "zing3d-viewer-model", version 1) with three.js.
//
// The side panel (hierarchy, search, details) is plain DOM and works without WebGL. The 3D view is built
// after three.js is imported from a blob URL: an ES module cannot be loaded from file:// with src=, so the
// library sits in a type="text/plain" script. State for tests: #object-count holds the number of objects
// listed, body[data-ready] becomes "1" after the first frame (or once the page knows it cannot draw),
// body[data-webgl] is "1" or "0". URL hash options: #search=TEXT, #select=OBJECT_ID, #overlays=0.
//
// Two modes. Static: the model is embedded in the page. Live (body[data-live="1"], made by
// live_viewer_html): the page starts from an empty model, loads a session's model from the zing3d server
// at body[data-live-api], follows its event stream and updates the scene in place, and asks queries
// (see "Live mode" below; #token=T authenticates).

let model = JSON.parse(document.getElementById('zing3d-model').textContent);
const $ = (id) => document.getElementById(id);
const LIVE = document.body.dataset.live === '1';

// A query's path and target: a colour no relation status uses.
const QUERY_COLOR = '#ff5fd2';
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
  selected: null, // { kind: 'object' | 'room' | 'relation' | 'building', id }
  hovered: null,
  collapsed: new Set(),
  show: {
    labels: true, boxes: true, relations: true, contradicted: false, rooms: true, cloud: true,
    cloudByRoom: false, grid: true,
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

// ---------------------------------------------------------------------------------------------------
// Side panel: stats, hierarchy, search.

function renderStats() {
  $('room-count').textContent = String(model.rooms.length);
  const rel = $('relation-count');
  rel.textContent = String(model.stats.live_relations);
  const hidden = model.stats.relations - model.stats.live_relations;
  if (hidden) rel.parentElement.title = `${hidden} more with only contradicted predicates`;
  else rel.parentElement.removeAttribute('title');
}

function groups() {
  const out = model.rooms.map((r) => ({
    key: `room:${r.id}`,
    room: r,
    members: r.objects.map((id) => objectById.get(id)).filter(Boolean),
  }));
  const unassigned = objects.filter((o) => o.room == null || !roomById.has(o.room));
  if (unassigned.length) out.push({ key: 'none', room: null, members: unassigned });
  return out;
}

function toggleCollapsed(key) {
  if (state.collapsed.has(key)) state.collapsed.delete(key);
  else state.collapsed.add(key);
  renderTree();
}

function renderTree() {
  const terms = queryTerms();
  const sel = state.selected;
  const isSel = (kind, id) => sel && sel.kind === kind && sel.id === id;
  let listed = 0;
  const roomsUl = h('ul');
  for (const g of groups()) {
    const shown = g.members.filter((o) => matches(o, terms));
    listed += shown.length;
    if (terms.length && !shown.length) continue;
    const collapsed = state.collapsed.has(g.key) && !terms.length;
    const color = g.room ? g.room.color : model.unassigned_color;
    const roomRow = h(
      'div',
      {
        class: `row room${g.room && isSel('room', g.room.id) ? ' selected' : ''}`,
        dataset: { key: g.key },
        title: g.room ? `${g.room.name} (${g.room.room_type})` : 'objects in no room',
        onclick: () => (g.room ? select({ kind: 'room', id: g.room.id }, { focus: true }) : toggleCollapsed(g.key)),
      },
      h('span', { class: 'caret', onclick: (e) => { e.stopPropagation(); toggleCollapsed(g.key); } }, collapsed ? '▸' : '▾'),
      h('span', { class: 'swatch', style: `background:${color}` }),
      h('span', { class: 'name' }, g.room ? g.room.name : 'Unassigned'),
      h('span', { class: 'badge' }, terms.length ? `${shown.length}/${g.members.length}` : String(g.members.length)),
    );
    const inner = h('ul');
    for (const o of shown) {
      inner.append(
        h('li', {}, h(
          'div',
          {
            class: `row object${isSel('object', o.id) ? ' selected' : ''}`,
            dataset: { key: `object:${o.id}` },
            title: `${o.label} (object ${o.id})`,
            onclick: () => select({ kind: 'object', id: o.id }, { focus: true }),
          },
          h('span', { class: 'dot', style: `background:${o.color}` }),
          h('span', { class: 'name' }, highlighted(o.label || `object ${o.id}`, terms)),
          o.category ? h('span', { class: 'meta' }, highlighted(o.category, terms)) : null,
        )),
      );
    }
    if (!shown.length) inner.append(h('li', {}, h('div', { class: 'row empty' }, 'no objects')));
    roomsUl.append(h('li', { class: collapsed ? 'collapsed' : '' }, roomRow, inner));
  }
  const buildingCollapsed = state.collapsed.has('building') && !terms.length;
  const tree = h('ul', {}, h(
    'li',
    { class: buildingCollapsed ? 'collapsed' : '' },
    h(
      'div',
      {
        class: `row building${isSel('building', 0) ? ' selected' : ''}`,
        dataset: { key: 'building' },
        onclick: () => select({ kind: 'building', id: 0 }, { focus: true }),
      },
      h('span', { class: 'caret', onclick: (e) => { e.stopPropagation(); toggleCollapsed('building'); } }, buildingCollapsed ? '▸' : '▾'),
      h('span', { class: 'name' }, model.building || 'Building'),
      h('span', { class: 'badge' }, String(objects.length)),
    ),
    roomsUl,
  ));
  if (terms.length && !listed) tree.append(h('li', {}, h('div', { class: 'row empty' }, 'No object matches the filter.')));
  $('tree').replaceChildren(tree);
  $('object-count').textContent = String(listed);
  $('object-total').textContent = terms.length ? ` of ${objects.length}` : '';
  document.body.dataset.objectCount = String(listed);
}

function setQuery(q) {
  state.query = q;
  if ($('search').value !== q) $('search').value = q;
  renderTree();
  view?.applyStyles();
}

// ---------------------------------------------------------------------------------------------------
// Selection and the inspector card.

function select(sel, { focus = false } = {}) {
  if (sel && sel.kind === 'object' && !objectById.has(sel.id)) sel = null;
  state.selected = sel;
  if (sel && sel.kind === 'object') {
    const o = objectById.get(sel.id);
    const key = o.room != null && roomById.has(o.room) ? `room:${o.room}` : 'none';
    state.collapsed.delete(key);
    state.collapsed.delete('building');
  }
  renderTree();
  renderInspector();
  const key = !sel ? null : sel.kind === 'building' ? 'building' : `${sel.kind}:${sel.id}`;
  const row = key && document.querySelector(`#tree [data-key="${key}"]`);
  if (row) row.scrollIntoView({ block: 'nearest' });
  view?.applyStyles();
  if (focus) view?.focusSelection();
}

function section(title, ...content) {
  return [h('h3', {}, title), ...content.flat(Infinity)];
}

function relationRow(r) {
  const preds = r.predicates.map(([p, support, status]) =>
    h('span', { style: 'white-space:nowrap' }, h('b', {}, p), support > 1 ? ` ×${support}` : '', statusTag(status)));
  return h(
    'div',
    { class: 'rel' },
    objectLink(r.source), ' ', preds.flatMap((p, i) => (i ? [', ', p] : [p])), ' ', objectLink(r.target),
    h('div', { class: 'muted' },
      `centres ${fmt(r.distance_m, 2, ' m')} · closest points ${fmt(r.closest_m, 2, ' m')} · `,
      link('details', () => select({ kind: 'relation', id: r.index }, { focus: true }))),
  );
}

function objectCard(o) {
  const rels = relationsByObject.get(o.id) || [];
  const obs = o.observations;
  const conf = o.confidence;
  const out = [
    h('div', { class: 'kind' }, `object ${o.id}`),
    h('h2', {}, o.label || '(no label)'),
    h('dl', {},
      h('dt', {}, 'Category'), h('dd', {}, o.category || '—'),
      h('dt', {}, 'Room'), h('dd', {}, o.room != null && roomById.has(o.room)
        ? link(roomName(o.room), () => select({ kind: 'room', id: o.room }, { focus: true }))
        : 'none'),
      h('dt', {}, 'Confidence'), h('dd', {}, conf == null ? '—' : `${Math.round(conf * 100)} %`,
        conf == null ? null : h('div', { class: 'bar' }, h('div', { style: `width:${Math.round(conf * 100)}%` }))),
      h('dt', {}, 'Centroid'), h('dd', {}, o.centroid ? `(${fmtVec(o.centroid)}) m` : '—'),
      h('dt', {}, 'Box size'), h('dd', {},
        o.size ? `${fmt(o.size[0])} × ${fmt(o.size[1])} × ${fmt(o.size[2])} m` : '—',
        h('div', { class: 'muted' }, o.box_kind === 'gravity'
          ? `gravity-aligned, yaw ${fmt(o.yaw_deg, 1)}°`
          : 'axis-aligned (no gravity box)')),
      h('dt', {}, 'Cloud'), h('dd', {}, plural(o.cloud_points, 'point')),
      h('dt', {}, 'Observed'), h('dd', {}, `${plural(obs.count, 'frame')} in ${plural(obs.chunks, 'chunk')}`),
    ),
  ];
  if (o.votes.length > 1 || (o.votes.length === 1 && o.votes[0][0] !== o.label)) {
    out.push(...section('Label votes', h('div', { class: 'chips' },
      o.votes.map(([l, c]) => h('span', { class: 'chip' }, `${l} · ${c}`)))));
  }
  if (o.descriptions.length) {
    out.push(...section('Descriptions', h('ul', {}, o.descriptions.map((d) => h('li', {}, d)))));
  }
  if (o.sources.length) {
    out.push(...section(`Sources (${o.sources.length})`, h('div', { class: 'chips' },
      o.sources.map(([c, id]) => h('span', { class: 'chip', title: 'chunk, object id in that chunk' }, `chunk ${c} · #${id}`)))));
  }
  if (obs.count) {
    const more = obs.count - obs.frames.length;
    out.push(...section(`Frames (${obs.count})`, h('div', { class: 'chips' },
      obs.frames.map(([c, i, name]) => h('span', { class: 'chip', title: `chunk ${c}, frame index ${i}` }, name || `#${i}`)),
      more > 0 ? h('span', { class: 'chip muted' }, `+${more} more`) : null)));
  }
  out.push(...section(`Relations (${rels.length})`, rels.length ? rels.map(relationRow) : h('div', { class: 'muted' }, 'none')));
  return out;
}

function roomCard(r) {
  const out = [
    h('div', { class: 'kind' }, `room ${r.id}`),
    h('h2', {}, h('span', { class: 'swatch', style: `display:inline-block;margin-right:8px;background:${r.color}` }), r.name),
    h('dl', {},
      h('dt', {}, 'Type'), h('dd', {}, r.room_type || '—'),
      h('dt', {}, 'Instance'), h('dd', {}, r.instance == null ? '—' : String(r.instance)),
      h('dt', {}, 'Objects'), h('dd', {}, String(r.objects.length)),
      h('dt', {}, 'Extent'), h('dd', {},
        r.size ? `${fmt(r.size[0])} × ${fmt(r.size[1])} × ${fmt(r.size[2])} m` : '—',
        r.extent_source === 'objects' ? h('div', { class: 'muted' }, 'from its objects’ boxes') : null),
    ),
  ];
  if (r.adjacent.length) {
    out.push(...section('Adjacent rooms', h('ul', {}, r.adjacent.map(([id, n]) => h('li', {},
      link(roomName(id), () => select({ kind: 'room', id }, { focus: true })), h('span', { class: 'muted' }, ` · ${plural(n, 'traversal')}`))))));
  }
  out.push(...section('Objects', r.objects.length
    ? h('ul', {}, r.objects.map((id) => h('li', {}, objectLink(id))))
    : h('div', { class: 'muted' }, 'none')));
  return out;
}

function relationCard(r) {
  return [
    h('div', { class: 'kind' }, 'relation'),
    h('h2', {}, `${objectName(r.source)} → ${objectName(r.target)}`),
    h('dl', {},
      h('dt', {}, 'Subject'), h('dd', {}, objectLink(r.source), h('span', { class: 'muted' }, ` (object ${r.source})`)),
      h('dt', {}, 'Object'), h('dd', {}, objectLink(r.target), h('span', { class: 'muted' }, ` (object ${r.target})`)),
      h('dt', {}, 'Status'), h('dd', {}, statusTag(r.status)),
      h('dt', {}, 'Centres'), h('dd', {}, fmt(r.distance_m, 3, ' m')),
      h('dt', {}, 'Closest'), h('dd', {}, fmt(r.closest_m, 3, ' m')),
    ),
    ...section('Predicates', h('ul', {}, r.predicates.map(([p, support, status]) =>
      h('li', {}, h('b', {}, p), ` · support ${support} `, statusTag(status))))),
  ];
}

function buildingCard() {
  const s = model.stats;
  return [
    h('div', { class: 'kind' }, 'building'),
    h('h2', {}, model.building || 'Building'),
    h('dl', {},
      h('dt', {}, 'Rooms'), h('dd', {}, String(s.rooms)),
      h('dt', {}, 'Objects'), h('dd', {}, String(s.objects)),
      h('dt', {}, 'Relations'), h('dd', {}, `${s.live_relations}`, s.relations > s.live_relations
        ? h('span', { class: 'muted' }, ` (+${s.relations - s.live_relations} contradicted)`) : null),
      h('dt', {}, 'World up'), h('dd', {}, `(${fmtVec(model.world_up, 2)})`),
      h('dt', {}, 'Cloud'), h('dd', {}, s.cloud_points_shown
        ? `${s.cloud_points_shown.toLocaleString('en')} of ${s.cloud_points_total.toLocaleString('en')} points`
        : s.cloud_points_total ? 'not included' : 'none in the file'),
    ),
  ];
}

function renderInspector() {
  const box = $('inspector');
  const sel = state.selected;
  let content = null;
  if (sel?.kind === 'object') content = objectCard(objectById.get(sel.id));
  else if (sel?.kind === 'room' && roomById.has(sel.id)) content = roomCard(roomById.get(sel.id));
  else if (sel?.kind === 'relation' && model.relations[sel.id]) content = relationCard(model.relations[sel.id]);
  else if (sel?.kind === 'building') content = buildingCard();
  if (!content) {
    box.hidden = true;
    box.replaceChildren();
    return;
  }
  box.replaceChildren(h('button', { class: 'close', title: 'Close (Esc)', onclick: () => select(null) }, '×'), ...content);
  box.hidden = false;
  box.scrollTop = 0;
}

function renderLegend() {
  const item = (status, label) => h('span', {}, h('i', {
    class: status === 'contradicted' ? 'dashed' : '',
    style: `border-top-color:${STATUS_COLORS[status]}`,
  }), label);
  $('legend').replaceChildren(
    h('span', {}, 'Relations:'),
    item('consistent', 'consistent'),
    item('unchecked', 'unchecked'),
    item('indeterminate', 'indeterminate'),
    item('contradicted', 'contradicted'),
    h('span', {}, 'Boxes coloured by room'),
    ...(model.query
      ? [h('span', {}, h('i', { style: `border-top-color:${QUERY_COLOR}` }),
        `query "${model.query.query || ''}": path and target, goal and kept objects bright`)]
      : []), // (replaceChildren would write a null as the text "null")
  );
}

// ---------------------------------------------------------------------------------------------------
// The 3D view.

function markReady() {
  document.body.dataset.ready = '1';
}

// The viewport's message: 'error' (WebGL or the app failed; it stays) or 'empty' (no objects yet, or no
// session yet in live mode; it goes when objects arrive).
let messageKind = null;
function showMessage(title, text, { error = true } = {}) {
  if (!error && messageKind === 'error') return;
  const m = $('message');
  m.replaceChildren(h('b', {}, title), text);
  m.hidden = false;
  messageKind = error ? 'error' : 'empty';
  if (error) document.body.dataset.webgl = '0';
}

function hideEmptyMessage() {
  if (messageKind !== 'empty') return;
  $('message').hidden = true;
  messageKind = null;
}

/** The 'empty' message, shown while the model has no objects. */
function updateEmptyMessage() {
  if (objects.length) return hideEmptyMessage();
  if (!LIVE) showMessage('No objects yet', 'This scene graph has no objects to show.', { error: false });
  else if (live.session) showMessage('No objects yet', 'The session has no objects yet; they appear here as its chunks are mapped.', { error: false });
  else if (live.state === 'waiting') showMessage('Waiting for a session', 'The server has no mapping session yet; this page asks again every 2 s.', { error: false });
  else showMessage('Connecting', `Asking ${live.api}/sessions for the session to show…`, { error: false });
}

function hasWebGL2() {
  try {
    return !!(window.WebGL2RenderingContext && document.createElement('canvas').getContext('webgl2'));
  } catch {
    return false;
  }
}

function bytesFromBase64(s) {
  const bin = atob(s);
  const out = new Uint8Array(bin.length);
  for (let i = 0; i < bin.length; i++) out[i] = bin.charCodeAt(i);
  return out;
}

const FACES = [[0, 1, 2, 3], [4, 5, 6, 7], [0, 1, 5, 4], [1, 2, 6, 5], [2, 3, 7, 6], [3, 0, 4, 7]];
const EDGES = [0, 1, 1, 2, 2, 3, 3, 0, 4, 5, 5, 6, 6, 7, 7, 4, 0, 4, 1, 5, 2, 6, 3, 7];

function buildView(THREE, viewport) {
  const vec = (p) => new THREE.Vector3(p[0], p[1], p[2]);
  const mean = (pts) => pts.reduce((a, p) => a.add(vec(p)), new THREE.Vector3()).multiplyScalar(1 / pts.length);

  const renderer = new THREE.WebGLRenderer({ antialias: true });
  renderer.setPixelRatio(Math.min(window.devicePixelRatio || 1, 2));
  renderer.setClearColor(CLEAR_COLOR, 1);
  const canvas = renderer.domElement;
  canvas.tabIndex = 0;
  viewport.prepend(canvas);

  const scene = new THREE.Scene();
  const camera = new THREE.PerspectiveCamera(50, 1, 0.01, 1000);
  // Everything drawn from the model sits in `content`, rebuilt when the model changes (live mode); the
  // renderer, the camera and the controls stay, so the camera stays where the user put it.
  const content = new THREE.Group();
  scene.add(content);
  const labelLayer = $('labels');

  // The world's up and the horizontal axes h1, h2 (h1, h2 and up form a right-handed frame). The
  // controls read camera.up once, so they are made anew when up changes.
  let up = null;
  let h1 = null;
  let h2 = null;
  let defaultDir = null;
  let controls = null;
  let cameraTouched = false; // the user moved the camera: model updates leave it alone
  function setUp(worldUp) {
    const next = Array.isArray(worldUp) && worldUp.length === 3 && worldUp.every(Number.isFinite)
      ? vec(worldUp).normalize() : new THREE.Vector3(0, 0, 1);
    if (up && up.distanceTo(next) < 1e-9) return false;
    up = next;
    camera.up.copy(up); // before the controls: they read camera.up once
    document.body.dataset.cameraUp = up.toArray().map((v) => +v.toFixed(3)).join(',');
    const ref = Math.abs(up.x) < 0.9 ? new THREE.Vector3(1, 0, 0) : new THREE.Vector3(0, 1, 0);
    h1 = ref.clone().addScaledVector(up, -ref.dot(up)).normalize();
    h2 = new THREE.Vector3().crossVectors(up, h1).normalize();
    defaultDir = h1.clone().multiplyScalar(-0.55).addScaledVector(h2, -0.85).addScaledVector(up, 0.95).normalize();
    const target = controls ? controls.target.clone() : null;
    controls?.dispose();
    controls = new THREE.OrbitControls(camera, canvas);
    controls.screenSpacePanning = true;
    controls.zoomToCursor = true;
    if (target) controls.target.copy(target);
    controls.addEventListener('change', requestRender);
    controls.addEventListener('start', () => { tween = null; cameraTouched = true; hideTooltip(); });
    return true;
  }

  // What is drawn from the model (see buildContent).
  let bounds = new THREE.Box3();
  let sphere = new THREE.Sphere();
  let radius = 1;
  let grid = null;
  let cloud = null;
  let viewRooms = [];
  let viewObjects = new Map();
  let pickables = [];
  let viewRelations = [];
  let queryGroup = null;
  let sizes = new Map();
  const shownLabels = new Set();

  function hexahedron(corners) {
    const g = new THREE.BufferGeometry();
    g.setAttribute('position', new THREE.Float32BufferAttribute(corners.flat(), 3));
    g.setIndex(FACES.flatMap(([a, b, c, d]) => [a, b, c, a, c, d]));
    return g;
  }
  function edges(corners, pairs = EDGES) {
    const g = new THREE.BufferGeometry();
    g.setAttribute('position', new THREE.Float32BufferAttribute(pairs.flatMap((i) => corners[i]), 3));
    return g;
  }
  function dispose(group) {
    group.traverse((o) => {
      o.geometry?.dispose();
      for (const m of [o.material].flat()) m?.dispose();
    });
    group.clear();
  }

  // The scene from the model: bounds and floor, cloud, grid, rooms, objects, the query, relations and
  // their labels. Returns whether the world's up changed.
  function buildContent() {
    dispose(content);
    labelLayer.replaceChildren();
    shownLabels.clear();
    queryGroup = null;
    const upChanged = setUp(model.world_up);

    // Scene bounds and the floor height, along up.
    bounds = new THREE.Box3();
    let floor = Infinity;
    const extend = (p) => {
      if (!p) return;
      const v = vec(p);
      bounds.expandByPoint(v);
      floor = Math.min(floor, v.dot(up));
    };
    for (const o of objects) (o.corners || [o.centroid]).forEach(extend);
    for (const r of model.rooms) (r.corners || []).forEach(extend);

    // The fused cloud.
    cloud = null;
    if (model.cloud) {
      const positions = new Float32Array(bytesFromBase64(model.cloud.positions_f32_b64).buffer);
      const rgb = bytesFromBase64(model.cloud.colors_u8_b64);
      const lut = new Float32Array(256);
      for (let i = 0; i < 256; i++) {
        const c = i / 255;
        lut[i] = c <= 0.04045 ? c / 12.92 : Math.pow((c + 0.055) / 1.055, 2.4);
      }
      const original = new Float32Array(rgb.length);
      for (let i = 0; i < rgb.length; i++) original[i] = lut[rgb[i]];
      const byRoom = new Float32Array(rgb.length);
      const tmp = new THREE.Color();
      for (const [id, start, count] of model.cloud.ranges) {
        tmp.set(objectById.get(id)?.color || model.unassigned_color); // linear working space
        for (let i = start; i < start + count; i++) byRoom.set([tmp.r, tmp.g, tmp.b], 3 * i);
      }
      const geometry = new THREE.BufferGeometry();
      geometry.setAttribute('position', new THREE.BufferAttribute(positions, 3));
      geometry.setAttribute('color', new THREE.BufferAttribute(original.slice(), 3));
      geometry.computeBoundingBox();
      if (!geometry.boundingBox.isEmpty()) {
        bounds.union(geometry.boundingBox);
        const b = geometry.boundingBox;
        for (const x of [b.min.x, b.max.x]) for (const y of [b.min.y, b.max.y]) for (const z of [b.min.z, b.max.z]) {
          floor = Math.min(floor, new THREE.Vector3(x, y, z).dot(up));
        }
      }
      const points = new THREE.Points(geometry, new THREE.PointsMaterial({ size: 2.5, sizeAttenuation: false, vertexColors: true }));
      content.add(points);
      cloud = { points, original, byRoom, shownByRoom: false };
    }
    if (bounds.isEmpty()) {
      bounds.set(new THREE.Vector3(-1, -1, -1), new THREE.Vector3(1, 1, 1));
      floor = -1;
    }
    sphere = bounds.getBoundingSphere(new THREE.Sphere());
    radius = Math.max(sphere.radius, 0.5);

    // Grid on the floor, 1 m cells, lines on whole metres.
    const corners8 = [];
    for (const x of [bounds.min.x, bounds.max.x]) for (const y of [bounds.min.y, bounds.max.y]) for (const z of [bounds.min.z, bounds.max.z]) {
      corners8.push(new THREE.Vector3(x, y, z));
    }
    const spanAlong = (axis) => {
      const d = corners8.map((c) => c.dot(axis));
      return Math.max(...d) - Math.min(...d);
    };
    const half = Math.ceil(Math.max(spanAlong(h1), spanAlong(h2)) * 0.7 + 1);
    const gridSize = Math.min(2 * half, 400);
    grid = new THREE.GridHelper(gridSize, gridSize, 0x3b4250, 0x262b34);
    grid.quaternion.setFromUnitVectors(new THREE.Vector3(0, 1, 0), up);
    grid.position.copy(h1).multiplyScalar(Math.round(sphere.center.dot(h1)))
      .addScaledVector(h2, Math.round(sphere.center.dot(h2)))
      .addScaledVector(up, floor - 0.001);
    grid.material.transparent = true;
    grid.material.opacity = 0.85;
    grid.material.depthWrite = false;
    grid.renderOrder = -2;
    content.add(grid);

    // Rooms: a translucent floor with its outline, and a faint wireframe of the extent.
    viewRooms = [];
    for (const r of model.rooms) {
      if (!r.corners) continue;
      const lift = up.clone().multiplyScalar(0.003);
      const floorCorners = r.corners.slice(0, 4).map((p) => vec(p).add(lift).toArray());
      const floorGeometry = new THREE.BufferGeometry();
      floorGeometry.setAttribute('position', new THREE.Float32BufferAttribute(floorCorners.flat(), 3));
      floorGeometry.setIndex([0, 1, 2, 0, 2, 3]);
      const floorMesh = new THREE.Mesh(floorGeometry, new THREE.MeshBasicMaterial({
        color: r.color, transparent: true, opacity: 0.1, side: THREE.DoubleSide, depthWrite: false,
      }));
      floorMesh.renderOrder = -1;
      const outline = new THREE.LineSegments(edges(floorCorners, [0, 1, 1, 2, 2, 3, 3, 0]),
        new THREE.LineBasicMaterial({ color: r.color, transparent: true, opacity: 0.9 }));
      const walls = new THREE.LineSegments(edges(r.corners, EDGES.slice(16)),
        new THREE.LineBasicMaterial({ color: r.color, transparent: true, opacity: 0.22 }));
      const top = new THREE.LineSegments(edges(r.corners, EDGES.slice(8, 16)),
        new THREE.LineBasicMaterial({ color: r.color, transparent: true, opacity: 0.12 }));
      const group = new THREE.Group();
      group.add(floorMesh, outline, walls, top);
      content.add(group);
      viewRooms.push({ r, group, floorMesh, anchor: mean(floorCorners), box: new THREE.Box3().setFromPoints(r.corners.map(vec)) });
    }

    // Objects: a translucent box, its edges, and the centroid.
    viewObjects = new Map();
    pickables = [];
    for (const o of objects) {
      const vo = { o, match: true };
      if (o.corners) {
        vo.fill = new THREE.Mesh(hexahedron(o.corners), new THREE.MeshBasicMaterial({
          color: o.color, transparent: true, opacity: 0.14, side: THREE.DoubleSide, depthWrite: false,
        }));
        vo.fill.userData.objectId = o.id;
        vo.edges = new THREE.LineSegments(edges(o.corners), new THREE.LineBasicMaterial({ color: o.color, transparent: true, opacity: 0.95 }));
        content.add(vo.fill, vo.edges);
        pickables.push(vo.fill);
        vo.box = new THREE.Box3().setFromPoints(o.corners.map(vec));
        vo.volume = o.size ? Math.max(o.size[0] * o.size[1] * o.size[2], 1e-9) : 1;
        vo.anchor = mean(o.corners.slice(4)).addScaledVector(up, 0.02);
      }
      vo.center = o.centroid ? vec(o.centroid) : vo.box ? vo.box.getCenter(new THREE.Vector3()) : null;
      if (!vo.anchor && vo.center) vo.anchor = vo.center.clone();
      viewObjects.set(o.id, vo);
    }
    const centroidList = objects.filter((o) => o.centroid);
    if (centroidList.length) {
      const g = new THREE.BufferGeometry();
      g.setAttribute('position', new THREE.Float32BufferAttribute(centroidList.flatMap((o) => o.centroid), 3));
      const c = new THREE.Color();
      g.setAttribute('color', new THREE.Float32BufferAttribute(centroidList.flatMap((o) => c.set(o.color).toArray()), 3));
      content.add(new THREE.Points(g, new THREE.PointsMaterial({ size: 6, sizeAttenuation: false, vertexColors: true })));
    }

    buildQuery();

    // Relations: a line between centroids (dashed when contradicted) with an arrowhead toward the object.
    viewRelations = [];
    const yAxis = new THREE.Vector3(0, 1, 0);
    for (const r of model.relations) {
      const a = viewObjects.get(r.source)?.center;
      const b = viewObjects.get(r.target)?.center;
      if (!a || !b || a.distanceTo(b) < 1e-6) continue;
      const color = STATUS_COLORS[r.status] || STATUS_COLORS.unchecked;
      const geometry = new THREE.BufferGeometry().setFromPoints([a, b]);
      const dashed = r.status === 'contradicted';
      const material = dashed
        ? new THREE.LineDashedMaterial({ color, dashSize: radius * 0.012, gapSize: radius * 0.008, transparent: true, opacity: 0.9 })
        : new THREE.LineBasicMaterial({ color, transparent: true, opacity: 0.9 });
      const line = new THREE.Line(geometry, material);
      if (dashed) line.computeLineDistances();
      const length = a.distanceTo(b);
      const coneLength = Math.min(length * 0.2, THREE.MathUtils.clamp(radius * 0.012, 0.03, 0.12));
      const cone = new THREE.Mesh(new THREE.ConeGeometry(coneLength * 0.32, coneLength, 12),
        new THREE.MeshBasicMaterial({ color, transparent: true, opacity: 0.95 }));
      const dir = b.clone().sub(a).normalize();
      cone.quaternion.setFromUnitVectors(yAxis, dir);
      cone.position.copy(a).lerp(b, 0.62);
      const group = new THREE.Group();
      group.add(line, cone);
      content.add(group);
      viewRelations.push({ r, group, line, cone, a, b, mid: a.clone().lerp(b, 0.5) });
    }

    // Labels: HTML overlays, decluttered each frame (selected first, then rooms, then nearest objects).
    const labels = [];
    for (const vo of viewObjects.values()) {
      if (!vo.anchor) continue;
      vo.label = h('div', { class: 'label', style: `border-left-color:${vo.o.color}` }, vo.o.label || `object ${vo.o.id}`);
      labelLayer.append(vo.label);
      labels.push(vo.label);
    }
    for (const vr of viewRooms) {
      vr.label = h('div', { class: 'label room-label', style: `color:${vr.r.color}` }, vr.r.name);
      labelLayer.append(vr.label);
      labels.push(vr.label);
    }
    for (const vr of viewRelations) {
      const live = vr.r.predicates.filter(([, , s]) => s !== 'contradicted').map(([p]) => p);
      vr.label = h('div', { class: 'label predicate' }, (live.length ? live : vr.r.predicates.map(([p]) => p)).join(', '));
      labelLayer.append(vr.label);
      labels.push(vr.label);
    }
    sizes = new Map(labels.map((el) => [el, { w: el.offsetWidth, h: el.offsetHeight }]));
    for (const el of labels) el.style.display = 'none';
    return upChanged;
  }

  // A query result (zing3d view --query, or the live page's query box): the path on the floor and the
  // target; applyStyles draws the goal and the kept objects brighter and dims everything else.
  function buildQuery() {
    if (queryGroup) {
      dispose(queryGroup);
      content.remove(queryGroup);
    }
    queryGroup = new THREE.Group();
    content.add(queryGroup);
    const q = model.query;
    if (!q) return;
    const lift = (p) => vec(p).addScaledVector(up, 0.05);
    if (Array.isArray(q.path) && q.path.length >= 2) {
      const line = new THREE.Line(new THREE.BufferGeometry().setFromPoints(q.path.map(lift)),
        new THREE.LineBasicMaterial({ color: QUERY_COLOR }));
      queryGroup.add(line);
    }
    if (q.target?.position) {
      const marker = new THREE.Mesh(new THREE.SphereGeometry(0.08, 16, 12), new THREE.MeshBasicMaterial({ color: QUERY_COLOR }));
      marker.position.copy(lift(q.target.position));
      queryGroup.add(marker);
    }
  }

  // Camera and controls.
  const fitDistance = (r) => r / Math.sin(THREE.MathUtils.degToRad(camera.fov / 2)) * 1.05;
  function clip() {
    const d = camera.position.distanceTo(controls.target);
    camera.near = Math.max(d / 2000, 0.002);
    camera.far = Math.max(d * 20, radius * 40);
    camera.updateProjectionMatrix();
  }
  function place(target, position) {
    controls.target.copy(target);
    camera.position.copy(position);
    clip();
    controls.update();
  }
  let tween = null;
  function flyTo(box, minRadius = 0.6, margin = 1.8) {
    const s = box.getBoundingSphere(new THREE.Sphere());
    const r = Math.max(s.radius, minRadius);
    const dir = camera.position.clone().sub(controls.target);
    if (dir.lengthSq() < 1e-12) dir.copy(defaultDir);
    dir.normalize();
    tween = {
      start: performance.now(), ms: 450,
      fromTarget: controls.target.clone(), fromPosition: camera.position.clone(),
      toTarget: s.center.clone(), toPosition: s.center.clone().addScaledVector(dir, fitDistance(r) * margin),
    };
    requestRender();
  }
  function reset(instant) {
    if (instant) {
      place(sphere.center, sphere.center.clone().addScaledVector(defaultDir, fitDistance(radius) * 0.8));
      requestRender();
    } else {
      camera.position.copy(controls.target).addScaledVector(defaultDir, 1);
      flyTo(bounds, radius, 0.8);
    }
  }
  /** The user asked for the whole scene: frame it, and follow the model's growth again. */
  function resetByUser() {
    cameraTouched = false;
    reset(false);
  }

  const screenOf = (v) => {
    const p = v.clone().project(camera);
    if (p.z < -1 || p.z > 1) return null;
    return { x: (p.x + 1) / 2 * canvas.clientWidth, y: (1 - p.y) / 2 * canvas.clientHeight };
  };
  function updateLabels() {
    const sel = state.selected;
    const selObject = sel?.kind === 'object' ? sel.id : null;
    const candidates = [];
    const camPos = camera.position;
    for (const vo of viewObjects.values()) {
      if (!vo.label) continue;
      const isSel = vo.o.id === selObject;
      const isHover = state.hovered?.kind === 'object' && state.hovered.id === vo.o.id;
      if (isSel || isHover) candidates.push({ el: vo.label, at: vo.anchor, priority: 0, selected: isSel });
      else if (state.show.labels && vo.match && (state.show.boxes || !vo.fill)) {
        candidates.push({ el: vo.label, at: vo.anchor, priority: 2, d: camPos.distanceToSquared(vo.anchor) });
      }
    }
    if (state.show.labels && state.show.rooms) {
      for (const vr of viewRooms) candidates.push({ el: vr.label, at: vr.anchor, priority: 1 });
    }
    for (const vr of viewRelations) {
      const touches = selObject != null && (vr.r.source === selObject || vr.r.target === selObject);
      const isSel = (sel?.kind === 'relation' && sel.id === vr.r.index) || (state.hovered?.kind === 'relation' && state.hovered.id === vr.r.index);
      if (vr.group.visible && (touches || isSel)) candidates.push({ el: vr.label, at: vr.mid, priority: 0.5, center: true });
    }
    candidates.sort((a, b) => a.priority - b.priority || (a.d ?? 0) - (b.d ?? 0));
    const placed = [];
    const next = new Set();
    const w = canvas.clientWidth;
    const hgt = canvas.clientHeight;
    for (const c of candidates.slice(0, 600)) {
      const p = screenOf(c.at);
      if (!p || p.x < -50 || p.y < -20 || p.x > w + 50 || p.y > hgt + 20) continue;
      const s = sizes.get(c.el);
      const rect = { x: p.x - s.w / 2, y: c.center ? p.y - s.h / 2 : p.y - s.h - 3, w: s.w, h: s.h };
      if (c.priority > 0 && placed.some((q) => rect.x < q.x + q.w + 2 && q.x < rect.x + rect.w + 2 && rect.y < q.y + q.h + 1 && q.y < rect.y + rect.h + 1)) continue;
      placed.push(rect);
      c.el.style.transform = `translate(${Math.round(rect.x)}px, ${Math.round(rect.y)}px)`;
      c.el.classList.toggle('selected', !!c.selected);
      next.add(c.el);
    }
    for (const el of shownLabels) if (!next.has(el)) el.style.display = 'none';
    for (const el of next) el.style.display = '';
    shownLabels.clear();
    for (const el of next) shownLabels.add(el);
  }

  // Rendering on demand.
  let frameRequested = false;
  let firstFrame = true;
  function requestRender() {
    if (frameRequested) return;
    frameRequested = true;
    requestAnimationFrame(frame);
  }
  function frame(now) {
    frameRequested = false;
    if (tween) {
      const k = Math.min(1, (now - tween.start) / tween.ms);
      const e = k < 0.5 ? 2 * k * k : 1 - Math.pow(-2 * k + 2, 2) / 2;
      place(tween.fromTarget.clone().lerp(tween.toTarget, e), tween.fromPosition.clone().lerp(tween.toPosition, e));
      if (k < 1) requestRender();
      else tween = null;
    }
    renderer.render(scene, camera);
    updateLabels();
    if (firstFrame) {
      firstFrame = false;
      markReady();
    }
  }

  function resize() {
    const w = Math.max(viewport.clientWidth, 1);
    const hgt = Math.max(viewport.clientHeight, 1);
    renderer.setSize(w, hgt);
    camera.aspect = w / hgt;
    camera.updateProjectionMatrix();
    requestRender();
  }
  new ResizeObserver(resize).observe(viewport);

  // Styles from the filter, the selection, the hover, the query and the layer toggles.
  function applyStyles() {
    const terms = queryTerms();
    const sel = state.selected;
    const hov = state.hovered;
    const selObject = sel?.kind === 'object' ? sel.id : null;
    const selRelation = sel?.kind === 'relation' ? model.relations[sel.id] : null;
    const q = model.query;
    const goal = q?.goal?.id;
    const keep = q ? new Set([goal, ...(q.kept || []).map((k) => k.id)]) : null;
    for (const vo of viewObjects.values()) {
      vo.match = matches(vo.o, terms);
      if (!vo.fill) continue;
      const id = vo.o.id;
      const isSel = id === selObject || (selRelation && (selRelation.source === id || selRelation.target === id));
      const isHover = hov?.kind === 'object' && hov.id === id;
      vo.fill.visible = vo.edges.visible = state.show.boxes || isSel;
      const rest = !keep ? 0.14 : id === goal ? 0.45 : keep.has(id) ? 0.25 : 0.05;
      vo.fill.material.opacity = !vo.match ? 0.025 : isSel ? 0.42 : isHover ? 0.3 : rest;
      vo.edges.material.opacity = !vo.match ? 0.1 : !keep ? 0.95 : keep.has(id) ? 1.0 : 0.25;
      vo.edges.material.color.set(isSel ? '#ffffff' : vo.o.color);
    }
    for (const vr of viewRelations) {
      const r = vr.r;
      const touches = selObject != null && (r.source === selObject || r.target === selObject);
      const isSel = sel?.kind === 'relation' && sel.id === r.index;
      const isHover = hov?.kind === 'relation' && hov.id === r.index;
      const endsMatch = viewObjects.get(r.source).match || viewObjects.get(r.target).match;
      const allowed = r.status !== 'contradicted' || state.show.contradicted || isSel;
      vr.group.visible = allowed && ((state.show.relations && endsMatch) || touches || isSel);
      const dim = (selObject != null && !touches) || (selRelation && !isSel);
      const opacity = isSel || isHover ? 1 : dim ? 0.2 : 0.9;
      vr.line.material.opacity = opacity;
      vr.cone.material.opacity = opacity;
    }
    for (const vr of viewRooms) {
      vr.group.visible = state.show.rooms;
      vr.floorMesh.material.opacity = sel?.kind === 'room' && sel.id === vr.r.id ? 0.26 : 0.1;
    }
    if (cloud) {
      cloud.points.visible = state.show.cloud;
      if (cloud.shownByRoom !== state.show.cloudByRoom) {
        const attr = cloud.points.geometry.getAttribute('color');
        attr.array.set(state.show.cloudByRoom ? cloud.byRoom : cloud.original);
        attr.needsUpdate = true;
        cloud.shownByRoom = state.show.cloudByRoom;
      }
    }
    grid.visible = state.show.grid;
    canvas.style.cursor = hov ? 'pointer' : '';
    requestRender();
  }

  function focusSelection() {
    const sel = state.selected;
    if (!sel || sel.kind === 'building') return resetByUser();
    cameraTouched = true;
    if (sel.kind === 'object') {
      const vo = viewObjects.get(sel.id);
      if (vo?.box) flyTo(vo.box);
      else if (vo?.center) flyTo(new THREE.Box3().setFromCenterAndSize(vo.center, new THREE.Vector3(1, 1, 1)));
    } else if (sel.kind === 'room') {
      const vr = viewRooms.find((x) => x.r.id === sel.id);
      if (vr) flyTo(vr.box, 1, 1.1);
    } else if (sel.kind === 'relation') {
      const r = model.relations[sel.id];
      const box = new THREE.Box3();
      for (const id of [r.source, r.target]) {
        const vo = viewObjects.get(id);
        if (vo?.box) box.union(vo.box);
        else if (vo?.center) box.expandByPoint(vo.center);
      }
      if (!box.isEmpty()) flyTo(box);
    }
  }

  // Hover and picking: relations in screen space (away from their ends), then boxes by ray; among the
  // boxes a ray crosses, the smallest wins (a cup inside a shelf's box is still pickable).
  const raycaster = new THREE.Raycaster();
  const ndc = new THREE.Vector2();
  function pick(clientX, clientY) {
    const rect = canvas.getBoundingClientRect();
    const x = clientX - rect.left;
    const y = clientY - rect.top;
    let best = null;
    let bestD = 6;
    for (const vr of viewRelations) {
      if (!vr.group.visible) continue;
      const pa = screenOf(vr.a);
      const pb = screenOf(vr.b);
      if (!pa || !pb) continue;
      const dx = pb.x - pa.x;
      const dy = pb.y - pa.y;
      const len2 = dx * dx + dy * dy;
      if (len2 < 1) continue;
      const t = ((x - pa.x) * dx + (y - pa.y) * dy) / len2;
      if (t < 0.12 || t > 0.88) continue;
      const d = Math.hypot(pa.x + t * dx - x, pa.y + t * dy - y);
      if (d < bestD) {
        bestD = d;
        best = { kind: 'relation', id: vr.r.index };
      }
    }
    if (best) return best;
    ndc.set((x / rect.width) * 2 - 1, -(y / rect.height) * 2 + 1);
    raycaster.setFromCamera(ndc, camera);
    const live = pickables.filter((m) => m.visible && viewObjects.get(m.userData.objectId).match);
    let hit = null;
    for (const i of raycaster.intersectObjects(live, false)) {
      const vo = viewObjects.get(i.object.userData.objectId);
      if (!hit || vo.volume < hit.volume) hit = vo;
    }
    return hit ? { kind: 'object', id: hit.o.id } : null;
  }

  const tooltip = $('tooltip');
  function hideTooltip() {
    tooltip.hidden = true;
  }
  function showTooltip(target, clientX, clientY) {
    let content;
    if (target.kind === 'object') {
      const o = objectById.get(target.id);
      if (!o) return hideTooltip();
      content = [
        h('div', { class: 't-title' }, o.label || `object ${o.id}`),
        h('div', { class: 't-sub' }, [o.category, roomName(o.room)].filter(Boolean).join(' · ')),
      ];
    } else {
      const r = model.relations[target.id];
      if (!r) return hideTooltip();
      content = [
        h('div', { class: 't-title' }, `${objectName(r.source)} → ${objectName(r.target)}`),
        ...r.predicates.map(([p, support, status]) => h('div', {}, h('b', {}, p), ` ×${support} `, statusTag(status))),
        h('div', { class: 't-sub' }, `centres ${fmt(r.distance_m, 2, ' m')} · closest ${fmt(r.closest_m, 2, ' m')}`),
      ];
    }
    tooltip.replaceChildren(...content);
    tooltip.hidden = false;
    const vr = viewport.getBoundingClientRect();
    const x = Math.min(clientX - vr.left + 14, vr.width - tooltip.offsetWidth - 8);
    const y = Math.min(clientY - vr.top + 14, vr.height - tooltip.offsetHeight - 8);
    tooltip.style.left = `${Math.max(x, 4)}px`;
    tooltip.style.top = `${Math.max(y, 4)}px`;
  }

  let pointer = null;
  let hoverQueued = null;
  canvas.addEventListener('pointermove', (e) => {
    if (e.buttons) return;
    if (!hoverQueued) requestAnimationFrame(() => {
      const { clientX, clientY } = hoverQueued;
      hoverQueued = null;
      const target = pick(clientX, clientY);
      const same = (a, b) => (a && b ? a.kind === b.kind && a.id === b.id : a === b);
      if (!same(target, state.hovered)) {
        state.hovered = target;
        applyStyles();
      }
      if (target) showTooltip(target, clientX, clientY);
      else hideTooltip();
    });
    hoverQueued = { clientX: e.clientX, clientY: e.clientY };
  });
  canvas.addEventListener('pointerleave', () => {
    hideTooltip();
    if (state.hovered) {
      state.hovered = null;
      applyStyles();
    }
  });
  canvas.addEventListener('pointerdown', (e) => { pointer = { x: e.clientX, y: e.clientY, button: e.button }; });
  canvas.addEventListener('pointerup', (e) => {
    const down = pointer;
    pointer = null;
    if (!down || down.button !== 0 || Math.hypot(e.clientX - down.x, e.clientY - down.y) > 4) return;
    select(pick(e.clientX, e.clientY));
  });
  canvas.addEventListener('dblclick', (e) => {
    const target = pick(e.clientX, e.clientY);
    if (target) select(target, { focus: true });
  });

  /** The model changed (live mode): the scene is rebuilt in place; the camera moves only when the user
   * has not moved it (then it frames the grown scene) or when the world's up changed. */
  function modelChanged({ wasEmpty = false } = {}) {
    tween = null;
    hideTooltip();
    const upChanged = buildContent();
    if (upChanged || (!cameraTouched && wasEmpty)) reset(true);
    else if (!cameraTouched) flyTo(bounds, radius, 0.8);
    else clip();
    applyStyles();
  }
  /** The query changed: its overlay is redrawn. */
  function queryChanged() {
    buildQuery();
    applyStyles();
  }

  buildContent();
  reset(true);
  resize();
  applyStyles();
  /** Where the camera is and looks at (for tests: model updates must not move it once the user has). */
  const cameraState = () => ({
    position: camera.position.toArray(), target: controls.target.toArray(), touched: cameraTouched,
  });
  return { applyStyles, focusSelection, reset: resetByUser, requestRender, modelChanged, queryChanged, cameraState };
}

async function start3d() {
  const viewport = $('viewport');
  if (!hasWebGL2()) {
    showMessage('WebGL is not available',
      'This browser could not create a WebGL 2 context, so the 3D view is off. The list and the details ' +
      'still work. Try another browser, or turn on hardware acceleration.');
    markReady();
    return;
  }
  let THREE;
  try {
    const source = $('zing3d-three');
    const url = URL.createObjectURL(new Blob([source.textContent], { type: 'text/javascript' }));
    source.remove(); // 750 kB of text the DOM no longer needs
    THREE = await import(url);
    URL.revokeObjectURL(url);
  } catch (e) {
    showMessage('Could not load three.js', String(e && e.message ? e.message : e));
    markReady();
    return;
  }
  try {
    view = buildView(THREE, viewport);
    document.body.dataset.webgl = '1';
  } catch (e) {
    showMessage('Could not start the 3D view', String(e && e.message ? e.message : e));
    document.body.dataset.error = String(e && e.stack ? e.stack : e);
    markReady();
  }
}

// ---------------------------------------------------------------------------------------------------
// A new model or query: the panel, the inspector and the scene follow.

/** `body[data-query]` and `body[data-query-goal]`, set once the query is drawn (for tests). */
function markQuery() {
  const q = model.query;
  if (q) {
    document.body.dataset.query = q.query || '';
    document.body.dataset.queryGoal = String(q.goal?.id ?? '');
  } else {
    delete document.body.dataset.query;
    delete document.body.dataset.queryGoal;
  }
}

/** The query result shown changed: legend, highlight and overlay follow. */
function queryChanged() {
  renderLegend();
  view?.queryChanged();
  markQuery();
}

/** Replaces the model (live mode), in place: the selection stays when what it names is still there, and
 * the camera stays where the user put it. */
function setModel(next) {
  const wasEmpty = !objects.length;
  const sel = state.selected;
  const selRelation = sel?.kind === 'relation' ? model.relations[sel.id] : null;
  model = next;
  indexModel();
  if (sel?.kind === 'object' && !objectById.has(sel.id)) state.selected = null;
  else if (sel?.kind === 'room' && !roomById.has(sel.id)) state.selected = null;
  else if (sel?.kind === 'relation') {
    const r = selRelation && model.relations.find((x) => x.source === selRelation.source && x.target === selRelation.target);
    state.selected = r ? { kind: 'relation', id: r.index } : null;
  }
  state.hovered = null;
  if (document.body.dataset.liveTitle !== 'fixed') {
    const title = (model.building || '').trim() || DEFAULT_TITLE;
    $('scene-title').textContent = title;
    document.title = title;
  }
  renderStats();
  renderLegend();
  updateToggles();
  renderTree();
  renderInspector();
  updateEmptyMessage();
  view?.modelChanged({ wasEmpty });
  markQuery();
}

// ---------------------------------------------------------------------------------------------------
// Live mode: one session of the zing3d server (`zing3d serve`), at the API base body[data-live-api].
//
//   GET  {api}/sessions                      -> {"sessions": [{id, state, ...}]}, newest last
//   GET  {api}/sessions/{id}/view-model      -> {"version": V, "model": <view model>}
//   GET  {api}/sessions/{id}/events?since=V  -> Server-Sent Events `change` (id = version) and `progress`
//   POST {api}/sessions/{id}/query           <- {"query": text}  -> the QueryResult of `zing3d query --json`
//
// `?session=ID` picks the session, else the newest one (polled every 2 s until there is one). `#token=T`
// is sent as `Authorization: Bearer T`, and as `access_token=T` on the event stream (an EventSource
// cannot send headers). Errors are `{"error": {"status", "code", "message"}}`.
//
// Hash options besides the static page's: #token=T, and #query=TEXT (asked once the session's model is
// loaded, as if typed into the query box).
//
// Markers for tests: body[data-live-session]; body[data-live-version] and #live-version, the model
// version shown; body[data-live-state] and #live-progress[data-state], the session's state ("waiting"
// before there is a session, "error" while the server cannot be reached); #live-progress's
// data-frames-received, -frames-kept, -chunks-applied, -chunks-failed and -chunks-pending;
// body[data-live-stream] ("connecting", "open", "retrying", "ended"); body[data-query-state] ("pending",
// "ok", "error") and, once the answer is drawn, body[data-query-goal].

const REFRESH_DEBOUNCE_MS = 300;
const SESSION_POLL_MS = 2000;
const RETRY_MIN_MS = 1000;
const RETRY_MAX_MS = 30000;
/** A stream open this long counts as healthy: its next drop retries quickly again. */
const STREAM_HEALTHY_MS = 10000;
/** Session states after which nothing changes any more: no stream is opened for them, and a dropped one
 * is not reopened. */
const TERMINAL_STATES = new Set(['done', 'failed', 'read-only']);

const live = {
  api: (document.body.dataset.liveApi ?? '/api/v1').replace(/\/+$/, ''),
  token: null,
  session: null,
  version: -1, // the model version shown; -1 before the first
  state: null, // the session's state, from its summary
  refreshTimer: null,
  fetching: false,
  fetchAgain: false,
  refreshRetryMs: RETRY_MIN_MS,
  source: null,
  streamTimer: null,
  streamRetryMs: RETRY_MIN_MS,
  query: null, // the query result shown, kept across model updates
  queryAsked: 0, // number of the last query sent: answers to older ones are dropped
  pendingSelect: null, // #select=ID, applied once that object is loaded
};

class ApiError extends Error {
  constructor(status, code, message) {
    super(message);
    this.status = status;
    this.code = code;
  }
}

const sleep = (ms) => new Promise((resolve) => setTimeout(resolve, ms));
const sessionPath = () => `/sessions/${encodeURIComponent(live.session)}`;

function describeError(e) {
  if (!(e instanceof ApiError)) return String(e && e.message ? e.message : e);
  const head = [e.status || null, e.code || null].filter(Boolean).join(' ');
  const hint = e.status === 401 && !live.token ? ' (open the page with #token=YOUR_TOKEN)' : '';
  return `${head ? head + ': ' : ''}${e.message}${hint}`;
}

/** `fetch` of the API, JSON in and out; throws an ApiError with the server's error when there is one. */
async function api(path, { method = 'GET', body } = {}) {
  const headers = { Accept: 'application/json' };
  if (body !== undefined) headers['Content-Type'] = 'application/json';
  if (live.token) headers.Authorization = `Bearer ${live.token}`;
  let res;
  try {
    res = await fetch(`${live.api}${path}`, {
      method, headers, cache: 'no-store', body: body === undefined ? undefined : JSON.stringify(body),
    });
  } catch (e) {
    throw new ApiError(0, 'network', `cannot reach the server (${e && e.message ? e.message : e})`);
  }
  const text = await res.text();
  let json = null;
  try {
    json = text ? JSON.parse(text) : null;
  } catch {
    json = null;
  }
  if (!res.ok) {
    const err = json && typeof json.error === 'object' ? json.error : null;
    throw new ApiError(err?.status ?? res.status, err?.code ?? '',
      err?.message || text.trim().slice(0, 300) || res.statusText || `HTTP ${res.status}`);
  }
  if (json === null || typeof json !== 'object') throw new ApiError(res.status, 'bad_response', 'the server did not answer a JSON object');
  return json;
}

function setLiveState(s) {
  document.body.dataset.liveState = s;
  const badge = $('live-state');
  badge.textContent = s;
  badge.dataset.state = s;
}

function setStream(s) {
  document.body.dataset.liveStream = s;
  const dot = $('live-stream');
  dot.dataset.state = s;
  dot.title = `event stream: ${s}`;
}

function showLiveError(e, what) {
  const box = $('live-error');
  box.textContent = `${what}: ${describeError(e)}`;
  box.hidden = false;
  if (!live.state) setLiveState('error');
}

function clearLiveError() {
  $('live-error').hidden = true;
}

/** The session's summary (`progress` events, the `progress` of `change` events, the session list). */
function showProgress(p) {
  if (!p || typeof p !== 'object') return;
  if (typeof p.state === 'string') live.state = p.state;
  const state = live.state || 'unknown';
  const el = $('live-progress');
  const count = (v) => (Number.isFinite(v) ? String(v) : '—');
  const fields = {
    framesReceived: p.frames_received, framesKept: p.frames_kept, chunksApplied: p.chunks_applied,
    chunksFailed: p.chunks_failed, chunksPending: p.chunks_pending,
  };
  el.dataset.state = state;
  for (const [k, v] of Object.entries(fields)) {
    if (Number.isFinite(v)) el.dataset[k] = String(v);
    else delete el.dataset[k];
  }
  const graph = [
    Number.isFinite(p.objects) ? plural(p.objects, 'object') : null,
    Number.isFinite(p.rooms) ? plural(p.rooms, 'room') : null,
    Number.isFinite(p.relations) ? plural(p.relations, 'relation') : null,
  ].filter(Boolean).join(' · ');
  el.replaceChildren(
    h('div', {}, h('b', { class: `live-state-text ${state}` }, state), graph ? h('span', { class: 'muted' }, ` · ${graph}`) : null),
    h('div', {}, `frames ${count(p.frames_received)} received · ${count(p.frames_kept)} kept`),
    h('div', {}, `chunks ${count(p.chunks_applied)} applied · `,
      h('span', { class: p.chunks_failed > 0 ? 'bad' : '' }, `${count(p.chunks_failed)} failed`),
      ` · ${count(p.chunks_pending)} pending`),
  );
  setLiveState(state);
}

/** The session to show: ?session=ID, else the newest on the server (waiting for one). */
async function pickSession() {
  const named = new URLSearchParams(location.search).get('session');
  if (named) return named;
  let retryMs = SESSION_POLL_MS;
  for (;;) {
    try {
      const body = await api('/sessions');
      const list = Array.isArray(body.sessions) ? body.sessions.filter((s) => s && s.id != null) : [];
      clearLiveError();
      if (list.length) {
        const newest = list[list.length - 1];
        showProgress(newest);
        return String(newest.id);
      }
      live.state = 'waiting';
      setLiveState('waiting');
      updateEmptyMessage();
      const el = $('live-progress');
      el.dataset.state = 'waiting';
      el.replaceChildren(h('div', {}, 'waiting for a session…'),
        h('div', { class: 'muted' }, `the list at ${live.api}/sessions is asked every ${SESSION_POLL_MS / 1000} s`));
      retryMs = SESSION_POLL_MS;
    } catch (e) {
      showLiveError(e, 'cannot list the sessions');
      retryMs = Math.min(retryMs * 2, RETRY_MAX_MS);
    }
    await sleep(retryMs);
  }
}

/** Refetches the view model soon; calls within the debounce time share one fetch. */
function scheduleRefresh(ms = REFRESH_DEBOUNCE_MS) {
  if (live.refreshTimer != null) return;
  live.refreshTimer = setTimeout(() => {
    live.refreshTimer = null;
    refresh();
  }, ms);
}

/** Fetches the view model and shows it when it is newer than the one shown; one fetch at a time. */
async function refresh() {
  if (!live.session) return;
  if (live.fetching) {
    live.fetchAgain = true;
    return;
  }
  live.fetching = true;
  try {
    do {
      live.fetchAgain = false;
      const body = await api(`${sessionPath()}/view-model`);
      const m = body.model;
      if (!Number.isFinite(body.version) || !m || m.format !== 'zing3d-viewer-model' || !Array.isArray(m.objects)) {
        throw new ApiError(0, 'bad_response', 'the answer is not {"version", "model"} with a zing3d-viewer-model');
      }
      if (body.version > live.version) showLiveModel(body.version, m);
    } while (live.fetchAgain);
    live.refreshRetryMs = RETRY_MIN_MS;
    clearLiveError();
  } catch (e) {
    showLiveError(e, 'cannot load the view model');
    const ms = live.refreshRetryMs;
    live.refreshRetryMs = Math.min(ms * 2, RETRY_MAX_MS);
    scheduleRefresh(ms);
  } finally {
    live.fetching = false;
  }
}

function showLiveModel(version, next) {
  live.version = version;
  if (live.query) next.query = live.query;
  setModel(next);
  if (live.query) renderQueryResult(live.query);
  $('live-version').textContent = String(version);
  document.body.dataset.liveVersion = String(version);
  if (live.pendingSelect != null && objectById.has(live.pendingSelect)) {
    select({ kind: 'object', id: live.pendingSelect }, { focus: true });
    live.pendingSelect = null;
  }
}

function eventData(e) {
  try {
    return JSON.parse(e.data);
  } catch {
    return null;
  }
}

/** Follows the session's event stream; reopens it with backoff when it drops. */
function connectStream() {
  clearTimeout(live.streamTimer);
  live.streamTimer = null;
  const params = new URLSearchParams({ since: String(Math.max(live.version, 0)) });
  if (live.token) params.set('access_token', live.token);
  const source = new EventSource(`${live.api}${sessionPath()}/events?${params}`);
  live.source = source;
  setStream('connecting');
  let openedAt = 0;
  const heard = () => {
    live.streamRetryMs = RETRY_MIN_MS;
  };
  source.addEventListener('open', () => {
    openedAt = performance.now();
    setStream('open');
  });
  source.addEventListener('change', (e) => {
    heard();
    const d = eventData(e);
    if (d && d.progress) showProgress(d.progress);
    const v = Number.isFinite(d?.version) ? d.version : Number.parseInt(e.lastEventId, 10);
    if (!(v <= live.version)) scheduleRefresh(); // a newer version, or one that cannot be read
  });
  source.addEventListener('progress', (e) => {
    heard();
    const d = eventData(e);
    if (!d) return;
    showProgress(d);
    if (Number.isFinite(d.version) && d.version > live.version) scheduleRefresh();
  });
  source.addEventListener('error', (e) => {
    if (live.source !== source) return;
    if (e instanceof MessageEvent) { // an `error` event the server sent, not a dropped connection
      const d = eventData(e);
      showLiveError(new ApiError(d?.error?.status ?? 0, d?.error?.code ?? '', d?.error?.message || String(e.data)), 'the event stream says');
      return;
    }
    source.close();
    live.source = null;
    if (openedAt && performance.now() - openedAt > STREAM_HEALTHY_MS) live.streamRetryMs = RETRY_MIN_MS;
    scheduleRefresh(0); // catch up with what the stream may have missed
    if (TERMINAL_STATES.has(live.state)) {
      setStream('ended');
      return;
    }
    setStream('retrying');
    const ms = live.streamRetryMs * (0.8 + 0.4 * Math.random());
    live.streamRetryMs = Math.min(live.streamRetryMs * 2, RETRY_MAX_MS);
    live.streamTimer = setTimeout(connectStream, ms);
  });
}

// The query box.

function setQueryState(s) {
  document.body.dataset.queryState = s;
  $('query-result').dataset.state = s;
}

function renderQueryResult(r) {
  const g = r.goal || {};
  const name = (id, label) => (objectById.has(id) ? objectLink(id) : `${label || 'object'} (#${id}, not in the graph shown)`);
  const t = r.target;
  const kept = Array.isArray(r.kept) ? r.kept : [];
  const warnings = Array.isArray(r.warnings) ? r.warnings : [];
  const why = Array.isArray(g.why) && g.why.length ? `: ${g.why.join(', ')}` : '';
  const box = $('query-result');
  box.replaceChildren(
    h('div', { class: 'q-head' },
      h('i', { style: `border-top-color:${QUERY_COLOR}` }),
      h('span', { class: 'q-text' }, `“${r.query ?? ''}”`),
      h('button', { class: 'q-clear', type: 'button', title: 'Clear the query', onclick: clearQueryByUser }, '×')),
    h('dl', {},
      h('dt', {}, 'Goal'), h('dd', {}, name(g.id, g.label), ` #${g.id}`, g.room ? h('span', { class: 'muted' }, ` in ${g.room}`) : null,
        Number.isFinite(g.score) ? h('div', { class: 'muted' }, `score ${fmt(g.score)}${why}`) : null),
      h('dt', {}, 'Target'), h('dd', {}, t && Array.isArray(t.position)
        ? [`(${fmtVec(t.position)}) m`, h('div', { class: 'muted' }, `${fmt(t.distance_to_goal_m, 2, ' m')} from the goal, facing ${fmt(t.yaw_deg, 0)}°`)]
        : 'none (no map, or no free cell near the goal)'),
      r.path_length_m != null ? [h('dt', {}, 'Path'), h('dd', {}, fmt(r.path_length_m, 2, ' m'),
        Array.isArray(r.rooms_on_path) && r.rooms_on_path.length ? h('div', { class: 'muted' }, `through ${r.rooms_on_path.join(' → ')}`) : null)] : null,
      h('dt', {}, `Kept (${kept.length})`), h('dd', {}, kept.length
        ? h('ul', {}, kept.map((k) => h('li', {}, name(k.id, k.label), k.reason ? h('span', { class: 'muted' }, ` · ${k.reason}`) : null)))
        : 'none'),
    ),
    ...(warnings.length ? [h('ul', { class: 'q-warnings' }, warnings.map((w) => h('li', {}, String(w))))] : []),
    h('div', { class: 'muted' }, [
      `ranker ${r.ranker || '—'}`,
      r.vlm ? `${r.vlm.backend} ${r.vlm.model}${r.vlm.cached ? ' (cached)' : ''}` : null,
      r.prompt_tokens ? `${r.prompt_tokens} prompt tokens` : null,
    ].filter(Boolean).join(' · ')),
  );
  box.hidden = false;
}

function clearQueryByUser() {
  live.queryAsked++;
  live.query = null;
  delete model.query;
  queryChanged();
  $('query-result').hidden = true;
  $('query-result').replaceChildren();
  delete document.body.dataset.queryState;
  delete $('query-result').dataset.state;
}

async function askQuery(text) {
  const asked = ++live.queryAsked;
  const box = $('query-result');
  setQueryState('pending');
  box.replaceChildren(h('div', { class: 'muted' }, `asking “${text}”…`));
  box.hidden = false;
  try {
    if (!live.session) throw new ApiError(0, 'no_session', 'there is no session to ask yet');
    const result = await api(`${sessionPath()}/query`, { method: 'POST', body: { query: text } });
    if (asked !== live.queryAsked) return;
    if (!Number.isFinite(result?.goal?.id)) throw new ApiError(0, 'bad_response', 'the answer has no goal id (is it a zing3d query result?)');
    live.query = result;
    model.query = result;
    renderQueryResult(result);
    queryChanged();
    setQueryState('ok');
  } catch (e) {
    if (asked !== live.queryAsked) return;
    live.query = null;
    delete model.query;
    queryChanged();
    box.replaceChildren(h('div', { class: 'q-error' }, describeError(e)));
    box.hidden = false;
    setQueryState('error');
  }
}

/** `#token=T` from the URL fragment, taken verbatim (a `+` stays a `+`). */
function tokenFromHash() {
  for (const part of location.hash.slice(1).split('&')) {
    const eq = part.indexOf('=');
    if (eq > 0 && part.slice(0, eq) === 'token') {
      try {
        return decodeURIComponent(part.slice(eq + 1)) || null;
      } catch {
        return part.slice(eq + 1) || null;
      }
    }
  }
  return null;
}

async function startLive() {
  live.token = tokenFromHash();
  setLiveState('connecting');
  $('query-form').addEventListener('submit', (e) => {
    e.preventDefault();
    const text = $('query-input').value.trim();
    if (text) askQuery(text);
    else clearQueryByUser();
  });
  live.session = await pickSession();
  document.body.dataset.liveSession = live.session;
  $('live-session').textContent = live.session;
  $('live-session').title = live.session;
  updateEmptyMessage();
  await refresh();
  // A session that is over (done, failed, a read-only graph) changes no more: no stream to follow.
  if (TERMINAL_STATES.has(live.state)) setStream('ended');
  else connectStream();
  const asked = new URLSearchParams(location.hash.slice(1)).get('query');
  if (asked && asked.trim()) {
    $('query-input').value = asked.trim();
    askQuery(asked.trim());
  }
}

// ---------------------------------------------------------------------------------------------------
// Wiring.

const TOGGLES = [
  ['show-labels', 'labels'], ['show-boxes', 'boxes'], ['show-relations', 'relations'],
  ['show-contradicted', 'contradicted'], ['show-rooms', 'rooms'], ['show-cloud', 'cloud'],
  ['cloud-by-room', 'cloudByRoom'], ['show-grid', 'grid'],
];
const DEFAULT_SHOW = { ...state.show };

function bindToggle(id, key) {
  const input = $(id);
  input.checked = state.show[key];
  input.addEventListener('change', () => {
    state.show[key] = input.checked;
    view?.applyStyles();
  });
}

/** A toggle that has nothing to show is off and greyed out; it comes back at its default. */
function setToggleAvailable(id, key, available) {
  const input = $(id);
  if (input.disabled === !available) return;
  input.disabled = !available;
  input.parentElement.classList.toggle('disabled', !available);
  state.show[key] = available ? DEFAULT_SHOW[key] : false;
  input.checked = state.show[key];
}

function updateToggles() {
  setToggleAvailable('show-contradicted', 'contradicted', model.stats.live_relations !== model.stats.relations);
  setToggleAvailable('show-cloud', 'cloud', !!model.cloud);
  setToggleAvailable('cloud-by-room', 'cloudByRoom', !!model.cloud);
}

function main() {
  const params = new URLSearchParams(location.hash.slice(1));
  if (params.get('overlays') === '0') document.body.classList.add('no-overlays');
  renderStats();
  renderLegend();
  for (const [id, key] of TOGGLES) bindToggle(id, key);
  updateToggles();
  const search = $('search');
  search.addEventListener('input', () => setQuery(search.value));
  search.addEventListener('keydown', (e) => {
    if (e.key === 'Escape') {
      setQuery('');
      search.blur();
    } else if (e.key === 'Enter') {
      const first = objects.find((o) => matches(o, queryTerms()));
      if (first) select({ kind: 'object', id: first.id }, { focus: true });
    }
  });
  $('reset-view').addEventListener('click', () => view?.reset());
  window.addEventListener('keydown', (e) => {
    if (e.target instanceof HTMLInputElement || e.ctrlKey || e.metaKey || e.altKey) return;
    if (e.key === '/') {
      e.preventDefault();
      search.focus();
    } else if (e.key === 'Escape') select(null);
    else if (e.key === 'f' || e.key === 'F') view?.focusSelection();
    else if (e.key === 'r' || e.key === 'R') view?.reset();
  });
  state.query = params.get('search') || '';
  search.value = state.query;
  renderTree();
  const selected = Number.parseInt(params.get('select') ?? '', 10);
  if (Number.isFinite(selected)) {
    if (LIVE) live.pendingSelect = selected;
    else select({ kind: 'object', id: selected });
  }
  window.zing3dViewer = {
    get model() { return model; }, get view() { return view; }, select, setQuery, state, live: LIVE ? live : null,
  };
  updateEmptyMessage();
  if (LIVE) {
    startLive().catch((e) => showLiveError(e, 'the live mode failed'));
  }
  return start3d().then(() => {
    markQuery();
    if (!LIVE && Number.isFinite(selected)) view?.focusSelection();
  });
}

main().catch((e) => {
  document.body.dataset.error = String(e && e.stack ? e.stack : e);
  showMessage('The viewer failed', String(e && e.message ? e.message : e));
  markReady();
});
