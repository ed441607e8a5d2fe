// Browser test of the flight viewer (issue 18), run by ctest as `viewer_browser`:
//
//   node viewer_browser_test.mjs --make-flight EXE --view EXE --chromium PATH --out-dir DIR [--long 1]
//
// make_flight writes a short flight's FLIGHT.json, kinojgm-view turns it into a page,
// and the page is opened in headless Chromium, driven over the DevTools protocol on a
// pipe (--remote-debugging-pipe: no port, no WebSocket client needed). Checks: no
// JavaScript exception or console error; the scene holds the flight's obstacles and
// path points; moving the slider moves the vehicle and updates map, routes and
// corridor; play advances time; a screenshot of the scene is not blank (decoded here
// with node:zlib). Exit 0 pass, 1 fail, 77 skip (no chromium). --long 1 uses make_flight's
// 60 s flight (for measuring; ctest runs the short one). --size-only 1 only checks that
// the 60 s flight's page stays under 10 MB (ctest: viewer_page_size_60s).
import { spawn, execFileSync } from 'node:child_process';
import { existsSync, mkdirSync, mkdtempSync, rmSync, statSync, writeFileSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { pathToFileURL } from 'node:url';
import { inflateSync } from 'node:zlib';

const args = {};
for (let i = 2; i < process.argv.length; i += 2) args[process.argv[i].replace(/^--/, '')] = process.argv[i + 1] ?? '';
if (args['size-only'] === '1') {
  // The page-size budget of a 60 s flight, without a browser.
  for (const k of ['make-flight', 'view', 'out-dir']) {
    if (!args[k]) { console.error(`missing --${k}`); process.exit(2); }
  }
  mkdirSync(args['out-dir'], { recursive: true });
  const json = join(args['out-dir'], 'FLIGHT_60s.json');
  const page = join(args['out-dir'], 'flight_60s.html');
  console.log(execFileSync(args['make-flight'], [json, '--long'], { encoding: 'utf8' }).trim());
  console.log(execFileSync(args.view, [json, '-o', page], { encoding: 'utf8' }).trim());
  const mb = statSync(page).size / 1e6;
  const ok = mb < 10;
  console.log(`${ok ? 'ok  ' : 'FAIL'} the page of a 60 s flight is ${mb.toFixed(2)} MB (budget 10 MB)`);
  process.exit(ok ? 0 : 1);
}
if (!args.chromium || !existsSync(args.chromium)) {
  console.log('SKIP: chromium was not found when kinojgm was configured (apt-get install chromium, then reconfigure)');
  process.exit(77);
}
for (const k of ['make-flight', 'view', 'out-dir']) {
  if (!args[k]) { console.error(`missing --${k}`); process.exit(2); }
}
const outDir = args['out-dir'];
mkdirSync(outDir, { recursive: true });

let failures = 0;
const check = (ok, what) => {
  console.log(`${ok ? 'ok  ' : 'FAIL'} ${what}`);
  if (!ok) ++failures;
};

// ---- the flight and its page ---------------------------------------------------------
const flightJson = join(outDir, 'FLIGHT.json');
const html = join(outDir, 'flight.html');
const made = execFileSync(args['make-flight'], [flightJson, ...(args.long === '1' ? ['--long'] : [])], { encoding: 'utf8' });
console.log(made.trim());
const expect = Object.fromEntries([...made.matchAll(/(\w+)=([\d.]+)/g)].map((m) => [m[1], Number(m[2])]));
rmSync(html, { force: true });
console.log(execFileSync(args.view, [flightJson, '-o', html], { encoding: 'utf8' }).trim());
const htmlBytes = statSync(html).size;
console.log(`page: ${(htmlBytes / 1e6).toFixed(2)} MB`);

// ---- Chromium over the DevTools pipe -------------------------------------------------
const profile = mkdtempSync(join(tmpdir(), 'kinojgm-viewer-chromium-'));
const chromium = spawn(args.chromium, [
  '--headless=new', '--no-sandbox', '--disable-gpu', '--use-angle=swiftshader', '--enable-unsafe-swiftshader',
  '--remote-debugging-pipe', `--user-data-dir=${profile}`, '--no-first-run', '--no-default-browser-check',
  '--disable-extensions', '--disable-background-networking', '--mute-audio', '--hide-scrollbars',
  '--window-size=1200,860', 'about:blank',
], { stdio: ['ignore', 'ignore', 'pipe', 'pipe', 'pipe'] });
let chromiumLog = '';
chromium.stdio[2].on('data', (d) => { chromiumLog += d; });
const toBrowser = chromium.stdio[3];
const fromBrowser = chromium.stdio[4];
let nextId = 1;
const pending = new Map();
const listeners = [];
let buffered = Buffer.alloc(0);
fromBrowser.on('data', (chunk) => {
  buffered = Buffer.concat([buffered, chunk]);
  let end;
  while ((end = buffered.indexOf(0)) >= 0) {
    const msg = JSON.parse(buffered.subarray(0, end).toString('utf8'));
    buffered = buffered.subarray(end + 1);
    if (msg.id && pending.has(msg.id)) {
      const { resolve, reject, method } = pending.get(msg.id);
      pending.delete(msg.id);
      if (msg.error) reject(new Error(`${method}: ${msg.error.message}`)); else resolve(msg.result);
    } else if (msg.method) {
      for (const l of listeners) l(msg);
    }
  }
});
const send = (method, params = {}, sessionId = undefined) => new Promise((resolve, reject) => {
  const id = nextId++;
  pending.set(id, { resolve, reject, method });
  toBrowser.write(JSON.stringify({ id, method, params, ...(sessionId ? { sessionId } : {}) }) + '\0');
});
const sleep = (ms) => new Promise((r) => setTimeout(r, ms));
const watchdog = setTimeout(() => {
  console.error('FAIL the browser test timed out\n' + chromiumLog.slice(-2000));
  chromium.kill('SIGKILL');
  process.exit(1);
}, 120000);

const jsErrors = [];
listeners.push((m) => {
  if (m.method === 'Runtime.exceptionThrown') {
    const d = m.params.exceptionDetails;
    jsErrors.push(`exception: ${d.exception?.description ?? d.text}`);
  } else if (m.method === 'Runtime.consoleAPICalled' && (m.params.type === 'error' || m.params.type === 'assert')) {
    jsErrors.push(`console.${m.params.type}: ${m.params.args.map((a) => a.value ?? a.description).join(' ')}`);
  } else if (m.method === 'Log.entryAdded' && m.params.entry.level === 'error') {
    jsErrors.push(`log: ${m.params.entry.text}`);
  }
});

let exitCode = 1;
try {
  const { targetId } = await send('Target.createTarget', { url: 'about:blank' });
  const { sessionId } = await send('Target.attachToTarget', { targetId, flatten: true });
  const page = (method, params) => send(method, params, sessionId);
  const evaluate = async (expression) => {
    const r = await page('Runtime.evaluate', { expression, returnByValue: true, awaitPromise: true });
    if (r.exceptionDetails) throw new Error(`evaluate ${expression}: ${r.exceptionDetails.exception?.description}`);
    return r.result.value;
  };
  await page('Runtime.enable');
  await page('Log.enable');
  await page('Page.enable');
  await page('Emulation.setDeviceMetricsOverride', { width: 1200, height: 860, deviceScaleFactor: 1, mobile: false });
  const started = Date.now();
  await page('Page.navigate', { url: pathToFileURL(html).href });
  let state = null;
  while (Date.now() - started < 60000) {
    state = await evaluate('window.kinojgmViewer ? {ready: kinojgmViewer.ready, errors: kinojgmViewer.errors} : null')
      .catch(() => null);
    if (state && (state.ready || state.errors.length)) break;
    if (jsErrors.length) break;  // an exception before the viewer could report it
    await sleep(100);
  }
  console.log(`page built in ${Date.now() - started} ms`);
  check(state && state.ready, `the page reports ready (${JSON.stringify(state)})`);
  if (!state || !state.ready) throw new Error('the viewer did not start');
  check((await evaluate('document.body.dataset.kvReady')) === '1', 'body has data-kv-ready="1"');

  const counts = await evaluate('kinojgmViewer.counts');
  console.log('counts', JSON.stringify(counts));
  check(counts.cylinders === expect.cylinders, `cylinders drawn ${counts.cylinders} == ${expect.cylinders}`);
  check(counts.boxes + counts.floorBoxes === expect.boxes, `boxes ${counts.boxes} + floor ${counts.floorBoxes} == ${expect.boxes}`);
  check(counts.samples === expect.samples, `samples ${counts.samples} == ${expect.samples}`);
  check(counts.pathPoints === expect.samples, `path points ${counts.pathPoints} == ${expect.samples} (no thinning below 3000)`);
  check(counts.replans === expect.replans, `replans ${counts.replans} == ${expect.replans}`);
  check(counts.maps === expect.maps && counts.mapsShown > 0, `map snapshots ${counts.maps} == ${expect.maps}, ${counts.mapsShown} shown`);

  // The slider moves the vehicle (through the input element, as a user would).
  const [t0, t1] = await evaluate('kinojgmViewer.range');
  const slide = async (t) => evaluate(`(() => { const s = document.getElementById('kv-slider');
    s.value = ${t}; s.dispatchEvent(new Event('input')); return kinojgmViewer.vehicle(); })()`);
  const pStart = await slide(t0);
  const tMid = t0 + 0.6 * (t1 - t0);
  const pMid = await slide(tMid);
  const moved = Math.hypot(pMid[0] - pStart[0], pMid[1] - pStart[1], pMid[2] - pStart[2]);
  check(moved > 2.0, `the slider moved the vehicle by ${moved.toFixed(2)} m`);
  check(Math.abs((await evaluate('kinojgmViewer.time()')) - tMid) < 0.01, 'the slider set the cursor time');
  const mid = await evaluate('({voxels: kinojgmViewer.mapVoxels(), polys: kinojgmViewer.corridorPolytopes(), routes: kinojgmViewer.routeLines()})');
  check(mid.voxels > 100, `known map at the cursor: ${mid.voxels} voxels`);
  check(mid.polys > 0, `corridor at the cursor: ${mid.polys} polytopes`);
  check(mid.routes === 4, `routes at the cursor: ${mid.routes} (global, whole, committed, safe)`);
  await slide(t0 + 0.2 * (t1 - t0));  // backwards through the map diffs, then forwards again
  const again = await slide(tMid);
  check(again.every((x, i) => Math.abs(x - pMid[i]) < 1e-9), 'same time, same vehicle position');
  check((await evaluate('kinojgmViewer.mapVoxels()')) === mid.voxels, 'same time, same map after scrubbing back and forth');

  // Play advances time.
  await slide(t0);
  await evaluate('kinojgmViewer.play(true)');
  // Frames are slow with a software renderer on a loaded machine: wait for them.
  let played = t0;
  for (const until = Date.now() + 10000; Date.now() < until && played <= t0 + 0.1;) {
    await sleep(100);
    played = await evaluate('kinojgmViewer.time()');
  }
  await evaluate('kinojgmViewer.play(false)');
  check(played > t0 + 0.1, `play advanced the cursor to ${played.toFixed(2)} s`);

  // Screenshots: the orbit view (kept for the docs) and the chase view.
  await slide(tMid);
  const rect = await evaluate(`(() => { const r = document.querySelector('#kv-scene canvas').getBoundingClientRect();
    return [r.left, r.top, r.width, r.height].map(Math.round); })()`);
  const shot = async (name) => {
    const { data } = await page('Page.captureScreenshot', { format: 'png' });
    const png = Buffer.from(data, 'base64');
    writeFileSync(join(outDir, name), png);
    const img = decodePng(png);
    const stats = sceneStats(img, rect, [0xe9, 0xed, 0xf2]);
    console.log(`${name}: ${img.width}x${img.height}, ${(png.length / 1024).toFixed(0)} KiB, ` +
                `${(100 * stats.changed).toFixed(1)} % of the scene differs from the background, ${stats.colours} colours`);
    return stats;
  };
  const orbit = await shot('flight_viewer.png');
  check(orbit.changed > 0.2 && orbit.colours > 200, 'the orbit view is not blank');
  await evaluate("kinojgmViewer.setCamera('chase')");
  const chase = await shot('flight_viewer_chase.png');
  check(chase.changed > 0.2 && chase.colours > 200, 'the chase view is not blank');
  await evaluate("kinojgmViewer.setCamera('orbit')");
  await evaluate("(() => { const c = document.getElementById('kv-colour'); c.value = 'error'; c.dispatchEvent(new Event('change')); })()");

  await sleep(200);
  check(jsErrors.length === 0, `no JavaScript error on the console${jsErrors.length ? ':\n  ' + jsErrors.join('\n  ') : ''}`);
  exitCode = failures ? 1 : 0;
} catch (e) {
  console.error(`FAIL ${e.stack ?? e}`);
  if (jsErrors.length) console.error('JavaScript errors:\n  ' + jsErrors.join('\n  '));
  console.error('chromium stderr (tail):\n' + chromiumLog.slice(-3000));
} finally {
  clearTimeout(watchdog);
  await send('Browser.close').catch(() => {});
  await new Promise((r) => { if (chromium.exitCode !== null) r(); else { chromium.once('exit', r); setTimeout(r, 3000); } });
  if (chromium.exitCode === null) chromium.kill('SIGKILL');
  rmSync(profile, { recursive: true, force: true });
}
console.log(exitCode === 0 ? 'viewer_browser: PASS' : `viewer_browser: FAIL (${failures} checks)`);
process.exit(exitCode);

// ---- PNG decoding (8-bit RGB / RGBA, what Chromium writes) -----------------------------
function decodePng(buf) {
  if (buf.readUInt32BE(0) !== 0x89504e47) throw new Error('not a PNG');
  let off = 8, width = 0, height = 0, colourType = 0, depth = 0;
  const idat = [];
  while (off < buf.length) {
    const len = buf.readUInt32BE(off);
    const type = buf.toString('latin1', off + 4, off + 8);
    const body = buf.subarray(off + 8, off + 8 + len);
    if (type === 'IHDR') {
      width = body.readUInt32BE(0); height = body.readUInt32BE(4); depth = body[8]; colourType = body[9];
    } else if (type === 'IDAT') idat.push(body);
    else if (type === 'IEND') break;
    off += 12 + len;
  }
  if (depth !== 8 || (colourType !== 2 && colourType !== 6)) throw new Error(`PNG depth ${depth} colour type ${colourType}`);
  const bpp = colourType === 6 ? 4 : 3;
  const raw = inflateSync(Buffer.concat(idat));
  const stride = width * bpp;
  const out = Buffer.alloc(height * stride);
  for (let y = 0; y < height; ++y) {
    const filter = raw[y * (stride + 1)];
    const line = raw.subarray(y * (stride + 1) + 1, (y + 1) * (stride + 1));
    for (let x = 0; x < stride; ++x) {
      const a = x >= bpp ? out[y * stride + x - bpp] : 0;
      const b = y > 0 ? out[(y - 1) * stride + x] : 0;
      const c = x >= bpp && y > 0 ? out[(y - 1) * stride + x - bpp] : 0;
      let v = line[x];
      if (filter === 1) v += a;
      else if (filter === 2) v += b;
      else if (filter === 3) v += (a + b) >> 1;
      else if (filter === 4) {
        const p = a + b - c, pa = Math.abs(p - a), pb = Math.abs(p - b), pc = Math.abs(p - c);
        v += pa <= pb && pa <= pc ? a : pb <= pc ? b : c;
      }
      out[y * stride + x] = v & 255;
    }
  }
  return { width, height, bpp, data: out };
}

// Share of the scene's pixels that differ from the background, and distinct colours.
function sceneStats(img, [left, top, w, h], bg) {
  let changed = 0, total = 0;
  const colours = new Set();
  for (let y = Math.max(top, 0); y < Math.min(top + h, img.height); ++y) {
    for (let x = Math.max(left, 0); x < Math.min(left + w, img.width); ++x) {
      const i = (y * img.width + x) * img.bpp;
      const r = img.data[i], g = img.data[i + 1], b = img.data[i + 2];
      ++total;
      if (Math.abs(r - bg[0]) + Math.abs(g - bg[1]) + Math.abs(b - bg[2]) > 24) ++changed;
      colours.add((r << 16) | (g << 8) | b);
    }
  }
  return { changed: total ? changed / total : 0, colours: colours.size };
}
