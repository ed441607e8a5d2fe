// kinojgm flight viewer: the script of every page writeFlightHtml() writes. It runs
// as an inline module; three.js and its OrbitControls are inlined as text (see
// template.html) and imported through blob URLs, so the page needs no network.
// World frame ENU, z up; the data are described in src/io/flight_html.cpp.

const $ = (id) => document.getElementById(id);
const errors = [];
const api = { ready: false, errors };
window.kinojgmViewer = api;

function showError(msg) {
  errors.push(String(msg));
  const el = $('kv-error');
  el.style.display = 'block';
  el.textContent = 'The flight viewer failed: ' + msg;
  document.body.dataset.kvError = String(msg);
}

async function importText(text) {
  return import(URL.createObjectURL(new Blob([text], { type: 'text/javascript' })));
}

let THREE, OrbitControls;
try {
  const threeUrl = URL.createObjectURL(new Blob([$('kv-three').textContent], { type: 'text/javascript' }));
  THREE = await import(threeUrl);
  const orbit = $('kv-orbit').textContent.replace(/from\s*(['"])three\1/g, `from '${threeUrl}'`);
  ({ OrbitControls } = await importText(orbit));
} catch (e) {
  showError('cannot load three.js: ' + e);
}

let D = null;
try {
  D = JSON.parse($('kv-data').textContent);
} catch (e) {
  showError('the flight data are not valid JSON: ' + e);
}
if (THREE && D) {
  try {
    build();
  } catch (e) {
    showError(e && e.stack ? e.stack : e);
    throw e;
  }
}

function build() {
  const S = D.samples;
  const N = S.t.length;
  const t0 = N ? S.t[0] : 0;
  const t1 = N ? S.t[N - 1] : 1;
  const v3 = (a, i) => new THREE.Vector3(a[3 * i], a[3 * i + 1], a[3 * i + 2]);
  const speed = new Float64Array(N);
  for (let i = 0; i < N; ++i) speed[i] = Math.hypot(S.v[3 * i], S.v[3 * i + 1], S.v[3 * i + 2]);

  // ---- renderer, scene, cameras ---------------------------------------------------
  THREE.Object3D.DEFAULT_UP.set(0, 0, 1);
  const host = $('kv-scene');
  let renderer;
  try {
    renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
  } catch (e) {
    throw new Error('WebGL is not available in this browser (' + e.message + ')');
  }
  renderer.setPixelRatio(Math.min(window.devicePixelRatio || 1, 2));
  host.appendChild(renderer.domElement);
  const scene = new THREE.Scene();
  const background = new THREE.Color(0xe9edf2);
  scene.background = background;
  scene.add(new THREE.HemisphereLight(0xffffff, 0x8a8f98, 2.2));
  const sun = new THREE.DirectionalLight(0xffffff, 1.6);
  sun.position.set(-0.5, -0.8, 1.5);
  scene.add(sun);

  const bmin = new THREE.Vector3(D.bounds[0], D.bounds[1], D.bounds[2]);
  const bmax = new THREE.Vector3(D.bounds[3], D.bounds[4], D.bounds[5]);
  const centre = bmin.clone().add(bmax).multiplyScalar(0.5);
  const extent = bmax.clone().sub(bmin);
  const diag = extent.length();
  const camera = new THREE.PerspectiveCamera(45, 1, 0.05, diag * 20);
  camera.position.set(centre.x - 0.15 * extent.x, centre.y - 0.95 * extent.y, centre.z + 0.75 * Math.max(extent.x, extent.y));
  const controls = new OrbitControls(camera, renderer.domElement);
  controls.target.copy(centre);
  controls.target.z = D.floor_z;
  controls.update();

  // ---- ground truth -----------------------------------------------------------------
  const obstacles = new THREE.Group();
  scene.add(obstacles);
  const floorGeom = new THREE.PlaneGeometry(extent.x, extent.y);
  const floor = new THREE.Mesh(floorGeom, new THREE.MeshLambertMaterial({ color: 0xc9c3b3 }));
  floor.position.set(centre.x, centre.y, D.floor_z - 0.002);
  scene.add(floor);
  const grid = new THREE.GridHelper(Math.max(extent.x, extent.y), Math.round(Math.max(extent.x, extent.y) / 5), 0x9a9486, 0xb3ad9f);
  grid.rotation.x = Math.PI / 2;
  grid.position.set(centre.x, centre.y, D.floor_z);
  scene.add(grid);
  const boundsBox = new THREE.Box3Helper(new THREE.Box3(bmin, bmax), 0x8893a0);
  scene.add(boundsBox);

  const m4 = new THREE.Matrix4();
  const q0 = new THREE.Quaternion();
  const cylGeom = new THREE.CylinderGeometry(1, 1, 1, 20);
  cylGeom.rotateX(Math.PI / 2);  // three's cylinders stand along y; ours along z
  const cyl = new THREE.InstancedMesh(cylGeom, new THREE.MeshLambertMaterial({ color: 0x6f8f5e }), Math.max(D.cyl.length, 1));
  cyl.count = D.cyl.length;
  D.cyl.forEach((c, i) => {
    const [x, y, r, z0, z1] = c;
    m4.compose(new THREE.Vector3(x, y, 0.5 * (z0 + z1)), q0, new THREE.Vector3(r, r, z1 - z0));
    cyl.setMatrixAt(i, m4);
  });
  obstacles.add(cyl);
  // A box entirely below the floor is the ground itself (makeRandomForest's floor):
  // the floor plane draws it.
  const solidBoxes = D.box.filter((b) => b[5] > D.floor_z + 1e-6);
  const boxGeom = new THREE.BoxGeometry(1, 1, 1);
  const boxes = new THREE.InstancedMesh(boxGeom, new THREE.MeshLambertMaterial({ color: 0x8c7a6b }), Math.max(solidBoxes.length, 1));
  boxes.count = solidBoxes.length;
  solidBoxes.forEach((b, i) => {
    m4.compose(new THREE.Vector3(0.5 * (b[0] + b[3]), 0.5 * (b[1] + b[4]), 0.5 * (b[2] + b[5])), q0,
               new THREE.Vector3(b[3] - b[0], b[4] - b[1], b[5] - b[2]));
    boxes.setMatrixAt(i, m4);
  });
  obstacles.add(boxes);

  const marker = (p, colour) => {
    const m = new THREE.Mesh(new THREE.SphereGeometry(0.35, 20, 14), new THREE.MeshLambertMaterial({ color: colour }));
    m.position.set(p[0], p[1], p[2]);
    scene.add(m);
    const pole = new THREE.Line(new THREE.BufferGeometry().setFromPoints([
      new THREE.Vector3(p[0], p[1], D.floor_z), new THREE.Vector3(p[0], p[1], p[2])]),
      new THREE.LineBasicMaterial({ color: colour }));
    scene.add(pole);
  };
  marker(D.start, 0x1f9d3a);
  marker(D.goal, 0xd23c2c);

  // ---- flown path -------------------------------------------------------------------
  const ramp = [[0.267, 0.005, 0.329], [0.229, 0.322, 0.546], [0.128, 0.567, 0.551], [0.369, 0.789, 0.383], [0.993, 0.906, 0.144]];
  const rampColour = (u) => {
    u = Math.min(Math.max(u, 0), 1) * (ramp.length - 1);
    const k = Math.min(Math.floor(u), ramp.length - 2);
    const f = u - k;
    return ramp[k].map((c, j) => c + f * (ramp[k + 1][j] - c));
  };
  // A polyline as a tube (WebGL draws lines one pixel wide whatever the zoom): rings of
  // `sides` vertices carried along the points with parallel-transported frames.
  function tubeGeometry(flat, radius, sides = 6) {
    const n = flat.length / 3;
    const pos = new Float32Array(3 * n * sides);
    const p = (i) => new THREE.Vector3(flat[3 * i], flat[3 * i + 1], flat[3 * i + 2]);
    let normal = null;
    const t = new THREE.Vector3(), b = new THREE.Vector3(), v = new THREE.Vector3();
    for (let i = 0; i < n; ++i) {
      t.copy(p(Math.min(i + 1, n - 1))).sub(p(Math.max(i - 1, 0)));
      if (t.lengthSq() < 1e-12) t.set(1, 0, 0);
      t.normalize();
      if (!normal) normal = Math.abs(t.z) < 0.9 ? new THREE.Vector3(0, 0, 1) : new THREE.Vector3(1, 0, 0);
      normal.addScaledVector(t, -normal.dot(t));
      if (normal.lengthSq() < 1e-12) normal.set(-t.y, t.x, 0);
      normal.normalize();
      b.crossVectors(t, normal);
      const c = p(i);
      for (let k = 0; k < sides; ++k) {
        const a = 2 * Math.PI * k / sides;
        v.copy(c).addScaledVector(normal, radius * Math.cos(a)).addScaledVector(b, radius * Math.sin(a));
        pos.set([v.x, v.y, v.z], 3 * (i * sides + k));
      }
    }
    const index = [];
    for (let i = 0; i + 1 < n; ++i) {
      for (let k = 0; k < sides; ++k) {
        const a = i * sides + k, b2 = i * sides + (k + 1) % sides, c = a + sides, d = b2 + sides;
        index.push(a, c, b2, b2, c, d);
      }
    }
    const g = new THREE.BufferGeometry();
    g.setAttribute('position', new THREE.BufferAttribute(pos, 3));
    g.setIndex(index);
    g.computeVertexNormals();
    g.userData = { points: n, sides };
    return g;
  }
  const pathGeom = tubeGeometry(S.p, 0.05);
  const pathColours = new THREE.BufferAttribute(new Float32Array(3 * N * pathGeom.userData.sides), 3);
  pathGeom.setAttribute('color', pathColours);
  const path = new THREE.Mesh(pathGeom, new THREE.MeshLambertMaterial({ vertexColors: true }));
  scene.add(path);
  // The flown path is drawn up to the cursor (setTime sets its draw range); the whole
  // flight stays visible as a faint line.
  const fullGeom = new THREE.BufferGeometry();
  fullGeom.setAttribute('position', new THREE.BufferAttribute(Float32Array.from(S.p), 3));
  scene.add(new THREE.Line(fullGeom, new THREE.LineBasicMaterial({ color: 0x4a5563, transparent: true, opacity: 0.35 })));
  const refGeom = new THREE.BufferGeometry();
  refGeom.setAttribute('position', new THREE.BufferAttribute(Float32Array.from(S.p_ref), 3));
  const refLine = new THREE.Line(refGeom, new THREE.LineDashedMaterial({ color: 0x555555, dashSize: 0.2, gapSize: 0.15 }));
  refLine.computeLineDistances();
  scene.add(refLine);
  let colourRange = [0, 1];
  function colourPath(mode) {
    const val = mode === 'error' ? S.err : speed;
    let hi = 0;
    for (let i = 0; i < N; ++i) hi = Math.max(hi, val[i]);
    hi = hi > 0 ? hi : 1;
    colourRange = [0, hi];
    for (let i = 0; i < N; ++i) {
      const c = rampColour(val[i] / hi);
      for (let k = 0; k < pathGeom.userData.sides; ++k) pathColours.setXYZ(i * pathGeom.userData.sides + k, c[0], c[1], c[2]);
    }
    pathColours.needsUpdate = true;
    const stops = [0, 0.25, 0.5, 0.75, 1].map((u) => {
      const c = rampColour(u).map((x) => Math.round(255 * x));
      return `rgb(${c[0]},${c[1]},${c[2]}) ${100 * u}%`;
    });
    const unit = mode === 'error' ? 'm' : 'm/s';
    $('kv-legend').innerHTML =
      `${mode === 'error' ? 'tracking error' : 'speed'} [${unit}]<div class="bar" style="background:linear-gradient(90deg,${stops.join(',')})"></div>` +
      `<div style="display:flex;justify-content:space-between"><span>0</span><span>${hi.toFixed(2)}</span></div>` +
      routeStyles.map((r) => `<div><span class="sw" style="background:#${r.colour.toString(16).padStart(6, '0')}"></span>${r.label}</div>`).join('') +
      '<div><span class="sw" style="background:#555"></span>reference</div>';
  }

  // ---- vehicle: a small body frame (axes) with four rotor discs -------------------
  const vehicle = new THREE.Group();
  const arm = 0.17;
  const axis = (dir, colour) => new THREE.ArrowHelper(dir, new THREE.Vector3(), 0.45, colour, 0.12, 0.07);
  vehicle.add(axis(new THREE.Vector3(1, 0, 0), 0xe03030), axis(new THREE.Vector3(0, 1, 0), 0x30b030), axis(new THREE.Vector3(0, 0, 1), 0x3060e0));
  const rotorGeom = new THREE.CylinderGeometry(0.09, 0.09, 0.015, 16);
  rotorGeom.rotateX(Math.PI / 2);
  const rotorMat = new THREE.MeshLambertMaterial({ color: 0x222222 });
  for (let k = 0; k < 4; ++k) {
    const a = Math.PI / 4 + k * Math.PI / 2;
    const r = new THREE.Mesh(rotorGeom, rotorMat);
    r.position.set(arm * Math.cos(a), arm * Math.sin(a), 0.02);
    vehicle.add(r);
    vehicle.add(new THREE.Line(new THREE.BufferGeometry().setFromPoints([new THREE.Vector3(), r.position.clone()]),
                               new THREE.LineBasicMaterial({ color: 0x222222 })));
  }
  scene.add(vehicle);

  // ---- replans: routes and corridors -----------------------------------------------
  const routeStyles = [
    { key: 'global', label: 'global route', colour: 0x7b8794, radius: 0.025 },
    { key: 'whole', label: 'whole route', colour: 0xf08c00, radius: 0.035 },
    { key: 'committed', label: 'committed route', colour: 0x1c5fd6, radius: 0.045 },
    { key: 'safe', label: 'safe route', colour: 0x11a36a, radius: 0.055 },
  ];
  const routes = new THREE.Group();
  scene.add(routes);
  const corridorGroup = new THREE.Group();
  scene.add(corridorGroup);
  const routeMats = Object.fromEntries(routeStyles.map((r) => [r.key, new THREE.MeshLambertMaterial({ color: r.colour })]));
  const corridorMat = new THREE.MeshLambertMaterial({ color: 0x4aa3ff, transparent: true, opacity: 0.13, depthWrite: false, side: THREE.DoubleSide });
  const corridorEdgeMat = new THREE.LineBasicMaterial({ color: 0x2b7bd0, transparent: true, opacity: 0.6 });
  const R = D.replans.list;
  const replanCache = new Map();
  function replanObjects(i) {
    if (replanCache.has(i)) return replanCache.get(i);
    const rp = R[i];
    const lines = new THREE.Group();
    for (const st of routeStyles) {
      const pts = rp[st.key];
      if (!pts || pts.length < 6) continue;
      lines.add(new THREE.Mesh(tubeGeometry(pts, st.radius), routeMats[st.key]));
    }
    const polys = new THREE.Group();
    for (const poly of rp.corridor) {
      if (poly.v.length < 12 || poly.f.length < 3) continue;
      const g = new THREE.BufferGeometry();
      g.setAttribute('position', new THREE.BufferAttribute(Float32Array.from(poly.v), 3));
      g.setIndex(poly.f);
      g.computeVertexNormals();
      polys.add(new THREE.Mesh(g, corridorMat));
      polys.add(new THREE.LineSegments(new THREE.EdgesGeometry(g, 1), corridorEdgeMat));
    }
    const o = { lines, polys };
    replanCache.set(i, o);
    if (replanCache.size > 64) {  // bound the memory of a long scrub
      const first = replanCache.keys().next().value;
      if (first !== i && first !== replanIndex) {
        const gone = replanCache.get(first);
        for (const grp of [gone.lines, gone.polys]) grp.traverse((m) => { if (m.geometry) m.geometry.dispose(); });
        replanCache.delete(first);
      }
    }
    return o;
  }

  // ---- known map: voxel sets kept as diffs between snapshots ------------------------
  const M = D.maps;
  const res = D.res;
  const decode = (b64) => {
    const bin = atob(b64);
    const out = new Uint16Array(bin.length >> 1);
    for (let i = 0; i < out.length; ++i) out[i] = bin.charCodeAt(2 * i) | (bin.charCodeAt(2 * i + 1) << 8);
    return out;
  };
  const snaps = M.list.map((s) => ({ t: s.t, n: s.n, add: decode(s.a), rem: decode(s.r) }));
  let maxVoxels = 1;
  for (const s of snaps) maxVoxels = Math.max(maxVoxels, s.n);
  const voxGeom = new THREE.BoxGeometry(res * 0.92, res * 0.92, res * 0.92);
  const voxMat = new THREE.MeshLambertMaterial({ color: 0xffffff });
  const vox = new THREE.InstancedMesh(voxGeom, voxMat, maxVoxels);
  vox.instanceColor = new THREE.InstancedBufferAttribute(new Float32Array(3 * maxVoxels), 3);
  vox.count = 0;
  vox.frustumCulled = false;
  scene.add(vox);
  const known = new Set();
  let mapIndex = -1;  // snapshot `known` holds; -1: none
  const key = (a, i) => a[i] * 4294967296 + a[i + 1] * 65536 + a[i + 2];
  function applySnap(k, forward) {
    const s = snaps[k];
    const [rem, add] = forward ? [s.rem, s.add] : [s.add, s.rem];
    for (let i = 0; i < rem.length; i += 3) known.delete(key(rem, i));
    for (let i = 0; i < add.length; i += 3) known.add(key(add, i));
  }
  const zLo = D.floor_z;
  const zHi = Math.max(bmax.z, zLo + 1);
  const plainVoxel = new THREE.Color(0x9c5bb5);
  function showMap(k) {
    if (k === mapIndex && !mapDirty) return;
    while (mapIndex < k) applySnap(++mapIndex, true);
    while (mapIndex > k) applySnap(mapIndex--, false);
    const byHeight = $('kv-map-height').checked;
    const o = M.origin;
    const c = new THREE.Color();
    const pos = new THREE.Vector3();
    const one = new THREE.Vector3(1, 1, 1);
    let n = 0;
    for (const kk of known) {
      const x = Math.floor(kk / 4294967296), y = Math.floor(kk / 65536) % 65536, z = kk % 65536;
      pos.set((o[0] + x + 0.5) * res, (o[1] + y + 0.5) * res, (o[2] + z + 0.5) * res);
      m4.compose(pos, q0, one);
      vox.setMatrixAt(n, m4);
      if (byHeight) {
        const rc = rampColour((pos.z - zLo) / (zHi - zLo));
        c.setRGB(rc[0], rc[1], rc[2]);
      } else {
        c.copy(plainVoxel);
      }
      vox.setColorAt(n, c);
      ++n;
    }
    vox.count = n;
    vox.instanceMatrix.needsUpdate = true;
    vox.instanceColor.needsUpdate = true;
    mapDirty = false;
  }
  let mapDirty = false;

  // ---- time ------------------------------------------------------------------------
  const slider = $('kv-slider');
  slider.min = t0;
  slider.max = t1;
  slider.step = Math.max((t1 - t0) / 5000, 0.001);
  slider.value = t0;
  let now = t0;
  // Index of the last entry with time <= t (0 when t precedes them all); -1 if empty.
  const lastAtOrBefore = (times, t) => {
    if (!times.length) return -1;
    let lo = 0, hi = times.length - 1;
    if (t < times[0]) return 0;
    while (lo < hi) {
      const mid = (lo + hi + 1) >> 1;
      if (times[mid] <= t) lo = mid; else hi = mid - 1;
    }
    return lo;
  };
  const replanTimes = R.map((r) => r.t);
  const mapTimes = snaps.map((s) => s.t);
  let replanIndex = -1;
  let shownReplan = null;
  const state = { p: [0, 0, 0], sample: 0 };

  function sampleAt(t) {
    const i = Math.max(lastAtOrBefore(S.t, t), 0);
    const j = Math.min(i + 1, N - 1);
    const span = S.t[j] - S.t[i];
    const f = span > 0 ? Math.min(Math.max((t - S.t[i]) / span, 0), 1) : 0;
    const p = v3(S.p, i).lerp(v3(S.p, j), f);
    const qa = new THREE.Quaternion(S.q[4 * i + 1], S.q[4 * i + 2], S.q[4 * i + 3], S.q[4 * i]);
    const qb = new THREE.Quaternion(S.q[4 * j + 1], S.q[4 * j + 2], S.q[4 * j + 3], S.q[4 * j]);
    return { i: f < 0.5 ? i : j, p, q: qa.slerp(qb, f), v: v3(S.v, i).lerp(v3(S.v, j), f) };
  }

  function setTime(t) {
    if (!N) return;
    now = Math.min(Math.max(Number(t), t0), t1);
    slider.value = now;
    const s = sampleAt(now);
    vehicle.position.copy(s.p);
    vehicle.quaternion.copy(s.q);
    state.p = [s.p.x, s.p.y, s.p.z];
    state.sample = s.i;
    pathGeom.setDrawRange(0, 6 * pathGeom.userData.sides * Math.max(lastAtOrBefore(S.t, now), 0));
    const ri = lastAtOrBefore(replanTimes, now);
    if (ri !== replanIndex) {
      if (shownReplan) { routes.remove(shownReplan.lines); corridorGroup.remove(shownReplan.polys); }
      shownReplan = ri >= 0 ? replanObjects(ri) : null;
      if (shownReplan) { routes.add(shownReplan.lines); corridorGroup.add(shownReplan.polys); }
      replanIndex = ri;
    }
    const mi = snaps.length && now >= mapTimes[0] ? lastAtOrBefore(mapTimes, now) : -1;
    showMap(mi);
    const i = s.i;
    const rp = ri >= 0 ? R[ri] : null;
    $('kv-time').textContent = `t = ${now.toFixed(2)} s`;
    $('kv-info').textContent =
      `t ${now.toFixed(2)} s   speed ${speed[i].toFixed(2)} m/s   error ${S.err[i].toFixed(3)} m\n` +
      `p [${state.p.map((x) => x.toFixed(2)).join(', ')}] m   status ${S.status_names[S.status[i]] || '-'}\n` +
      (rp ? `replan at ${rp.t.toFixed(2)} s: ${rp.status || '-'}, ${rp.corridor.length} polytopes\n` : 'no replan yet\n') +
      `map: ${mi >= 0 ? known.size + ' occupied voxels (snapshot ' + snaps[mi].t.toFixed(2) + ' s)' : 'empty'}` +
      (D.disturbance ? `\n${D.disturbance}` : '');
    if (cameraMode === 'chase') placeChase(s);
    render();
    drawPlotCursors();
  }

  // ---- cameras ---------------------------------------------------------------------
  let cameraMode = 'orbit';
  function placeChase(s) {
    let dir = new THREE.Vector3(s.v.x, s.v.y, 0);
    if (dir.length() < 0.2) dir = new THREE.Vector3(1, 0, 0).applyQuaternion(s.q).setZ(0);
    if (dir.length() < 1e-6) dir.set(1, 0, 0);
    dir.normalize();
    camera.position.copy(s.p).addScaledVector(dir, -3.5).add(new THREE.Vector3(0, 0, 1.6));
    camera.lookAt(s.p.clone().addScaledVector(dir, 2.0));
  }
  $('kv-camera').addEventListener('change', (e) => {
    cameraMode = e.target.value;
    controls.enabled = cameraMode === 'orbit';
    if (cameraMode === 'orbit') {
      camera.position.set(vehicle.position.x - 8, vehicle.position.y - 8, vehicle.position.z + 8);
      controls.target.copy(vehicle.position);
      controls.update();
    }
    setTime(now);
  });

  // ---- plots -------------------------------------------------------------------------
  const stageNames = S.stage_names;
  const K = stageNames.length;
  const palette = ['#1c5fd6', '#f08c00', '#11a36a', '#d23c2c', '#7b4fb5', '#8c6d1f', '#2aa7b8', '#c2449a'];
  const efSeries = [];
  ['x', 'y', 'z'].forEach((ax, a) => {
    efSeries.push({ label: `${ax} true`, colour: palette[a], dash: [], y: Array.from({ length: N }, (_, i) => S.ef_true[3 * i + a]) });
    efSeries.push({ label: `${ax} est.`, colour: palette[a], dash: [4, 3], y: Array.from({ length: N }, (_, i) => S.ef_est[3 * i + a]) });
  });
  const plots = [
    { id: 'kv-plot-speed', title: 'speed [m/s]', series: [{ label: '|v|', colour: palette[0], dash: [], y: Array.from(speed) }] },
    { id: 'kv-plot-error', title: 'tracking error [m]', series: [{ label: '|p - p_ref|', colour: palette[3], dash: [], y: S.err }] },
    { id: 'kv-plot-ef', title: 'e_f true / estimated [N]', series: efSeries },
    { id: 'kv-plot-compute', title: 'compute time [ms]', series: stageNames.map((name, k) => ({
      label: name, colour: palette[k % palette.length], dash: [],
      y: Array.from({ length: N }, (_, i) => (S.compute[K * i + k] >= 0 ? 1000 * S.compute[K * i + k] : NaN)) })) },
  ];
  const pad = { l: 42, r: 8, t: 18, b: 18 };
  function drawPlots() {
    for (const pl of plots) {
      const cv = $(pl.id);
      const dpr = window.devicePixelRatio || 1;
      cv.width = Math.max(1, Math.round(cv.clientWidth * dpr));
      cv.height = Math.max(1, Math.round(cv.clientHeight * dpr));
      const base = document.createElement('canvas');
      base.width = cv.width;
      base.height = cv.height;
      const g = base.getContext('2d');
      g.scale(dpr, dpr);
      const w = cv.clientWidth, h = cv.clientHeight;
      let lo = Infinity, hi = -Infinity;
      for (const s of pl.series) for (const y of s.y) if (Number.isFinite(y)) { lo = Math.min(lo, y); hi = Math.max(hi, y); }
      if (!(hi > lo)) { lo = Number.isFinite(lo) ? lo - 1 : 0; hi = lo + 2; }
      if (lo > 0 && lo < 0.5 * hi) lo = 0;
      const span = hi - lo;
      lo -= 0.05 * span; hi += 0.05 * span;
      const X = (t) => pad.l + (w - pad.l - pad.r) * (t1 > t0 ? (t - t0) / (t1 - t0) : 0);
      const Y = (y) => h - pad.b - (h - pad.t - pad.b) * (y - lo) / (hi - lo);
      g.fillStyle = '#fff'; g.fillRect(0, 0, w, h);
      g.strokeStyle = '#ddd'; g.fillStyle = '#555'; g.font = '10px system-ui, sans-serif';
      for (let k = 0; k <= 4; ++k) {
        const y = lo + (hi - lo) * k / 4;
        g.beginPath(); g.moveTo(pad.l, Y(y)); g.lineTo(w - pad.r, Y(y)); g.stroke();
        g.fillText(y.toPrecision(3), 2, Y(y) + 3);
      }
      g.fillText(`${t0.toFixed(1)} s`, pad.l, h - 4);
      g.fillText(`${t1.toFixed(1)} s`, w - pad.r - 30, h - 4);
      g.fillStyle = '#222'; g.font = '11px system-ui, sans-serif';
      g.fillText(pl.title, pad.l, 12);
      let lx = pad.l + g.measureText(pl.title).width + 10;
      for (const s of pl.series) {
        g.strokeStyle = s.colour; g.setLineDash(s.dash); g.lineWidth = 1.2;
        g.beginPath();
        let pen = false;
        for (let i = 0; i < N; ++i) {
          const y = s.y[i];
          if (!Number.isFinite(y)) { pen = false; continue; }
          if (pen) g.lineTo(X(S.t[i]), Y(y)); else g.moveTo(X(S.t[i]), Y(y));
          pen = true;
        }
        g.stroke();
        if (pl.series.length > 1 && lx < w - 40) {
          g.beginPath(); g.moveTo(lx, 8); g.lineTo(lx + 12, 8); g.stroke();
          g.fillStyle = '#333'; g.font = '10px system-ui, sans-serif';
          g.fillText(s.label, lx + 14, 11);
          lx += 20 + g.measureText(s.label).width;
        }
        g.setLineDash([]);
      }
      pl.base = base; pl.X = X; pl.w = w; pl.h = h;
      const toTime = (ev) => {
        const r = cv.getBoundingClientRect();
        return t0 + (t1 - t0) * (ev.clientX - r.left - pad.l) / Math.max(r.width - pad.l - pad.r, 1);
      };
      cv.onpointerdown = (ev) => { cv.setPointerCapture(ev.pointerId); setTime(toTime(ev)); };
      cv.onpointermove = (ev) => { if (ev.buttons) setTime(toTime(ev)); };
    }
    drawPlotCursors();
  }
  function drawPlotCursors() {
    for (const pl of plots) {
      if (!pl.base) continue;
      const cv = $(pl.id);
      const g = cv.getContext('2d');
      g.setTransform(1, 0, 0, 1, 0, 0);
      g.drawImage(pl.base, 0, 0);
      const dpr = cv.width / pl.w;
      g.scale(dpr, dpr);
      g.strokeStyle = '#d0021b'; g.lineWidth = 1;
      g.beginPath(); g.moveTo(pl.X(now), pad.t); g.lineTo(pl.X(now), pl.h - pad.b); g.stroke();
    }
  }

  // ---- controls, play loop, resize -------------------------------------------------
  function render() { renderer.render(scene, camera); }
  controls.addEventListener('change', render);
  slider.addEventListener('input', () => setTime(Number(slider.value)));
  let playing = false;
  let last = 0;
  const playButton = $('kv-play');
  function tick(ts) {
    if (!playing) return;
    // Frame time, capped so that a stalled tab does not jump to the end.
    const dt = Math.min(Math.max((ts - last) / 1000, 0), 0.25);
    last = ts;
    const next = now + dt * Number($('kv-speed').value);
    setTime(next >= t1 ? t1 : next);
    if (next >= t1) { playing = false; playButton.textContent = 'Play'; return; }
    requestAnimationFrame(tick);
  }
  function play(on) {
    playing = on;
    playButton.textContent = on ? 'Pause' : 'Play';
    if (on) {
      if (now >= t1) setTime(t0);
      last = performance.now();
      requestAnimationFrame(tick);
    }
  }
  playButton.addEventListener('click', () => play(!playing));
  window.addEventListener('keydown', (e) => { if (e.code === 'Space' && e.target.tagName !== 'SELECT') { e.preventDefault(); play(!playing); } });
  $('kv-colour').addEventListener('change', (e) => { colourPath(e.target.value); render(); });
  $('kv-map').addEventListener('change', (e) => { vox.visible = e.target.checked; render(); });
  $('kv-map-height').addEventListener('change', () => { mapDirty = true; setTime(now); });
  $('kv-routes').addEventListener('change', (e) => { routes.visible = e.target.checked; render(); });
  $('kv-corridor').addEventListener('change', (e) => { corridorGroup.visible = e.target.checked; render(); });
  $('kv-obstacles').addEventListener('change', (e) => { obstacles.visible = e.target.checked; render(); });
  function resize() {
    const w = host.clientWidth, h = host.clientHeight;
    renderer.setSize(w, h);
    camera.aspect = w / Math.max(h, 1);
    camera.updateProjectionMatrix();
    drawPlots();
    render();
  }
  window.addEventListener('resize', resize);

  colourPath('speed');
  resize();
  setTime(t0);

  // ---- what tests (and curious users) can query ------------------------------------
  Object.assign(api, {
    ready: true,
    three: THREE.REVISION,
    counts: {
      cylinders: cyl.count,
      boxes: boxes.count,
      floorBoxes: D.box.length - solidBoxes.length,
      samples: S.count,
      pathPoints: pathGeom.userData.points,
      replans: D.replans.count,
      replansShown: R.length,
      maps: M.count,
      mapsShown: snaps.length,
    },
    setTime,
    time: () => now,
    range: [t0, t1],
    vehicle: () => state.p.slice(),
    mapVoxels: () => vox.count,
    corridorPolytopes: () => (shownReplan ? shownReplan.polys.children.length / 2 : 0),
    routeLines: () => (shownReplan ? shownReplan.lines.children.length : 0),
    play,
    setCamera: (mode) => { const el = $('kv-camera'); el.value = mode; el.dispatchEvent(new Event('change')); },
  });
  const ds = document.body.dataset;
  ds.kvCylinders = cyl.count;
  ds.kvBoxes = boxes.count;
  ds.kvPathPoints = api.counts.pathPoints;
  ds.kvReady = '1';
}
