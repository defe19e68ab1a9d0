// treemesh viewer: reads the scene JSON embedded in the page (<script id="treemesh-data">)
// and shows each mesh / point cloud in its own canvas with one shared orbit camera.
// Bundled with three.js r111 (Debian's libjs-three) into dist/treemesh-viewer.js by
// scripts/build-web.sh.
import * as THREE from 'three';
import { OrbitControls } from 'three/examples/jsm/controls/OrbitControls.js';

const BACKGROUND = 0xf4f5f7;
// r111 shades in whatever space its colors are given and writes the result unencoded. The
// page is lit as three.js >= r155 lights it (the look the viewer was designed with): sRGB
// colors made linear, physically based light units, sRGB-like output (gamma 2.2). The
// background is a clear color, written as it is.
function linearColor(hex) { return new THREE.Color(hex).convertSRGBToLinear(); }
const report = { errors: [], canvases: [] };

function recordError(message) {
  report.errors.push(String(message));
  publishReport();
}
window.addEventListener('error', (e) => recordError(e.message || e));
window.addEventListener('unhandledrejection', (e) => recordError(e.reason));
const consoleError = console.error.bind(console);
console.error = (...args) => { recordError(args.join(' ')); consoleError(...args); };

// The page's self-check, read by the headless Chromium test: non-background pixel counts
// per canvas and any error seen.
function publishReport() {
  const el = document.getElementById('render-report');
  if (el) el.textContent = JSON.stringify(report);
  document.body.dataset.renderStatus = report.errors.length ? 'error' : (report.canvases.length ? 'ok' : 'pending');
}

function fmt(v, digits = 4) {
  if (typeof v !== 'number') return String(v);
  return Number.isInteger(v) ? String(v) : v.toFixed(digits);
}

// One panel: a mesh (flat shaded, back faces orange, flipped faces red) or a point cloud.
function buildObject(panel) {
  const group = new THREE.Group();
  let wire = null;
  if (panel.kind === 'points') {
    const g = new THREE.BufferGeometry();
    g.setAttribute('position', new THREE.Float32BufferAttribute(panel.points, 3));
    group.add(new THREE.Points(g, new THREE.PointsMaterial({ color: linearColor(0x2b5fad), size: 0.006 })));
    return { group, wire };
  }
  const pos = panel.positions, faces = panel.faces;
  const flipped = new Set(panel.flipped || []);
  const nf = faces.length / 3;
  const p = new Float32Array(nf * 9), c = new Float32Array(nf * 9);
  const base = linearColor(0x9aafd7), bad = linearColor(0xd62828);
  for (let f = 0; f < nf; ++f) {
    const col = flipped.has(f) ? bad : base;
    for (let k = 0; k < 3; ++k) {
      const v = faces[3 * f + k];
      for (let d = 0; d < 3; ++d) p[9 * f + 3 * k + d] = pos[3 * v + d];
      c[9 * f + 3 * k] = col.r; c[9 * f + 3 * k + 1] = col.g; c[9 * f + 3 * k + 2] = col.b;
    }
  }
  const g = new THREE.BufferGeometry();
  g.setAttribute('position', new THREE.BufferAttribute(p, 3));
  g.setAttribute('color', new THREE.BufferAttribute(c, 3));
  g.computeVertexNormals();
  group.add(new THREE.Mesh(g, new THREE.MeshLambertMaterial({ vertexColors: true, side: THREE.FrontSide })));
  group.add(new THREE.Mesh(g, new THREE.MeshLambertMaterial({ color: linearColor(0xeb8c3c), side: THREE.BackSide })));
  wire = new THREE.LineSegments(new THREE.WireframeGeometry(g),
    new THREE.LineBasicMaterial({ color: linearColor(0x283040), transparent: true, opacity: 0.55 }));
  group.add(wire);
  return { group, wire };
}

// The legend as DOM nodes with textContent: names come from file names and files, and
// may hold markup (a file named `m<img src=x onerror=...>.obj`); nothing is parsed as HTML.
function fillLegend(legend, panel) {
  const name = document.createElement('div');
  name.className = 'name';
  name.textContent = String(panel.name);
  const table = document.createElement('table');
  for (const [k, v] of Object.entries(panel.legend || {})) {
    const tr = document.createElement('tr');
    for (const text of [k, fmt(v)]) {
      const td = document.createElement('td');
      td.textContent = String(text);
      tr.append(td);
    }
    table.append(tr);
  }
  legend.append(name, table);
}

function main() {
  const data = JSON.parse(document.getElementById('treemesh-data').textContent);
  document.getElementById('title').textContent = data.title || 'treemesh view';
  const host = document.getElementById('panels');
  const camera = new THREE.PerspectiveCamera(35, 1, 0.01, 100);
  camera.up.set(0, 0, 1);  // z is up in treemesh
  camera.position.set(1.1, -1.7, 0.95);
  const views = [];
  for (const panel of data.panels) {
    const cell = document.createElement('div');
    cell.className = 'panel';
    const canvas = document.createElement('canvas');
    const legend = document.createElement('div');
    legend.className = 'legend';
    fillLegend(legend, panel);
    cell.append(canvas, legend);
    host.append(cell);
    const renderer = new THREE.WebGLRenderer({ canvas, antialias: true, preserveDrawingBuffer: true });
    renderer.setPixelRatio(1);
    renderer.physicallyCorrectLights = true;
    renderer.gammaOutput = true;
    renderer.gammaFactor = 2.2;
    const scene = new THREE.Scene();
    scene.background = new THREE.Color(BACKGROUND);
    scene.add(new THREE.AmbientLight(0xffffff, 0.9));
    // r111's Lambert material multiplies direct light by pi (r155+ does not): 1.6 / pi here
    // is r155+'s 1.6
    const sun = new THREE.DirectionalLight(0xffffff, 1.6 / Math.PI);
    sun.position.set(0.6, -1.0, 1.4);
    scene.add(sun);
    const { group, wire } = buildObject(panel);
    scene.add(group);
    const controls = new OrbitControls(camera, canvas);
    views.push({ canvas, renderer, scene, controls, wire });
  }
  const renderAll = () => {
    for (const v of views) {
      const w = v.canvas.clientWidth, h = v.canvas.clientHeight;
      if (v.canvas.width !== w || v.canvas.height !== h) v.renderer.setSize(w, h, false);
      camera.aspect = w / Math.max(h, 1);
      camera.updateProjectionMatrix();
      v.renderer.render(v.scene, camera);
    }
  };
  // Every canvas drives the same camera, so all views stay in sync.
  for (const v of views) v.controls.addEventListener('change', () => {
    for (const o of views) if (o !== v) o.controls.update();
    renderAll();
  });
  const wireToggle = document.getElementById('wireframe');
  wireToggle.addEventListener('change', () => {
    for (const v of views) if (v.wire) v.wire.visible = wireToggle.checked;
    renderAll();
  });
  window.addEventListener('resize', renderAll);
  renderAll();
  report.canvases = views.map((v) => {
    const gl = v.renderer.getContext();
    const w = gl.drawingBufferWidth, h = gl.drawingBufferHeight;
    const px = new Uint8Array(4 * w * h);
    gl.readPixels(0, 0, w, h, gl.RGBA, gl.UNSIGNED_BYTE, px);
    // Compare in sRGB bytes: the canvas holds sRGB output.
    const br = (BACKGROUND >> 16) & 255, bgG = (BACKGROUND >> 8) & 255, bb = BACKGROUND & 255;
    let drawn = 0;
    for (let i = 0; i < px.length; i += 4)
      if (Math.abs(px[i] - br) + Math.abs(px[i + 1] - bgG) + Math.abs(px[i + 2] - bb) > 24) ++drawn;
    return { width: w, height: h, drawn };
  });
  publishReport();
}

try {
  main();
} catch (e) {
  recordError(e && e.stack ? e.stack : e);
}
