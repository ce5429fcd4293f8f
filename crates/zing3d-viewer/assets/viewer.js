// zing3d viewer: shows the embedded view model (format "zing3d-viewer-model", version 1) with three.js.
//
// The side panel (hierarchy, search, details) is plain DOM and works without WebGL. The 3D view is built
// after three.js is imported from a blob URL: an ES module cannot be loaded from file:// with src=, so the
// library sits in a type="text/plain" script. State for tests: #object-count holds the number of objects
// listed, body[data-ready] becomes "1" after the first frame (or once the page knows it cannot draw),
// body[data-webgl] is "1" or "0". URL hash options: #search=TEXT, #select=OBJECT_ID, #overlays=0.

const model = JSON.parse(document.getElementById('zing3d-model').textContent);
const $ = (id) => document.getElementById(id);

// A query's path and target: a colour no relation status uses.
const QUERY_COLOR = '#ff5fd2';
const STATUS_COLORS = {
  consistent: '#5cc98a',
  unchecked: '#8fa3bf',
  indeterminate: '#e5b454',
  contradicted: '#e06464',
};
const CLEAR_COLOR = 0x14171d;
const objects = model.objects;
const objectById = new Map(objects.map((o) => [o.id, o]));
const roomById = new Map(model.rooms.map((r) => [r.id, r]));
const relationsByObject = new Map();
model.relations.forEach((r, i) => {
  r.index = i;
  for (const id of [r.source, r.target]) {
    if (!relationsByObject.has(id)) relationsByObject.set(id, []);
    relationsByObject.get(id).push(r);
  }
});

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
    model.query
      ? h('span', {}, h('i', { style: `border-top-color:${QUERY_COLOR}` }),
        `query "${model.query.query || ''}": path and target, goal and kept objects bright`)
      : null,
  );
}

// ---------------------------------------------------------------------------------------------------
// The 3D view.

function markReady() {
  document.body.dataset.ready = '1';
}

function showMessage(title, text, { error = true } = {}) {
  const m = $('message');
  m.replaceChildren(h('b', {}, title), text);
  m.hidden = false;
  if (error) document.body.dataset.webgl = '0';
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
  const up = new THREE.Vector3(...model.world_up).normalize();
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
  camera.up.copy(up); // before the controls: they read camera.up once
  document.body.dataset.cameraUp = up.toArray().map((v) => +v.toFixed(3)).join(',');

  // Scene bounds and the floor height, along up.
  const bounds = new THREE.Box3();
  let floor = Infinity;
  const extend = (p) => {
    if (!p) return;
    const v = vec(p);
    bounds.expandByPoint(v);
    floor = Math.min(floor, v.dot(up));
  };
  for (const o of objects) (o.corners || [o.centroid]).forEach(extend);
  for (const r of model.rooms) (r.corners || []).forEach(extend);

  // Horizontal axes: h1, h2 and up form a right-handed frame.
  const ref = Math.abs(up.x) < 0.9 ? new THREE.Vector3(1, 0, 0) : new THREE.Vector3(0, 1, 0);
  const h1 = ref.clone().addScaledVector(up, -ref.dot(up)).normalize();
  const h2 = new THREE.Vector3().crossVectors(up, h1).normalize();

  // The fused cloud.
  let cloud = null;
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
    scene.add(points);
    cloud = { points, original, byRoom, shownByRoom: false };
  }
  if (bounds.isEmpty()) {
    bounds.set(new THREE.Vector3(-1, -1, -1), new THREE.Vector3(1, 1, 1));
    floor = -1;
  }
  const sphere = bounds.getBoundingSphere(new THREE.Sphere());
  const radius = Math.max(sphere.radius, 0.5);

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
  const grid = new THREE.GridHelper(gridSize, gridSize, 0x3b4250, 0x262b34);
  grid.quaternion.setFromUnitVectors(new THREE.Vector3(0, 1, 0), up);
  grid.position.copy(h1).multiplyScalar(Math.round(sphere.center.dot(h1)))
    .addScaledVector(h2, Math.round(sphere.center.dot(h2)))
    .addScaledVector(up, floor - 0.001);
  grid.material.transparent = true;
  grid.material.opacity = 0.85;
  grid.material.depthWrite = false;
  grid.renderOrder = -2;
  scene.add(grid);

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

  // Rooms: a translucent floor with its outline, and a faint wireframe of the extent.
  const viewRooms = [];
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
    scene.add(group);
    viewRooms.push({ r, group, floorMesh, anchor: mean(floorCorners), box: new THREE.Box3().setFromPoints(r.corners.map(vec)) });
  }

  // Objects: a translucent box, its edges, and the centroid.
  const viewObjects = new Map();
  const pickables = [];
  for (const o of objects) {
    const vo = { o, match: true };
    if (o.corners) {
      vo.fill = new THREE.Mesh(hexahedron(o.corners), new THREE.MeshBasicMaterial({
        color: o.color, transparent: true, opacity: 0.14, side: THREE.DoubleSide, depthWrite: false,
      }));
      vo.fill.userData.objectId = o.id;
      vo.edges = new THREE.LineSegments(edges(o.corners), new THREE.LineBasicMaterial({ color: o.color, transparent: true, opacity: 0.95 }));
      scene.add(vo.fill, vo.edges);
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
    scene.add(new THREE.Points(g, new THREE.PointsMaterial({ size: 6, sizeAttenuation: false, vertexColors: true })));
  }

  // A query result (zing3d view --query): the path on the floor, the target, the goal and the kept
  // objects drawn brighter, everything else dimmed.
  if (model.query) {
    const q = model.query;
    const keep = new Set([q.goal?.id, ...(q.kept || []).map((k) => k.id)]);
    for (const vo of viewObjects.values()) {
      const on = keep.has(vo.o.id);
      if (vo.fill) vo.fill.material.opacity = vo.o.id === q.goal?.id ? 0.45 : on ? 0.25 : 0.05;
      if (vo.edges) vo.edges.material.opacity = on ? 1.0 : 0.25;
    }
    const lift = (p) => vec(p).addScaledVector(up, 0.05);
    if (Array.isArray(q.path) && q.path.length >= 2) {
      const line = new THREE.Line(new THREE.BufferGeometry().setFromPoints(q.path.map(lift)),
        new THREE.LineBasicMaterial({ color: QUERY_COLOR }));
      scene.add(line);
    }
    if (q.target?.position) {
      const marker = new THREE.Mesh(new THREE.SphereGeometry(0.08, 16, 12), new THREE.MeshBasicMaterial({ color: QUERY_COLOR }));
      marker.position.copy(lift(q.target.position));
      scene.add(marker);
    }
    document.body.dataset.query = q.query || '';
    document.body.dataset.queryGoal = String(q.goal?.id ?? '');
  }

  // Relations: a line between centroids (dashed when contradicted) with an arrowhead toward the object.
  const viewRelations = [];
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
    scene.add(group);
    viewRelations.push({ r, group, line, cone, a, b, mid: a.clone().lerp(b, 0.5) });
  }

  // Camera and controls.
  const controls = new THREE.OrbitControls(camera, canvas);
  controls.screenSpacePanning = true;
  controls.zoomToCursor = true;
  const defaultDir = h1.clone().multiplyScalar(-0.55).addScaledVector(h2, -0.85).addScaledVector(up, 0.95).normalize();
  const fitDistance = (r) => r / Math.sin(THREE.MathUtils.degToRad(camera.fov / 2)) * 1.05;
  function place(target, position) {
    controls.target.copy(target);
    camera.position.copy(position);
    const d = position.distanceTo(target);
    camera.near = Math.max(d / 2000, 0.002);
    camera.far = Math.max(d * 20, radius * 40);
    camera.updateProjectionMatrix();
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

  // Labels: HTML overlays, decluttered each frame (selected first, then rooms, then nearest objects).
  const labelLayer = $('labels');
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
  const sizes = new Map(labels.map((el) => [el, { w: el.offsetWidth, h: el.offsetHeight }]));
  for (const el of labels) el.style.display = 'none';

  const screenOf = (v) => {
    const p = v.clone().project(camera);
    if (p.z < -1 || p.z > 1) return null;
    return { x: (p.x + 1) / 2 * canvas.clientWidth, y: (1 - p.y) / 2 * canvas.clientHeight };
  };
  const shownLabels = new Set();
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
  controls.addEventListener('change', requestRender);
  controls.addEventListener('start', () => { tween = null; hideTooltip(); });

  function resize() {
    const w = Math.max(viewport.clientWidth, 1);
    const hgt = Math.max(viewport.clientHeight, 1);
    renderer.setSize(w, hgt);
    camera.aspect = w / hgt;
    camera.updateProjectionMatrix();
    requestRender();
  }
  new ResizeObserver(resize).observe(viewport);

  // Styles from the filter, the selection, the hover and the layer toggles.
  function applyStyles() {
    const terms = queryTerms();
    const sel = state.selected;
    const hov = state.hovered;
    const selObject = sel?.kind === 'object' ? sel.id : null;
    const selRelation = sel?.kind === 'relation' ? model.relations[sel.id] : null;
    for (const vo of viewObjects.values()) {
      vo.match = matches(vo.o, terms);
      if (!vo.fill) continue;
      const id = vo.o.id;
      const isSel = id === selObject || (selRelation && (selRelation.source === id || selRelation.target === id));
      const isHover = hov?.kind === 'object' && hov.id === id;
      vo.fill.visible = vo.edges.visible = state.show.boxes || isSel;
      vo.fill.material.opacity = !vo.match ? 0.025 : isSel ? 0.42 : isHover ? 0.3 : 0.14;
      vo.edges.material.opacity = !vo.match ? 0.1 : 0.95;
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
    if (!sel || sel.kind === 'building') return reset(false);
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
      content = [
        h('div', { class: 't-title' }, o.label || `object ${o.id}`),
        h('div', { class: 't-sub' }, [o.category, roomName(o.room)].filter(Boolean).join(' · ')),
      ];
    } else {
      const r = model.relations[target.id];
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

  reset(true);
  resize();
  applyStyles();
  return { applyStyles, focusSelection, reset, requestRender };
}

async function start3d() {
  const viewport = $('viewport');
  if (!objects.length) {
    showMessage('No objects yet', 'This scene graph has no objects to show.', { error: false });
  }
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
// Wiring.

function bindToggle(id, key, { disabled = false } = {}) {
  const input = $(id);
  if (disabled) {
    input.checked = false;
    input.disabled = true;
    input.parentElement.classList.add('disabled');
    state.show[key] = false;
    return;
  }
  input.checked = state.show[key];
  input.addEventListener('change', () => {
    state.show[key] = input.checked;
    view?.applyStyles();
  });
}

function main() {
  const params = new URLSearchParams(location.hash.slice(1));
  if (params.get('overlays') === '0') document.body.classList.add('no-overlays');
  renderStats();
  renderLegend();
  bindToggle('show-labels', 'labels');
  bindToggle('show-boxes', 'boxes');
  bindToggle('show-relations', 'relations');
  bindToggle('show-contradicted', 'contradicted', { disabled: model.stats.live_relations === model.stats.relations });
  bindToggle('show-rooms', 'rooms');
  bindToggle('show-cloud', 'cloud', { disabled: !model.cloud });
  bindToggle('cloud-by-room', 'cloudByRoom', { disabled: !model.cloud });
  bindToggle('show-grid', 'grid');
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
  $('reset-view').addEventListener('click', () => view?.reset(false));
  window.addEventListener('keydown', (e) => {
    if (e.target instanceof HTMLInputElement || e.ctrlKey || e.metaKey || e.altKey) return;
    if (e.key === '/') {
      e.preventDefault();
      search.focus();
    } else if (e.key === 'Escape') select(null);
    else if (e.key === 'f' || e.key === 'F') view?.focusSelection();
    else if (e.key === 'r' || e.key === 'R') view?.reset(false);
  });
  state.query = params.get('search') || '';
  search.value = state.query;
  renderTree();
  const selected = Number.parseInt(params.get('select') ?? '', 10);
  if (Number.isFinite(selected)) select({ kind: 'object', id: selected });
  window.zing3dViewer = { model, select, setQuery, state };
  return start3d().then(() => {
    if (Number.isFinite(selected)) view?.focusSelection();
  });
}

main().catch((e) => {
  document.body.dataset.error = String(e && e.stack ? e.stack : e);
  showMessage('The viewer failed', String(e && e.message ? e.message : e));
  markReady();
});
