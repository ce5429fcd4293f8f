// Live mode: one session of the zing3d server (`zing3d serve`), at the API base body[data-live-api].
//
//   GET  {api}/sessions                      -> {"sessions": [{id, state, ...}]}, newest last
//   GET  {api}/sessions/{id}/view-model      -> {"version": V, "model": <view model>}
//   GET  {api}/sessions/{id}/events?since=V  -> Server-Sent Events `change` (id = version) and `progress`
//   POST {api}/sessions/{id}/query           <- {"query": text, "pose": [x, y, z] when one is set}
//                                            -> the QueryResult of `zing3d query --json`
//
// `?session=ID` picks the session, else the newest one (polled every 2 s until there is one). `#token=T`
// is sent as `Authorization: Bearer T`, and as `access_token=T` on the event stream (an EventSource
// cannot send headers). Errors are `{"error": {"status", "code", "message"}}`.
//
// Hash options besides the static page's: #token=T, #query=TEXT (asked once the session's model is
// loaded, as if typed into the query box), and #pose=X,Y,Z (the robot's position the queries start
// from, world frame, metres, as if picked; before #query= is asked; #pose=camera: the camera position,
// once a summary has one).
//
// "From": the pose a query starts from (state.pose; its path starts there). "Pick on floor", then a
// click in the 3D view, sets it on the floor under the click (view.js: the floor of the room under it on
// the storey shown, else the lowest floor), PICKED_POSE_ABOVE_FLOOR_M above it; × clears it. It stays
// for every query until cleared, so asking again from a new pose is picking it and pressing Query.
// "Camera" sets it to the robot's camera position: the session summary's `camera_in_world` ([x, y, z],
// the newest frame's world_from_camera translation; absent before a frame), kept as is (a camera 1-2 m
// above its floor is on that storey for the query); disabled while no summary has one. The pose is
// taken when pressed and does not follow the camera.
//
// Markers for tests: body[data-live-session]; body[data-live-version] and #live-version, the model
// version shown; body[data-live-state] and #live-progress[data-state], the session's state ("waiting"
// before there is a session, "error" while the server cannot be reached); #live-progress's
// data-frames-received, -frames-kept, -chunks-applied, -chunks-failed and -chunks-pending, and
// data-camera ("x,y,z", the summary's camera_in_world; absent without one);
// body[data-live-stream] ("connecting", "open", "retrying", "ended"); body[data-query-state] ("pending",
// "ok", "error") and, once the answer is drawn, body[data-query-goal]; body[data-query-pose], the pose set
// ("x,y,z", as sent), body[data-pose-picking] ("1" while a pick is armed) and body[data-pose-marker]
// (scene.js).

const REFRESH_DEBOUNCE_MS = 300;
const SESSION_POLL_MS = 2000;
const RETRY_MIN_MS = 1000;
const RETRY_MAX_MS = 30000;
/** A stream open this long counts as healthy: its next drop retries quickly again. */
const STREAM_HEALTHY_MS = 10000;
/** Session states after which nothing changes any more: no stream is opened for them, and a dropped one
 * is not reopened. */
const TERMINAL_STATES = new Set(['done', 'failed', 'read-only']);
/** A pose picked on the floor is this far above it, metres: the query places a pose on the highest
 * storey at least 0.2 m below it (zing3d_query::POSE_ABOVE_FLOOR_M), so one on the floor itself would
 * count as on the storey beneath. */
const PICKED_POSE_ABOVE_FLOOR_M = 0.3;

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
  queryPose: null, // the pose that query was asked from
  queryAsked: 0, // number of the last query sent: answers to older ones are dropped
  pendingSelect: null, // #select=ID, applied once that object is loaded
  pendingFloor: null, // #floor=N, applied once the graph has that floor
  camera: null, // the robot's camera position [x, y, z] from the last summary, null before one has it
  poseFromCamera: false, // #pose=camera, set once the camera position is known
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
  const c = p.camera_in_world;
  setCamera(Array.isArray(c) && c.length === 3 && c.every(Number.isFinite) ? c : null);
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
  if (named) {
    // Its summary first: a session that is over is shown without a stream to follow.
    try {
      showProgress(await api(`/sessions/${encodeURIComponent(named)}`));
      clearLiveError();
    } catch (e) {
      // The view model's refresh shows what is wrong with it.
    }
    return named;
  }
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
  if (live.pendingFloor != null && floorsOf().includes(live.pendingFloor)) {
    setFloor(live.pendingFloor);
    live.pendingFloor = null;
  }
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
      h('dt', {}, 'Goal'), h('dd', {}, g.kind === 'room' ? `room ${g.label || ''}` : name(g.id, g.label), ` #${g.id}`, g.room && g.kind !== 'room' ? h('span', { class: 'muted' }, ` in ${g.room}`) : null,
        Number.isFinite(g.score) ? h('div', { class: 'muted' }, `score ${fmt(g.score)}${why}`) : null),
      h('dt', {}, 'From'), h('dd', {}, live.queryPose ? `(${fmtVec(live.queryPose)}) m` : 'no pose (no path)'),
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
    const pose = state.pose;
    const body = pose ? { query: text, pose } : { query: text };
    const result = await api(`${sessionPath()}/query`, { method: 'POST', body });
    if (asked !== live.queryAsked) return;
    if (!Number.isFinite(result?.goal?.id)) throw new ApiError(0, 'bad_response', 'the answer has no goal id (is it a zing3d query result?)');
    live.query = result;
    live.queryPose = pose;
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

// The pose queries start from ("from").

/** Sets the pose ([x, y, z], world frame, metres; null clears it), its text and its marker; `source`
 * ("camera") is named in the text. */
function setPose(pose, source = '') {
  live.poseFromCamera = false; // a pose set or cleared replaces a pending #pose=camera
  state.pose = pose;
  const text = $('query-pose');
  text.className = pose ? 'set' : '';
  text.textContent = pose ? `from ${source ? source + ' ' : ''}(${fmtVec(pose)})` : 'from: no pose (no path)';
  text.title = pose ? 'the robot\'s position, world frame, metres: queries start here' : '';
  $('pose-clear').hidden = !pose;
  if (pose) document.body.dataset.queryPose = pose.join(',');
  else delete document.body.dataset.queryPose;
  renderLegend();
  view?.poseChanged();
}

/** The robot's camera position (null: none known): the "Camera" button, and a pending #pose=camera. */
function setCamera(c) {
  live.camera = c;
  const el = $('live-progress');
  if (c) el.dataset.camera = c.join(',');
  else delete el.dataset.camera;
  const button = $('pose-camera');
  button.disabled = !c;
  button.title = c
    ? `Queries start from the robot's camera, (${fmtVec(c)}): the newest frame's position`
    : 'No camera position yet: the session has no frame with a pose';
  if (c && live.poseFromCamera) poseFromCamera();
}

/** "Camera": the pose is the robot's camera position, as it is now. */
function poseFromCamera() {
  if (!live.camera) return showPoseProblem('no camera position yet (no frame with a pose)');
  if (document.body.dataset.posePicking) {
    view?.cancelFloorPick();
    setPosePicking(false);
  }
  setPose([...live.camera], 'camera');
}

/** Says what is wrong with a pick or #pose=; the pose set (if any) stays. */
function showPoseProblem(message) {
  const text = $('query-pose');
  text.className = 'bad';
  text.textContent = state.pose ? `${message} · still from (${fmtVec(state.pose)})` : message;
}

function setPosePicking(on) {
  $('pose-pick').setAttribute('aria-pressed', String(on));
  $('pose-pick').textContent = on ? 'Click the floor…' : 'Pick on floor';
  if (on) document.body.dataset.posePicking = '1';
  else delete document.body.dataset.posePicking;
}

/** "Pick on floor": the next click in the 3D view sets the pose above the floor under it; pressed
 * again (or Esc), it is called off. */
function togglePosePick() {
  if (!view) return showPoseProblem('picking needs the 3D view (WebGL)');
  if (document.body.dataset.posePicking) {
    view.cancelFloorPick();
    return setPosePicking(false);
  }
  setPosePicking(true);
  view.pickFloor((floor, up) => {
    setPosePicking(false);
    if (!floor) return showPoseProblem('no floor under that click: pick again');
    const pose = floor.clone().addScaledVector(up, PICKED_POSE_ABOVE_FLOOR_M).toArray();
    setPose(pose.map((v) => Math.round(v * 1000) / 1000));
  });
}

/** `#pose=X,Y,Z`: three finite numbers, else null. */
function poseFromText(text) {
  const parts = text.split(',').map((v) => v.trim());
  const pose = parts.map(Number);
  return parts.length === 3 && parts.every(Boolean) && pose.every(Number.isFinite) ? pose : null;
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
  $('pose-pick').addEventListener('click', togglePosePick);
  $('pose-camera').addEventListener('click', poseFromCamera);
  $('pose-clear').addEventListener('click', () => setPose(null));
  window.addEventListener('keydown', (e) => {
    if (e.key === 'Escape' && document.body.dataset.posePicking) {
      view?.cancelFloorPick();
      setPosePicking(false);
    }
  });
  const hash = new URLSearchParams(location.hash.slice(1));
  setCamera(null);
  if (hash.get('pose') === 'camera') {
    live.poseFromCamera = true;
    $('query-pose').textContent = 'from the camera, once its position is known';
  } else if (hash.has('pose')) {
    const pose = poseFromText(hash.get('pose'));
    if (pose) setPose(pose);
    else showPoseProblem(`#pose=${hash.get('pose')} is not X,Y,Z (three numbers, metres)`);
  }
  live.session = await pickSession();
  document.body.dataset.liveSession = live.session;
  $('live-session').textContent = live.session;
  $('live-session').title = live.session;
  updateEmptyMessage();
  await refresh();
  // A session that is over (done, failed, a read-only graph) changes no more: no stream to follow.
  if (TERMINAL_STATES.has(live.state)) setStream('ended');
  else connectStream();
  const asked = hash.get('query');
  if (asked && asked.trim()) {
    $('query-input').value = asked.trim();
    askQuery(asked.trim());
  }
}
