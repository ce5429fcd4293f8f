// A new model or query, which the panel, the inspector and the scene follow; and the page's wiring:
// keys, the search box, the URL hash options, and the start of the panel, the live mode and the 3D view.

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
  const selDoorway = sel?.kind === 'doorway' ? model.doorways?.[sel.id] : null;
  model = next;
  indexModel();
  if (sel?.kind === 'object' && !objectById.has(sel.id)) state.selected = null;
  else if (sel?.kind === 'room' && !roomById.has(sel.id)) state.selected = null;
  else if (sel?.kind === 'doorway') {
    const d = selDoorway && (model.doorways || []).findIndex((x) => x.rooms[0] === selDoorway.rooms[0] && x.rooms[1] === selDoorway.rooms[1]);
    state.selected = d >= 0 ? { kind: 'doorway', id: d } : null;
  } else if (sel?.kind === 'relation') {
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
  renderFloors();
  renderTree();
  renderInspector();
  updateEmptyMessage();
  view?.modelChanged({ wasEmpty });
  markQuery();
}

// ---------------------------------------------------------------------------------------------------
// Wiring.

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
  renderFloors();
  $('floor-select').addEventListener('change', (e) => setFloor(e.target.value === '' ? null : Number(e.target.value)));
  if (params.has('floor')) {
    const floor = Number.parseInt(params.get('floor'), 10);
    // Live, the graph arrives later: the floor is shown once it has that floor.
    if (LIVE && Number.isInteger(floor) && !floorsOf().includes(floor)) live.pendingFloor = floor;
    else setFloor(floor);
  }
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
