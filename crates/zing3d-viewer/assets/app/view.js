// The 3D view: the renderer, the camera and its controls, rendering on demand, picking and hover, a
// click on the floor (the live page's "from"), the viewport's message, and start3d, which imports three.js and builds the view. buildView returns the
// view's API (the global `view`); its state `sv` is shared with scene.js, which draws the model.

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

// ---------------------------------------------------------------------------------------------------
// The view's state and API.

function buildView(viewport) {
  const renderer = new THREE.WebGLRenderer({ antialias: true });
  renderer.setPixelRatio(Math.min(window.devicePixelRatio || 1, 2));
  renderer.setClearColor(CLEAR_COLOR, 1);
  const canvas = renderer.domElement;
  canvas.tabIndex = 0;
  viewport.prepend(canvas);
  const scene = new THREE.Scene();
  const content = new THREE.Group();
  scene.add(content);
  const sv = {
    viewport, renderer, canvas, scene, content,
    camera: new THREE.PerspectiveCamera(50, 1, 0.01, 1000),
    labelLayer: $('labels'),
    tooltip: $('tooltip'),
    // The world's up and the horizontal axes h1, h2 (h1, h2 and up form a right-handed frame); setUp.
    up: null, h1: null, h2: null, defaultDir: null,
    controls: null, // made anew when up changes: they read camera.up once
    cameraTouched: false, // the user moved the camera: model updates leave it alone
    tween: null, // a camera flight in progress (flyTo)
    // What is drawn from the model (buildContent in scene.js).
    bounds: new THREE.Box3(), sphere: new THREE.Sphere(), radius: 1, grid: null, cloud: null,
    viewRooms: [], viewDoorways: [], viewObjects: new Map(), pickables: [], viewRelations: [], queryGroup: null,
    poseGroup: null,
    floorPick: null, // while armed (pickFloor), what the next click on the canvas gives its floor point to
    labelSizes: new Map(), shownLabels: new Set(),
    // Rendering on demand.
    frameRequested: false, firstFrame: true,
    raycaster: new THREE.Raycaster(), ndc: new THREE.Vector2(),
  };
  new ResizeObserver(() => resize(sv)).observe(viewport);
  bindPointer(sv);

  buildContent(sv);
  resize(sv); // first: the fit below reads the viewport's aspect
  resetCamera(sv, true);
  applyStyles(sv);
  return {
    applyStyles: () => applyStyles(sv),
    focusSelection: () => focusSelection(sv),
    reset: () => resetByUser(sv),
    requestRender: () => requestRender(sv),
    modelChanged: (options) => rebuildScene(sv, options),
    queryChanged: () => redrawQuery(sv),
    poseChanged: () => redrawPose(sv),
    /** The next click on the canvas calls `done(floorPoint, up)` (Vector3s; the point null when no floor
     * is under it) instead of selecting. */
    pickFloor: (done) => {
      sv.floorPick = done;
      applyStyles(sv);
    },
    cancelFloorPick: () => {
      sv.floorPick = null;
      applyStyles(sv);
    },
    /** For tests: the floor point under a point of the window ([x, y, z]), as a click there picks it. */
    floorPointAt: (clientX, clientY) => floorPointAt(sv, clientX, clientY)?.toArray() ?? null,
    /** For tests: where a world point [x, y, z] is in the window, {x, y} in CSS pixels (null: behind). */
    clientPointOf: (p) => {
      const at = screenOf(sv, vec(p));
      const rect = sv.canvas.getBoundingClientRect();
      return at && { x: at.x + rect.left, y: at.y + rect.top };
    },
    /** Where the camera is and looks at (for tests: model updates must not move it once the user has). */
    cameraState: () => ({
      position: sv.camera.position.toArray(), target: sv.controls.target.toArray(), touched: sv.cameraTouched,
    }),
  };
}

/** The model changed (live mode): the scene is rebuilt in place; the camera moves only when the user
 * has not moved it (then it frames the grown scene) or when the world's up changed. */
function rebuildScene(sv, { wasEmpty = false } = {}) {
  sv.tween = null;
  hideTooltip(sv);
  const upChanged = buildContent(sv);
  if (upChanged || (!sv.cameraTouched && wasEmpty)) resetCamera(sv, true);
  else if (!sv.cameraTouched) flyTo(sv, sv.bounds, sv.radius, 1);
  else clip(sv);
  applyStyles(sv);
}

/** The query changed: its overlay is redrawn. */
function redrawQuery(sv) {
  buildQuery(sv);
  applyStyles(sv);
}

/** The pose changed: its marker is redrawn. */
function redrawPose(sv) {
  buildPose(sv);
  requestRender(sv);
}

// ---------------------------------------------------------------------------------------------------
// Camera and controls.

/** Sets the world's up; returns whether it changed (then the controls are made anew). */
function setUp(sv, worldUp) {
  const { camera } = sv;
  const next = Array.isArray(worldUp) && worldUp.length === 3 && worldUp.every(Number.isFinite)
    ? vec(worldUp).normalize() : new THREE.Vector3(0, 0, 1);
  if (sv.up && sv.up.distanceTo(next) < 1e-9) return false;
  const up = next;
  sv.up = up;
  camera.up.copy(up); // before the controls: they read camera.up once
  document.body.dataset.cameraUp = up.toArray().map((v) => +v.toFixed(3)).join(',');
  const ref = Math.abs(up.x) < 0.9 ? new THREE.Vector3(1, 0, 0) : new THREE.Vector3(0, 1, 0);
  sv.h1 = ref.clone().addScaledVector(up, -ref.dot(up)).normalize();
  sv.h2 = new THREE.Vector3().crossVectors(up, sv.h1).normalize();
  sv.defaultDir = sv.h1.clone().multiplyScalar(-0.55).addScaledVector(sv.h2, -0.85).addScaledVector(up, 0.95).normalize();
  const target = sv.controls ? sv.controls.target.clone() : null;
  sv.controls?.dispose();
  const controls = new THREE.OrbitControls(camera, sv.canvas);
  sv.controls = controls;
  controls.screenSpacePanning = true;
  controls.zoomToCursor = true;
  if (target) controls.target.copy(target);
  controls.addEventListener('change', () => requestRender(sv));
  controls.addEventListener('start', () => { sv.tween = null; sv.cameraTouched = true; hideTooltip(sv); });
  return true;
}

/** How far from its centre the camera sees all of a sphere of radius r, with 5 % to spare: the narrower of
 * the vertical and the horizontal field of view decides (a tall, narrow viewport sees less across). */
function fitDistance(sv, r) {
  const vertical = THREE.MathUtils.degToRad(sv.camera.fov / 2);
  const horizontal = Math.atan(Math.tan(vertical) * sv.camera.aspect);
  return r / Math.sin(Math.min(vertical, horizontal)) * 1.05;
}

/** How many of the corners of the scene's bounds (every object and room) the camera sees, as "k/8":
 * body[data-framed], for tests. */
function markFramed(sv) {
  const { bounds, camera } = sv;
  camera.updateMatrixWorld();
  let inside = 0;
  for (const x of [bounds.min.x, bounds.max.x]) for (const y of [bounds.min.y, bounds.max.y]) for (const z of [bounds.min.z, bounds.max.z]) {
    const p = new THREE.Vector3(x, y, z).project(camera);
    if (Math.abs(p.x) <= 1 && Math.abs(p.y) <= 1 && p.z >= -1 && p.z <= 1) inside++;
  }
  document.body.dataset.framed = `${inside}/8`;
}

function clip(sv) {
  const { camera } = sv;
  const d = camera.position.distanceTo(sv.controls.target);
  camera.near = Math.max(d / 2000, 0.002);
  camera.far = Math.max(d * 20, sv.radius * 40);
  camera.updateProjectionMatrix();
}

function place(sv, target, position) {
  sv.controls.target.copy(target);
  sv.camera.position.copy(position);
  clip(sv);
  sv.controls.update();
}

function flyTo(sv, box, minRadius = 0.6, margin = 1.8) {
  const { camera, controls } = sv;
  const s = box.getBoundingSphere(new THREE.Sphere());
  const r = Math.max(s.radius, minRadius);
  const dir = camera.position.clone().sub(controls.target);
  if (dir.lengthSq() < 1e-12) dir.copy(sv.defaultDir);
  dir.normalize();
  sv.tween = {
    start: performance.now(), ms: 450,
    fromTarget: controls.target.clone(), fromPosition: camera.position.clone(),
    toTarget: s.center.clone(), toPosition: s.center.clone().addScaledVector(dir, fitDistance(sv, r) * margin),
  };
  requestRender(sv);
}

/** Frames the whole scene (the bounds of every object and room, and the cloud) from the default
 * direction. */
function resetCamera(sv, instant) {
  const { sphere } = sv;
  if (instant) {
    place(sv, sphere.center, sphere.center.clone().addScaledVector(sv.defaultDir, fitDistance(sv, sv.radius)));
    requestRender(sv);
  } else {
    sv.camera.position.copy(sv.controls.target).addScaledVector(sv.defaultDir, 1);
    flyTo(sv, sv.bounds, sv.radius, 1);
  }
}

/** The user asked for the whole scene: frame it, and follow the model's growth again. */
function resetByUser(sv) {
  sv.cameraTouched = false;
  resetCamera(sv, false);
}

function focusSelection(sv) {
  const sel = state.selected;
  if (!sel || sel.kind === 'building') return resetByUser(sv);
  sv.cameraTouched = true;
  if (sel.kind === 'object') {
    const vo = sv.viewObjects.get(sel.id);
    if (vo?.box) flyTo(sv, vo.box);
    else if (vo?.center) flyTo(sv, new THREE.Box3().setFromCenterAndSize(vo.center, new THREE.Vector3(1, 1, 1)));
  } else if (sel.kind === 'room') {
    const vr = sv.viewRooms.find((x) => x.r.id === sel.id);
    if (vr) flyTo(sv, vr.box, 1, 1.1);
  } else if (sel.kind === 'doorway') {
    const vd = sv.viewDoorways.find((x) => x.index === sel.id);
    if (vd) flyTo(sv, new THREE.Box3().setFromPoints([vd.a, vd.b, vd.anchor]), 1.5, 1.6);
  } else if (sel.kind === 'relation') {
    const r = model.relations[sel.id];
    const box = new THREE.Box3();
    for (const id of [r.source, r.target]) {
      const vo = sv.viewObjects.get(id);
      if (vo?.box) box.union(vo.box);
      else if (vo?.center) box.expandByPoint(vo.center);
    }
    if (!box.isEmpty()) flyTo(sv, box);
  }
}

/** Where a world point is on the canvas, in CSS pixels; null when it is outside the depth range. */
function screenOf(sv, v) {
  const p = v.clone().project(sv.camera);
  if (p.z < -1 || p.z > 1) return null;
  return { x: (p.x + 1) / 2 * sv.canvas.clientWidth, y: (1 - p.y) / 2 * sv.canvas.clientHeight };
}

// ---------------------------------------------------------------------------------------------------
// Rendering on demand.

function requestRender(sv) {
  if (sv.frameRequested) return;
  sv.frameRequested = true;
  requestAnimationFrame((now) => frame(sv, now));
}

function frame(sv, now) {
  sv.frameRequested = false;
  const { tween } = sv;
  if (tween) {
    const k = Math.min(1, (now - tween.start) / tween.ms);
    const e = k < 0.5 ? 2 * k * k : 1 - Math.pow(-2 * k + 2, 2) / 2;
    place(sv, tween.fromTarget.clone().lerp(tween.toTarget, e), tween.fromPosition.clone().lerp(tween.toPosition, e));
    if (k < 1) requestRender(sv);
    else sv.tween = null;
  }
  sv.renderer.render(sv.scene, sv.camera);
  markFramed(sv);
  updateLabels(sv);
  if (sv.firstFrame) {
    sv.firstFrame = false;
    markReady();
  }
}

function resize(sv) {
  const w = Math.max(sv.viewport.clientWidth, 1);
  const hgt = Math.max(sv.viewport.clientHeight, 1);
  sv.renderer.setSize(w, hgt);
  sv.camera.aspect = w / hgt;
  sv.camera.updateProjectionMatrix();
  // Untouched, the camera keeps framing the whole scene in the new shape.
  if (sv.controls && !sv.cameraTouched && !sv.tween) resetCamera(sv, true);
  requestRender(sv);
}

// ---------------------------------------------------------------------------------------------------
// Hover and picking: relations (away from their ends) and doorway bars in screen space, then boxes by
// ray; among the boxes a ray crosses, the smallest wins (a cup inside a shelf's box is still pickable).

/** Distance in CSS pixels from (x, y) to the screen segment of world points a-b, between the shares
 * `from` and `to` of its length; null when it is off screen or too short. */
function screenDistance(sv, a, b, x, y, from = 0, to = 1) {
  const pa = screenOf(sv, a);
  const pb = screenOf(sv, b);
  if (!pa || !pb) return null;
  const dx = pb.x - pa.x;
  const dy = pb.y - pa.y;
  const len2 = dx * dx + dy * dy;
  if (len2 < 1) return null;
  const t = ((x - pa.x) * dx + (y - pa.y) * dy) / len2;
  if (t < from || t > to) return null;
  return Math.hypot(pa.x + t * dx - x, pa.y + t * dy - y);
}

function pick(sv, clientX, clientY) {
  const rect = sv.canvas.getBoundingClientRect();
  const x = clientX - rect.left;
  const y = clientY - rect.top;
  let best = null;
  let bestD = 6;
  for (const vr of sv.viewRelations) {
    if (!vr.group.visible) continue;
    const d = screenDistance(sv, vr.a, vr.b, x, y, 0.12, 0.88);
    if (d != null && d < bestD) {
      bestD = d;
      best = { kind: 'relation', id: vr.r.index };
    }
  }
  for (const vd of sv.viewDoorways) {
    if (!vd.group.visible) continue;
    const d = screenDistance(sv, vd.a, vd.b, x, y);
    if (d != null && d < bestD) {
      bestD = d;
      best = { kind: 'doorway', id: vd.index };
    }
  }
  if (best) return best;
  sv.ndc.set((x / rect.width) * 2 - 1, -(y / rect.height) * 2 + 1);
  sv.raycaster.setFromCamera(sv.ndc, sv.camera);
  const shown = sv.pickables.filter((m) => m.visible && sv.viewObjects.get(m.userData.objectId).match);
  let hit = null;
  for (const i of sv.raycaster.intersectObjects(shown, false)) {
    const vo = sv.viewObjects.get(i.object.userData.objectId);
    if (!hit || vo.volume < hit.volume) hit = vo;
  }
  return hit ? { kind: 'object', id: hit.o.id } : null;
}

// The floor under a click. The rooms' floors (their regions, else their extents' footprints, at their
// heights; scene.js) of the storey shown are where a ray can land: the first the ray crosses wins. A ray
// that crosses none lands on the plane of the lowest of them (of any room's floor when the storey shown
// has none; height 0 when the model has no rooms).

/** How far along a ray (origin, unit dir) it meets the height `height` along up; null when it runs
 * level or away from it. */
function rayToHeight(up, origin, dir, height) {
  const rate = dir.dot(up);
  if (Math.abs(rate) < 1e-9) return null;
  const t = (height - origin.dot(up)) / rate;
  return t > 0 ? t : null;
}

/** Whether the 2D point q lies in polygon p (even-odd rule, either orientation). */
function insidePolygon(p, q) {
  let inside = false;
  for (let i = 0, j = p.length - 1; i < p.length; j = i++) {
    const [a, b] = [p[i], p[j]];
    if ((a[1] > q[1]) !== (b[1] > q[1]) && q[0] < a[0] + (q[1] - a[1]) / (b[1] - a[1]) * (b[0] - a[0])) inside = !inside;
  }
  return inside;
}

/** Where a ray first meets the floor: {t, point, room} (room null on the fallback plane), or null.
 * `everyStorey`: the floors of every room, not only those of the storey shown. */
function floorAlong(sv, origin, dir, { everyStorey = false } = {}) {
  const { up, h1, h2 } = sv;
  const shown = sv.viewRooms.filter((vr) => everyStorey || roomOnFloor(vr.r.id));
  let best = null;
  for (const vr of shown) {
    const t = rayToHeight(up, origin, dir, vr.height);
    if (t == null || (best && t >= best.t)) continue;
    const point = origin.clone().addScaledVector(dir, t);
    if (insidePolygon(vr.footprint, [point.dot(h1), point.dot(h2)])) best = { t, point, room: vr.r.id };
  }
  if (best) return best;
  const heights = (shown.length ? shown : sv.viewRooms).map((vr) => vr.height);
  const t = rayToHeight(up, origin, dir, heights.length ? Math.min(...heights) : 0);
  return t == null ? null : { t, point: origin.clone().addScaledVector(dir, t), room: null };
}

/** The floor point under a point of the window (a Vector3), or null. */
function floorPointAt(sv, clientX, clientY) {
  const rect = sv.canvas.getBoundingClientRect();
  sv.ndc.set(((clientX - rect.left) / rect.width) * 2 - 1, -((clientY - rect.top) / rect.height) * 2 + 1);
  sv.raycaster.setFromCamera(sv.ndc, sv.camera);
  const { origin, direction } = sv.raycaster.ray;
  return floorAlong(sv, origin, direction)?.point ?? null;
}

function hideTooltip(sv) {
  sv.tooltip.hidden = true;
}

function showTooltip(sv, target, clientX, clientY) {
  const { tooltip } = sv;
  let content;
  if (target.kind === 'object') {
    const o = objectById.get(target.id);
    if (!o) return hideTooltip(sv);
    content = [
      h('div', { class: 't-title' }, o.label || `object ${o.id}`),
      h('div', { class: 't-sub' }, [o.category, roomName(o.room)].filter(Boolean).join(' · ')),
    ];
  } else if (target.kind === 'doorway') {
    const d = model.doorways?.[target.id];
    if (!d) return hideTooltip(sv);
    content = [
      h('div', { class: 't-title' }, d.label),
      h('div', { class: 't-sub' }, `at (${fmtVec(d.position)}) m`),
    ];
  } else {
    const r = model.relations[target.id];
    if (!r) return hideTooltip(sv);
    content = [
      h('div', { class: 't-title' }, `${objectName(r.source)} → ${objectName(r.target)}`),
      ...r.predicates.map(([p, support, status]) => h('div', {}, h('b', {}, p), ` ×${support} `, statusTag(status))),
      h('div', { class: 't-sub' }, `centres ${fmt(r.distance_m, 2, ' m')} · closest ${fmt(r.closest_m, 2, ' m')}`),
    ];
  }
  tooltip.replaceChildren(...content);
  tooltip.hidden = false;
  const vr = sv.viewport.getBoundingClientRect();
  const x = Math.min(clientX - vr.left + 14, vr.width - tooltip.offsetWidth - 8);
  const y = Math.min(clientY - vr.top + 14, vr.height - tooltip.offsetHeight - 8);
  tooltip.style.left = `${Math.max(x, 4)}px`;
  tooltip.style.top = `${Math.max(y, 4)}px`;
}

/** Hover (once a frame), click to select (or, while a floor pick is armed, to pick the floor),
 * double-click to select and focus. */
function bindPointer(sv) {
  const { canvas } = sv;
  let pointer = null;
  let hoverQueued = null;
  canvas.addEventListener('pointermove', (e) => {
    if (e.buttons || sv.floorPick) return;
    if (!hoverQueued) requestAnimationFrame(() => {
      const { clientX, clientY } = hoverQueued;
      hoverQueued = null;
      const target = pick(sv, clientX, clientY);
      const same = (a, b) => (a && b ? a.kind === b.kind && a.id === b.id : a === b);
      if (!same(target, state.hovered)) {
        state.hovered = target;
        applyStyles(sv);
      }
      if (target) showTooltip(sv, target, clientX, clientY);
      else hideTooltip(sv);
    });
    hoverQueued = { clientX: e.clientX, clientY: e.clientY };
  });
  canvas.addEventListener('pointerleave', () => {
    hideTooltip(sv);
    if (state.hovered) {
      state.hovered = null;
      applyStyles(sv);
    }
  });
  canvas.addEventListener('pointerdown', (e) => { pointer = { x: e.clientX, y: e.clientY, button: e.button }; });
  canvas.addEventListener('pointerup', (e) => {
    const down = pointer;
    pointer = null;
    if (!down || down.button !== 0 || Math.hypot(e.clientX - down.x, e.clientY - down.y) > 4) return;
    if (sv.floorPick) {
      const done = sv.floorPick;
      sv.floorPick = null;
      applyStyles(sv);
      done(floorPointAt(sv, e.clientX, e.clientY), sv.up.clone());
      return;
    }
    select(pick(sv, e.clientX, e.clientY));
  });
  canvas.addEventListener('dblclick', (e) => {
    const target = pick(sv, e.clientX, e.clientY);
    if (target) select(target, { focus: true });
  });
}

// ---------------------------------------------------------------------------------------------------
// Start: WebGL 2, then three.js from its text, then the view.

async function start3d() {
  const viewport = $('viewport');
  if (!hasWebGL2()) {
    showMessage('WebGL is not available',
      'This browser could not create a WebGL 2 context, so the 3D view is off. The list and the details ' +
      'still work. Try another browser, or turn on hardware acceleration.');
    markReady();
    return;
  }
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
    view = buildView(viewport);
    document.body.dataset.webgl = '1';
  } catch (e) {
    showMessage('Could not start the 3D view', String(e && e.message ? e.message : e));
    document.body.dataset.error = String(e && e.stack ? e.stack : e);
    markReady();
  }
}
