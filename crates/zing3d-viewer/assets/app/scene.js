// What three.js draws from the model: bounds and floor, the fused cloud, the grid, rooms (regions of
// floor, else extents), doorways, objects, the query and the pose it starts from, relations and their
// labels (buildContent), and how
// the filter, the floor shown, the selection, the hover, the query and the layer toggles style them
// (applyStyles, updateLabels).
//
// The functions take the 3D view's state `sv` (made by buildView in view.js). Everything drawn from the
// model sits in `sv.content`, rebuilt when the model changes (live mode); the renderer, the camera and the
// controls stay, so the camera stays where the user put it.

/** three.js, once start3d has imported it. */
let THREE = null;

const FACES = [[0, 1, 2, 3], [4, 5, 6, 7], [0, 1, 5, 4], [1, 2, 6, 5], [2, 3, 7, 6], [3, 0, 4, 7]];
const EDGES = [0, 1, 1, 2, 2, 3, 3, 0, 4, 5, 5, 6, 6, 7, 7, 4, 0, 4, 1, 5, 2, 6, 3, 7];

const vec = (p) => new THREE.Vector3(p[0], p[1], p[2]);
const mean = (pts) => pts.reduce((a, p) => a.add(vec(p)), new THREE.Vector3()).multiplyScalar(1 / pts.length);

function bytesFromBase64(s) {
  const bin = atob(s);
  const out = new Uint8Array(bin.length);
  for (let i = 0; i < bin.length; i++) out[i] = bin.charCodeAt(i);
  return out;
}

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

/** The scene from the model. Returns whether the world's up changed. */
function buildContent(sv) {
  dispose(sv.content);
  sv.labelLayer.replaceChildren();
  sv.shownLabels.clear();
  sv.queryGroup = null;
  sv.poseGroup = null;
  const upChanged = setUp(sv, model.world_up);
  const extent = modelExtent(sv.up);
  sv.cloud = buildCloud(sv, extent);
  if (extent.bounds.isEmpty()) {
    extent.bounds.set(new THREE.Vector3(-1, -1, -1), new THREE.Vector3(1, 1, 1));
    extent.floor = -1;
  }
  sv.bounds = extent.bounds;
  sv.sphere = sv.bounds.getBoundingSphere(new THREE.Sphere());
  sv.radius = Math.max(sv.sphere.radius, 0.5);
  sv.grid = buildGrid(sv, extent.floor);
  sv.viewRooms = buildRooms(sv);
  sv.viewDoorways = buildDoorways(sv);
  sv.viewStairs = buildStairs(sv);
  buildObjects(sv);
  buildQuery(sv);
  buildPose(sv);
  sv.viewRelations = buildRelations(sv);
  sv.viewMoves = buildMoves(sv);
  buildLabels(sv);
  return upChanged;
}

/** Bounds of the objects and rooms, and the floor height along `up`. */
function modelExtent(up) {
  const bounds = new THREE.Box3();
  let floor = Infinity;
  const extend = (p) => {
    if (!p) return;
    const v = vec(p);
    bounds.expandByPoint(v);
    floor = Math.min(floor, v.dot(up));
  };
  for (const o of objects) (o.corners || [o.centroid]).forEach(extend);
  for (const r of model.rooms) [...(r.corners || []), ...(r.region?.polygon || [])].forEach(extend);
  return { bounds, floor };
}

/** The fused cloud (null when the model has none); it widens `extent`. */
function buildCloud(sv, extent) {
  if (!model.cloud) return null;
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
    extent.bounds.union(geometry.boundingBox);
    const b = geometry.boundingBox;
    for (const x of [b.min.x, b.max.x]) for (const y of [b.min.y, b.max.y]) for (const z of [b.min.z, b.max.z]) {
      extent.floor = Math.min(extent.floor, new THREE.Vector3(x, y, z).dot(sv.up));
    }
  }
  const points = new THREE.Points(geometry, new THREE.PointsMaterial({ size: 2.5, sizeAttenuation: false, vertexColors: true }));
  sv.content.add(points);
  document.body.dataset.cloudPoints = String(positions.length / 3);
  return { points, positions, original, byRoom, shown: 'all|false' };
}

/** The cloud's points of the objects on the floor shown (every point when all floors are; points of
 * objects in no room on every floor), coloured as chosen; sets body[data-cloud-points] for tests. */
function showCloud(cloud) {
  const colors = state.show.cloudByRoom ? cloud.byRoom : cloud.original;
  const geometry = cloud.points.geometry;
  let positions = cloud.positions;
  let shownColors = colors;
  if (state.floor != null) {
    const kept = model.cloud.ranges.filter(([id]) => roomOnFloor(objectById.get(id)?.room ?? null));
    const n = kept.reduce((sum, [, , count]) => sum + count, 0);
    positions = new Float32Array(3 * n);
    shownColors = new Float32Array(3 * n);
    let at = 0;
    for (const [, start, count] of kept) {
      positions.set(cloud.positions.subarray(3 * start, 3 * (start + count)), 3 * at);
      shownColors.set(colors.subarray(3 * start, 3 * (start + count)), 3 * at);
      at += count;
    }
  }
  geometry.setAttribute('position', new THREE.BufferAttribute(positions, 3));
  geometry.setAttribute('color', new THREE.BufferAttribute(shownColors.slice(), 3));
  geometry.computeBoundingSphere();
  document.body.dataset.cloudPoints = String(positions.length / 3);
}

/** Grid on the floor, 1 m cells, lines on whole metres. */
function buildGrid(sv, floor) {
  const { bounds, sphere, up, h1, h2 } = sv;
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
  sv.content.add(grid);
  return grid;
}

// Rooms. A room with a region of floor (from the map's floor plan) is that region: a translucent area in
// the room's colour just above the floor, and its outline. A room without one keeps its extent: a
// translucent floor rectangle with its outline and a faint wireframe of the box. Each view room keeps
// its floor's `height` along up and its `footprint` in the horizontal plane (h1, h2): where a click on
// the floor lands (floorAlong in view.js).

/** How far above the floor room floors and outlines are drawn, metres (the grid lies just below it). */
const ROOM_FLOOR_LIFT_M = 0.004;
/** Floor opacity of a region, and of an extent's footprint (fainter: it is only a box). */
const REGION_OPACITY = 0.2;
const EXTENT_OPACITY = 0.1;

function buildRooms(sv) {
  const viewRooms = [];
  for (const r of model.rooms) {
    const vr = r.region?.polygon?.length >= 3 ? regionRoom(sv, r) : r.corners ? extentRoom(sv, r) : null;
    if (!vr) continue;
    sv.content.add(vr.group);
    viewRooms.push(vr);
  }
  // For tests: what each room is drawn as, and the triangles of each region ("id:triangles").
  const regions = viewRooms.filter((vr) => vr.region);
  document.body.dataset.roomRegions = regions.map((vr) => `${vr.r.id}:${vr.triangles}`).join(' ');
  document.body.dataset.roomExtents = String(viewRooms.length - regions.length);
  return viewRooms;
}

function floorMaterial(color, opacity) {
  return new THREE.MeshBasicMaterial({ color, transparent: true, opacity, side: THREE.DoubleSide, depthWrite: false });
}

/** A region: its outline triangulated (three.js ShapeGeometry: ear clipping, any simple polygon) in the
 * horizontal plane of (h1, h2), then placed at the floor's height along up. */
function regionRoom(sv, r) {
  const { up, h1, h2 } = sv;
  const points = r.region.polygon.map(vec);
  const height = points.reduce((a, p) => a + p.dot(up), 0) / points.length;
  const shape = new THREE.Shape(points.map((p) => new THREE.Vector2(p.dot(h1), p.dot(h2))));
  const floorGeometry = new THREE.ShapeGeometry(shape);
  // (h1, h2, up) is right-handed, so the plane's counter-clockwise is the world's seen from above.
  floorGeometry.applyMatrix4(new THREE.Matrix4().makeBasis(h1, h2, up)
    .setPosition(up.clone().multiplyScalar(height + ROOM_FLOOR_LIFT_M)));
  const floorMesh = new THREE.Mesh(floorGeometry, floorMaterial(r.color, REGION_OPACITY));
  floorMesh.renderOrder = -1;
  const lifted = points.map((p) => p.clone().addScaledVector(up, ROOM_FLOOR_LIFT_M * 2));
  const outline = new THREE.LineLoop(new THREE.BufferGeometry().setFromPoints(lifted),
    new THREE.LineBasicMaterial({ color: r.color, transparent: true, opacity: 0.95 }));
  const group = new THREE.Group();
  group.add(floorMesh, outline);
  const box = new THREE.Box3().setFromPoints(points);
  if (r.corners) box.union(new THREE.Box3().setFromPoints(r.corners.map(vec)));
  const anchor = vec(r.region.centroid || mean(r.region.polygon)).addScaledVector(up, ROOM_FLOOR_LIFT_M);
  const triangles = floorGeometry.index ? floorGeometry.index.count / 3 : floorGeometry.getAttribute('position').count / 3;
  const footprint = points.map((p) => [p.dot(h1), p.dot(h2)]);
  return { r, group, floorMesh, anchor, box, region: true, triangles, opacity: REGION_OPACITY, height, footprint };
}

/** An extent: its footprint, outline and wireframe. */
function extentRoom(sv, r) {
  const lift = sv.up.clone().multiplyScalar(ROOM_FLOOR_LIFT_M);
  const floorCorners = r.corners.slice(0, 4).map((p) => vec(p).add(lift).toArray());
  const floorGeometry = new THREE.BufferGeometry();
  floorGeometry.setAttribute('position', new THREE.Float32BufferAttribute(floorCorners.flat(), 3));
  floorGeometry.setIndex([0, 1, 2, 0, 2, 3]);
  const floorMesh = new THREE.Mesh(floorGeometry, floorMaterial(r.color, EXTENT_OPACITY));
  floorMesh.renderOrder = -1;
  const outline = new THREE.LineSegments(edges(floorCorners, [0, 1, 1, 2, 2, 3, 3, 0]),
    new THREE.LineBasicMaterial({ color: r.color, transparent: true, opacity: 0.9 }));
  const walls = new THREE.LineSegments(edges(r.corners, EDGES.slice(16)),
    new THREE.LineBasicMaterial({ color: r.color, transparent: true, opacity: 0.22 }));
  const top = new THREE.LineSegments(edges(r.corners, EDGES.slice(8, 16)),
    new THREE.LineBasicMaterial({ color: r.color, transparent: true, opacity: 0.12 }));
  const group = new THREE.Group();
  group.add(floorMesh, outline, walls, top);
  const bottom = r.corners.slice(0, 4).map(vec);
  return {
    r, group, floorMesh, anchor: mean(floorCorners), box: new THREE.Box3().setFromPoints(r.corners.map(vec)),
    region: false, opacity: EXTENT_OPACITY,
    height: Math.min(...bottom.map((p) => p.dot(sv.up))), footprint: bottom.map((p) => [p.dot(sv.h1), p.dot(sv.h2)]),
  };
}

// Doorways: a bar across the opening, its width long, lying on the floor, with a short post at each end
// (the door's jambs), and a label ("doorway 0.8 m: kitchen #1 - hallway #1").

const DOORWAY_COLOR = '#f2ede2';
const DOORWAY_BAR_M = [0.07, 0.03]; // depth along the passage, height
const DOORWAY_POST_M = [0.05, 0.45]; // side, height

function buildDoorways(sv) {
  const { up } = sv;
  const viewDoorways = [];
  (model.doorways || []).forEach((d, index) => {
    if (!d.ends) return;
    const a = vec(d.ends[0]);
    const b = vec(d.ends[1]);
    const across = b.clone().sub(a);
    const length = across.length();
    if (!(length > 1e-6)) return;
    across.normalize();
    const along = new THREE.Vector3().crossVectors(up, across); // (across, along, up) is right-handed
    const rotation = new THREE.Matrix4().makeBasis(across, along, up);
    const material = new THREE.MeshBasicMaterial({ color: DOORWAY_COLOR, transparent: true, opacity: 0.95 });
    const part = (size, at) => {
      const mesh = new THREE.Mesh(new THREE.BoxGeometry(...size), material);
      mesh.quaternion.setFromRotationMatrix(rotation);
      mesh.position.copy(at);
      return mesh;
    };
    const mid = a.clone().lerp(b, 0.5);
    const group = new THREE.Group();
    group.add(part([length, DOORWAY_BAR_M[0], DOORWAY_BAR_M[1]], mid.clone().addScaledVector(up, DOORWAY_BAR_M[1] / 2 + 0.006)));
    for (const end of [a, b]) {
      const [side, height] = DOORWAY_POST_M;
      group.add(part([side, side, height], end.clone().addScaledVector(up, height / 2)));
    }
    sv.content.add(group);
    viewDoorways.push({
      d, index, group, a: a.clone().addScaledVector(up, 0.02), b: b.clone().addScaledVector(up, 0.02),
      anchor: mid.clone().addScaledVector(up, DOORWAY_POST_M[1]),
    });
  });
  document.body.dataset.doorways = String(viewDoorways.length); // for tests
  return viewDoorways;
}

// Stairs: a ramp line from the foot on the lower floor to the head on the upper one, with a label
// ("stairs: floor 0 - floor 1"); shown with either storey.

const STAIR_COLOR = '#ffd27a';

function buildStairs(sv) {
  const { up } = sv;
  const viewStairs = (model.stairs || []).map((s, index) => {
    const a = vec(s.bottom).addScaledVector(up, 0.05);
    const b = vec(s.top).addScaledVector(up, 0.05);
    const group = new THREE.Group();
    const material = new THREE.LineBasicMaterial({ color: STAIR_COLOR, transparent: true, opacity: 0.95 });
    group.add(new THREE.Line(new THREE.BufferGeometry().setFromPoints([a, b]), material));
    for (const end of [a, b]) {
      const post = new THREE.Mesh(new THREE.BoxGeometry(0.08, 0.08, 0.08), new THREE.MeshBasicMaterial({ color: STAIR_COLOR }));
      post.position.copy(end);
      group.add(post);
    }
    sv.content.add(group);
    return { s, index, group, anchor: a.clone().lerp(b, 0.5).addScaledVector(up, 0.3) };
  });
  document.body.dataset.stairs = String(viewStairs.length); // for tests
  return viewStairs;
}

/** Objects: a translucent box (what picking hits), its edges, and the centroid. */
function buildObjects(sv) {
  sv.viewObjects = new Map();
  sv.pickables = [];
  for (const o of objects) {
    const vo = { o, match: true };
    if (o.corners) {
      vo.fill = new THREE.Mesh(hexahedron(o.corners), new THREE.MeshBasicMaterial({
        color: o.color, transparent: true, opacity: 0.14, side: THREE.DoubleSide, depthWrite: false,
      }));
      vo.fill.userData.objectId = o.id;
      vo.edges = new THREE.LineSegments(edges(o.corners), new THREE.LineBasicMaterial({ color: o.color, transparent: true, opacity: 0.95 }));
      sv.content.add(vo.fill, vo.edges);
      sv.pickables.push(vo.fill);
      vo.box = new THREE.Box3().setFromPoints(o.corners.map(vec));
      vo.volume = o.size ? Math.max(o.size[0] * o.size[1] * o.size[2], 1e-9) : 1;
      vo.anchor = mean(o.corners.slice(4)).addScaledVector(sv.up, 0.02);
    }
    vo.center = o.centroid ? vec(o.centroid) : vo.box ? vo.box.getCenter(new THREE.Vector3()) : null;
    if (!vo.anchor && vo.center) vo.anchor = vo.center.clone();
    sv.viewObjects.set(o.id, vo);
  }
  document.body.dataset.removedObjects = String(objects.filter((o) => o.removed != null).length); // for tests
  const centroidList = objects.filter((o) => o.centroid);
  if (centroidList.length) {
    const g = new THREE.BufferGeometry();
    g.setAttribute('position', new THREE.Float32BufferAttribute(centroidList.flatMap((o) => o.centroid), 3));
    const c = new THREE.Color();
    g.setAttribute('color', new THREE.Float32BufferAttribute(centroidList.flatMap((o) => c.set(o.color).toArray()), 3));
    sv.content.add(new THREE.Points(g, new THREE.PointsMaterial({ size: 6, sizeAttenuation: false, vertexColors: true })));
  }
}

// A new, empty group kept in sv[key] under sv.content; the one it replaces is disposed.
function freshGroup(sv, key) {
  if (sv[key]) {
    dispose(sv[key]);
    sv.content.remove(sv[key]);
  }
  const group = new THREE.Group();
  sv[key] = group;
  sv.content.add(group);
  return group;
}

// A query result (zing3d view --query, or the live page's query box): the path on the floor and the
// target; applyStyles draws the goal and the kept objects brighter and dims everything else.
function buildQuery(sv) {
  const queryGroup = freshGroup(sv, 'queryGroup');
  const q = model.query;
  if (!q) return;
  const lift = (p) => vec(p).addScaledVector(sv.up, 0.05);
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

// The pose the live page's queries start from (state.pose): a disc on the floor under it and a pin
// standing on the disc, pointing down at it. body[data-pose-marker] is the disc's centre, "x,y,z" in
// centimetres' precision, for tests.

/** The pose marker's disc radius and pin height, metres. */
const POSE_DISC_M = 0.25;
const POSE_PIN_M = 0.45;

function buildPose(sv) {
  const poseGroup = freshGroup(sv, 'poseGroup');
  const { up } = sv;
  if (!state.pose) {
    delete document.body.dataset.poseMarker;
    return;
  }
  const pose = vec(state.pose);
  // The floor under the pose on any storey (a pose picked on the floor lies a little above it), else
  // the pose itself.
  const down = up.clone().negate();
  const floor = floorAlong(sv, pose.clone().addScaledVector(up, 0.05), down, { everyStorey: true })?.point ?? pose;
  const material = (opacity) => new THREE.MeshBasicMaterial({
    color: POSE_COLOR, transparent: true, opacity, side: THREE.DoubleSide, depthWrite: false,
  });
  const disc = new THREE.Mesh(new THREE.CircleGeometry(POSE_DISC_M, 32), material(0.45));
  disc.quaternion.setFromUnitVectors(new THREE.Vector3(0, 0, 1), up);
  disc.position.copy(floor).addScaledVector(up, ROOM_FLOOR_LIFT_M * 3);
  const ring = new THREE.Mesh(new THREE.RingGeometry(POSE_DISC_M * 0.85, POSE_DISC_M, 32), material(0.95));
  ring.quaternion.copy(disc.quaternion);
  ring.position.copy(disc.position).addScaledVector(up, ROOM_FLOOR_LIFT_M);
  const pin = new THREE.Mesh(new THREE.ConeGeometry(POSE_DISC_M * 0.4, POSE_PIN_M, 16), material(0.95));
  pin.quaternion.setFromUnitVectors(new THREE.Vector3(0, 1, 0), up.clone().negate()); // the tip down
  pin.position.copy(floor).addScaledVector(up, 0.02 + POSE_PIN_M / 2);
  poseGroup.add(disc, ring, pin);
  document.body.dataset.poseMarker = floor.toArray().map((v) => v.toFixed(2)).join(',');
}

/** Relations: a line between centroids (dashed when contradicted) with an arrowhead toward the object. */
function buildRelations(sv) {
  const { radius } = sv;
  const viewRelations = [];
  const yAxis = new THREE.Vector3(0, 1, 0);
  for (const r of model.relations) {
    const a = sv.viewObjects.get(r.source)?.center;
    const b = sv.viewObjects.get(r.target)?.center;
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
    sv.content.add(group);
    viewRelations.push({ r, group, line, cone, a, b, mid: a.clone().lerp(b, 0.5) });
  }
  return viewRelations;
}

// Moves between visits: an arrow on the floor from the object's old place (a ghost) to its new one,
// history like the ghost (hidden with the History toggle unless one end is selected).

const MOVE_COLOR = '#ff9f43';

function buildMoves(sv) {
  const { up, radius } = sv;
  const yAxis = new THREE.Vector3(0, 1, 0);
  const moves = [];
  for (const o of objects) {
    if (o.moved_to == null) continue;
    const from = sv.viewObjects.get(o.id);
    const to = sv.viewObjects.get(o.moved_to);
    if (!from?.center || !to?.center) continue;
    // Along the floor under both centroids (the lower one's height), a little above it.
    const low = Math.min(from.center.dot(up), to.center.dot(up));
    const onFloor = (p) => p.clone().addScaledVector(up, low - p.dot(up) + 0.04);
    const a = onFloor(from.center);
    const b = onFloor(to.center);
    const length = a.distanceTo(b);
    if (length < 1e-6) continue;
    const line = new THREE.Line(new THREE.BufferGeometry().setFromPoints([a, b]),
      new THREE.LineDashedMaterial({ color: MOVE_COLOR, dashSize: radius * 0.01, gapSize: radius * 0.006, transparent: true, opacity: 0.95 }));
    line.computeLineDistances();
    const coneLength = Math.min(length * 0.25, THREE.MathUtils.clamp(radius * 0.02, 0.06, 0.2));
    const cone = new THREE.Mesh(new THREE.ConeGeometry(coneLength * 0.4, coneLength, 12),
      new THREE.MeshBasicMaterial({ color: MOVE_COLOR, transparent: true, opacity: 0.95 }));
    cone.quaternion.setFromUnitVectors(yAxis, b.clone().sub(a).normalize());
    cone.position.copy(b).addScaledVector(b.clone().sub(a).normalize(), -coneLength / 2);
    const group = new THREE.Group();
    group.add(line, cone);
    sv.content.add(group);
    moves.push({ from: o.id, to: o.moved_to, group });
  }
  document.body.dataset.moves = String(moves.length); // for tests
  return moves;
}

/** Labels: HTML overlays, measured once here and decluttered each frame by updateLabels. */
function buildLabels(sv) {
  const labels = [];
  for (const vo of sv.viewObjects.values()) {
    if (!vo.anchor) continue;
    vo.label = h('div', { class: 'label', style: `border-left-color:${vo.o.color}` }, vo.o.label || `object ${vo.o.id}`);
    sv.labelLayer.append(vo.label);
    labels.push(vo.label);
  }
  for (const vr of sv.viewRooms) {
    vr.label = h('div', { class: 'label room-label', style: `color:${vr.r.color}` }, vr.r.name);
    sv.labelLayer.append(vr.label);
    labels.push(vr.label);
  }
  for (const vd of sv.viewDoorways) {
    vd.label = h('div', { class: 'label doorway-label' }, vd.d.label);
    sv.labelLayer.append(vd.label);
    labels.push(vd.label);
  }
  for (const vs of sv.viewStairs) {
    vs.label = h('div', { class: 'label doorway-label' }, vs.s.label);
    sv.labelLayer.append(vs.label);
    labels.push(vs.label);
  }
  for (const vr of sv.viewRelations) {
    const shown = vr.r.predicates.filter(([, , s]) => s !== 'contradicted').map(([p]) => p);
    vr.label = h('div', { class: 'label predicate' }, (shown.length ? shown : vr.r.predicates.map(([p]) => p)).join(', '));
    sv.labelLayer.append(vr.label);
    labels.push(vr.label);
  }
  sv.labelSizes = new Map(labels.map((el) => [el, { w: el.offsetWidth, h: el.offsetHeight }]));
  for (const el of labels) el.style.display = 'none';
}

/** Shows the labels that fit: the selected and hovered first, then rooms, then the nearest objects. */
function updateLabels(sv) {
  const sel = state.selected;
  const selObject = sel?.kind === 'object' ? sel.id : null;
  const candidates = [];
  const camPos = sv.camera.position;
  for (const vo of sv.viewObjects.values()) {
    if (!vo.label) continue;
    const isSel = vo.o.id === selObject;
    const isHover = state.hovered?.kind === 'object' && state.hovered.id === vo.o.id;
    if (isSel || isHover) candidates.push({ el: vo.label, at: vo.anchor, priority: 0, selected: isSel });
    else if (state.show.labels && vo.match && vo.onFloor !== false && (state.show.boxes || !vo.fill)
      && (vo.o.removed == null || state.show.history)) {
      candidates.push({ el: vo.label, at: vo.anchor, priority: 2, d: camPos.distanceToSquared(vo.anchor) });
    }
  }
  if (state.show.labels && state.show.rooms) {
    for (const vr of sv.viewRooms) if (vr.group.visible) candidates.push({ el: vr.label, at: vr.anchor, priority: 1 });
  }
  for (const vd of sv.viewDoorways) {
    if (!vd.group.visible) continue;
    const isSel = (sel?.kind === 'doorway' && sel.id === vd.index) || (state.hovered?.kind === 'doorway' && state.hovered.id === vd.index);
    const touches = sel?.kind === 'room' && vd.d.rooms.includes(sel.id);
    if (isSel || touches) candidates.push({ el: vd.label, at: vd.anchor, priority: isSel ? 0 : 0.7, selected: isSel });
    else if (state.show.labels) candidates.push({ el: vd.label, at: vd.anchor, priority: 1.5 });
  }
  for (const vs of sv.viewStairs) {
    if (vs.group.visible && state.show.labels) candidates.push({ el: vs.label, at: vs.anchor, priority: 1.5 });
  }
  for (const vr of sv.viewRelations) {
    const touches = selObject != null && (vr.r.source === selObject || vr.r.target === selObject);
    const isSel = (sel?.kind === 'relation' && sel.id === vr.r.index) || (state.hovered?.kind === 'relation' && state.hovered.id === vr.r.index);
    if (vr.group.visible && (touches || isSel)) candidates.push({ el: vr.label, at: vr.mid, priority: 0.5, center: true });
  }
  candidates.sort((a, b) => a.priority - b.priority || (a.d ?? 0) - (b.d ?? 0));
  const placed = [];
  const next = new Set();
  const w = sv.canvas.clientWidth;
  const hgt = sv.canvas.clientHeight;
  for (const c of candidates.slice(0, 600)) {
    const p = screenOf(sv, c.at);
    if (!p || p.x < -50 || p.y < -20 || p.x > w + 50 || p.y > hgt + 20) continue;
    const s = sv.labelSizes.get(c.el);
    const rect = { x: p.x - s.w / 2, y: c.center ? p.y - s.h / 2 : p.y - s.h - 3, w: s.w, h: s.h };
    if (c.priority > 0 && placed.some((q) => rect.x < q.x + q.w + 2 && q.x < rect.x + rect.w + 2 && rect.y < q.y + q.h + 1 && q.y < rect.y + rect.h + 1)) continue;
    placed.push(rect);
    c.el.style.transform = `translate(${Math.round(rect.x)}px, ${Math.round(rect.y)}px)`;
    c.el.classList.toggle('selected', !!c.selected);
    next.add(c.el);
  }
  for (const el of sv.shownLabels) if (!next.has(el)) el.style.display = 'none';
  for (const el of next) el.style.display = '';
  sv.shownLabels.clear();
  for (const el of next) sv.shownLabels.add(el);
}

/** Styles from the filter, the selection, the hover, the query and the layer toggles. */
function applyStyles(sv) {
  const terms = queryTerms();
  const sel = state.selected;
  const hov = state.hovered;
  const selObject = sel?.kind === 'object' ? sel.id : null;
  const selRelation = sel?.kind === 'relation' ? model.relations[sel.id] : null;
  const q = model.query;
  // A room goal's id is a room id, not an object's.
  const goal = q?.goal?.kind === 'room' ? null : q?.goal?.id;
  const keep = q ? new Set([goal, ...(q.kept || []).map((k) => k.id)]) : null;
  for (const vo of sv.viewObjects.values()) {
    vo.match = matches(vo.o, terms);
    vo.onFloor = roomOnFloor(vo.o.room);
    if (!vo.fill) continue;
    const id = vo.o.id;
    const isSel = id === selObject || (selRelation && (selRelation.source === id || selRelation.target === id));
    const isHover = hov?.kind === 'object' && hov.id === id;
    // A removed object is history: a ghost, hidden with the History toggle (unless selected).
    const ghost = vo.o.removed != null;
    vo.fill.visible = vo.edges.visible = vo.onFloor && (state.show.boxes || isSel) && (!ghost || state.show.history || isSel);
    const rest = !keep ? 0.14 : id === goal ? 0.45 : keep.has(id) ? 0.25 : 0.05;
    vo.fill.material.opacity = !vo.match ? 0.025 : isSel ? 0.42 : isHover ? 0.3 : ghost ? 0.03 : rest;
    vo.edges.material.opacity = !vo.match ? 0.1 : ghost && !isSel ? 0.3 : !keep ? 0.95 : keep.has(id) ? 1.0 : 0.25;
    vo.edges.material.color.set(isSel ? '#ffffff' : vo.o.color);
  }
  for (const vr of sv.viewRelations) {
    const r = vr.r;
    const touches = selObject != null && (r.source === selObject || r.target === selObject);
    const isSel = sel?.kind === 'relation' && sel.id === r.index;
    const isHover = hov?.kind === 'relation' && hov.id === r.index;
    const endsMatch = sv.viewObjects.get(r.source).match || sv.viewObjects.get(r.target).match;
    const allowed = r.status !== 'contradicted' || state.show.contradicted || isSel;
    const onFloor = sv.viewObjects.get(r.source).onFloor && sv.viewObjects.get(r.target).onFloor;
    const ghostly = sv.viewObjects.get(r.source).o.removed != null || sv.viewObjects.get(r.target).o.removed != null;
    vr.group.visible = allowed && onFloor && (!ghostly || state.show.history || isSel)
      && ((state.show.relations && endsMatch) || touches || isSel);
    const dim = (selObject != null && !touches) || (selRelation && !isSel);
    const opacity = isSel || isHover ? 1 : dim ? 0.2 : 0.9;
    vr.line.material.opacity = opacity;
    vr.cone.material.opacity = opacity;
  }
  for (const vm of sv.viewMoves) {
    const touches = selObject === vm.from || selObject === vm.to;
    const shown = sv.viewObjects.get(vm.from).onFloor || sv.viewObjects.get(vm.to).onFloor;
    vm.group.visible = shown && (state.show.history || touches);
  }
  for (const vr of sv.viewRooms) {
    vr.group.visible = state.show.rooms && roomOnFloor(vr.r.id);
    vr.floorMesh.material.opacity = sel?.kind === 'room' && sel.id === vr.r.id ? Math.max(0.26, vr.opacity * 1.8) : vr.opacity;
  }
  for (const vs of sv.viewStairs) {
    vs.group.visible = state.show.rooms && (state.floor == null || vs.s.floors.includes(state.floor));
  }
  for (const vd of sv.viewDoorways) {
    const [a, b] = vd.d.rooms;
    vd.group.visible = state.show.rooms && (roomOnFloor(a) || roomOnFloor(b));
    const lit = (sel?.kind === 'doorway' && sel.id === vd.index) || (hov?.kind === 'doorway' && hov.id === vd.index);
    vd.group.children.forEach((m) => m.material.color.set(lit ? '#ffffff' : DOORWAY_COLOR));
    vd.group.children[0].material.opacity = lit ? 1 : 0.95;
  }
  const { cloud } = sv;
  if (cloud) {
    cloud.points.visible = state.show.cloud;
    const shown = `${state.floor ?? 'all'}|${state.show.cloudByRoom}`;
    if (cloud.shown !== shown) {
      showCloud(cloud);
      cloud.shown = shown;
    }
  }
  sv.grid.visible = state.show.grid;
  sv.canvas.style.cursor = sv.floorPick ? 'crosshair' : hov ? 'pointer' : '';
  requestRender(sv);
}
