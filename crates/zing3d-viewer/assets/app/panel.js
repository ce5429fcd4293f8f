// The side panel: stats, hierarchy and search, the selection and its inspector card, the legend, and the
// layer toggles. Plain DOM: it works without WebGL; the 3D view (`view`) follows when there is one.

function renderStats() {
  $('room-count').textContent = String(model.rooms.length);
  const rel = $('relation-count');
  rel.textContent = String(model.stats.live_relations);
  const hidden = model.stats.relations - model.stats.live_relations;
  if (hidden) rel.parentElement.title = `${hidden} more with only contradicted predicates`;
  else rel.parentElement.removeAttribute('title');
}

function groups() {
  const out = model.rooms.filter((r) => roomOnFloor(r.id)).map((r) => ({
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
            class: `row object${isSel('object', o.id) ? ' selected' : ''}${o.removed != null ? ' removed' : ''}`,
            dataset: { key: `object:${o.id}` },
            title: `${o.label} (object ${o.id}${o.removed != null ? ', removed' : ''})`,
            onclick: () => select({ kind: 'object', id: o.id }, { focus: true }),
          },
          h('span', { class: 'dot', style: `background:${o.color}` }),
          h('span', { class: 'name' }, highlighted(o.label || `object ${o.id}`, terms)),
          o.removed != null ? h('span', { class: 'meta' }, 'removed')
            : o.category ? h('span', { class: 'meta' }, highlighted(o.category, terms)) : null,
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
      h('dt', {}, 'State'), h('dd', {}, o.removed
        ? `removed: seen through in visit ${o.removed[0]}, frame ${o.removed[1]}`
        : o.added ? `added: new in visit ${o.added[0]} where the floor was free` : 'present',
        o.moved_to != null
          ? h('div', {}, 'moved to ', link(`object ${o.moved_to}`, () => select({ kind: 'object', id: o.moved_to }, { focus: true })))
          : null,
        o.moved_from != null
          ? h('div', {}, 'moved here from ', link(`object ${o.moved_from}`, () => select({ kind: 'object', id: o.moved_from }, { focus: true })))
          : null),
      h('dt', {}, 'Seen'), h('dd', {}, o.first_seen && o.last_seen
        ? `visit ${o.first_seen[0]} frame ${o.first_seen[1]} to visit ${o.last_seen[0]} frame ${o.last_seen[1]}`
        : '—'),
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
      Number.isInteger(r.floor) ? [h('dt', {}, 'Floor'), h('dd', {}, String(r.floor))] : null,
      h('dt', {}, 'Floor area'), h('dd', {}, r.region
        ? [fmt(r.region.area_m2, 1, ' m²'), h('div', { class: 'muted' }, `region of the floor plan, ${plural(r.region.polygon.length, 'corner')}`)]
        : '—'),
      h('dt', {}, 'Extent'), h('dd', {},
        r.size ? `${fmt(r.size[0])} × ${fmt(r.size[1])} × ${fmt(r.size[2])} m` : '—',
        r.extent_source === 'objects' ? h('div', { class: 'muted' }, 'from its objects’ boxes') : null),
    ),
  ];
  if (r.adjacent.length) {
    const doorTo = (id) => (model.doorways || []).findIndex((d) => d.rooms.includes(r.id) && d.rooms.includes(id));
    out.push(...section('Adjacent rooms', h('ul', {}, r.adjacent.map(([id, n]) => {
      const door = doorTo(id);
      return h('li', {},
        link(roomName(id), () => select({ kind: 'room', id }, { focus: true })),
        h('span', { class: 'muted' }, ` · ${plural(n, 'traversal')}`),
        door >= 0 ? [h('span', { class: 'muted' }, ' · '),
          link(`doorway ${fmt(model.doorways[door].width_m, 2, ' m')}`, () => select({ kind: 'doorway', id: door }, { focus: true }))] : null);
    }))));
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

function doorwayCard(d) {
  const [a, b] = d.rooms;
  return [
    h('div', { class: 'kind' }, 'doorway'),
    h('h2', {}, `${roomName(a)} – ${roomName(b)}`),
    h('dl', {},
      h('dt', {}, 'Width'), h('dd', {}, fmt(d.width_m, 2, ' m')),
      h('dt', {}, 'Position'), h('dd', {}, `(${fmtVec(d.position)}) m`),
      h('dt', {}, 'Rooms'), h('dd', {},
        link(roomName(a), () => select({ kind: 'room', id: a }, { focus: true })), ', ',
        link(roomName(b), () => select({ kind: 'room', id: b }, { focus: true }))),
    ),
  ];
}

function buildingCard() {
  const s = model.stats;
  return [
    h('div', { class: 'kind' }, 'building'),
    h('h2', {}, model.building || 'Building'),
    h('dl', {},
      h('dt', {}, 'Rooms'), h('dd', {}, String(s.rooms)),
      h('dt', {}, 'Doorways'), h('dd', {}, String(s.doorways ?? 0)),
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
  else if (sel?.kind === 'doorway' && model.doorways?.[sel.id]) content = doorwayCard(model.doorways[sel.id]);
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
    ...(model.rooms.some((r) => r.region) ? [h('span', {}, h('i', { class: 'area' }), 'room floor areas')] : []),
    ...(model.doorways?.length ? [h('span', {}, h('i', { class: 'door', style: `border-top-color:${DOORWAY_COLOR}` }), 'doorways')] : []),
    ...(model.query
      ? [h('span', {}, h('i', { style: `border-top-color:${QUERY_COLOR}` }),
        `query "${model.query.query || ''}": path and target, goal and kept objects bright`)]
      : []), // (replaceChildren would write a null as the text "null")
    ...(state.pose ? [h('span', {}, h('i', { style: `border-top-color:${POSE_COLOR}` }), 'the pose queries start from')] : []),
    ...(model.objects.some((o) => o.removed != null) ? [h('span', {}, 'removed objects ghosted (history)')] : []),
    ...(model.objects.some((o) => o.moved_to != null)
      ? [h('span', {}, h('i', { class: 'dashed', style: `border-top-color:${MOVE_COLOR}` }), 'moved: old place to new')]
      : []),
  );
}

// ---------------------------------------------------------------------------------------------------
// The floor selector: shown when the rooms are on two floors or more (see floorsOf).

function renderFloors() {
  const floors = floorsOf();
  const row = $('floor-row');
  const select = $('floor-select');
  if (state.floor != null && !floors.includes(state.floor)) state.floor = null;
  row.hidden = floors.length < 2;
  document.body.dataset.floors = String(floors.length); // for tests
  if (row.hidden) {
    state.floor = null;
    select.replaceChildren();
    return;
  }
  select.replaceChildren(
    h('option', { value: '' }, 'All floors'),
    ...floors.map((f) => h('option', { value: String(f) }, `Floor ${f}`)),
  );
  select.value = state.floor == null ? '' : String(state.floor);
}

function setFloor(floor) {
  state.floor = Number.isInteger(floor) && floorsOf().includes(floor) ? floor : null;
  $('floor-select').value = state.floor == null ? '' : String(state.floor);
  document.body.dataset.floor = state.floor == null ? '' : String(state.floor);
  renderTree();
  view?.applyStyles();
}

// ---------------------------------------------------------------------------------------------------
// Layer toggles.

const TOGGLES = [
  ['show-labels', 'labels'], ['show-boxes', 'boxes'], ['show-relations', 'relations'],
  ['show-contradicted', 'contradicted'], ['show-rooms', 'rooms'], ['show-cloud', 'cloud'],
  ['cloud-by-room', 'cloudByRoom'], ['show-grid', 'grid'], ['show-history', 'history'],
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
  setToggleAvailable('show-history', 'history', model.objects.some((o) => o.removed != null));
}
