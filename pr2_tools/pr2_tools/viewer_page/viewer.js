"use strict";
// pr2_perception live view: the clouds drawn on a 2-D canvas with our own projection
// (an orbiting perspective camera and a z-buffer), so that no WebGL and nothing from the
// network is needed. Frames come from viewer.py over one WebSocket; see encode_frame there.

// Draw order: on equal depth the first layer drawn keeps the pixel, so the clusters'
// colours win over the same points in the objects cloud.
const DRAW_ORDER = ["clusters", "objects", "raw"];
const POINT_SIZE = { clusters: 2, objects: 2, raw: 1 };
const SHADE = { clusters: 1.0, objects: 1.0, raw: 0.55 };  // the raw cloud dimmed behind the rest
// The view fits the most interesting layer present: the objects are what a user watches.
const FIT_PRIORITY = ["objects", "clusters", "raw"];
const BACKGROUND = [21, 24, 28];
const NEAR = 0.05;  // metres: points closer to the eye than this are not drawn

const canvas = document.getElementById("scene");
const context = canvas.getContext("2d");
const state = {
  clouds: {},          // layer -> {n, xyz: Float32Array, rgb: Uint8Array}
  detections: [],
  frames: 0,
  view: null,          // {target: [x, y, z], distance, yaw, pitch}
  fittedTo: null,      // the layer the view was fitted to
  userMoved: false,    // once the user orbits, new data never moves the view
  dirty: true,
};
let image = null, pixels = null, depth = null;

function setText(id, text) { document.getElementById(id).textContent = text; }

function setStatus(name) {
  const element = document.getElementById("status");
  element.dataset.state = name;
  element.textContent = name;
}

// ---- the view ------------------------------------------------------------------------

// Robust bounds of a cloud from a sample of at most ~4000 points: the 2nd and 98th
// percentiles per axis, so stray noise points do not shrink everything else to a dot.
function robustBounds(cloud) {
  const step = Math.max(1, Math.floor(cloud.n / 4000));
  const axes = [[], [], []];
  for (let i = 0; i < cloud.n; i += step) {
    for (let a = 0; a < 3; a++) axes[a].push(cloud.xyz[3 * i + a]);
  }
  return axes.map((values) => {
    values.sort((p, q) => p - q);
    const low = values[Math.floor(0.02 * (values.length - 1))];
    const high = values[Math.ceil(0.98 * (values.length - 1))];
    return [low, high];
  });
}

function fitView(layer) {
  const cloud = state.clouds[layer];
  if (!cloud || cloud.n === 0) return;
  const bounds = robustBounds(cloud);
  const target = bounds.map(([low, high]) => 0.5 * (low + high));
  const radius = 0.5 * Math.hypot(...bounds.map(([low, high]) => high - low));
  // Looking from behind and above the robot (world x forward, z up), as its camera does.
  state.view = { target, distance: Math.max(3.0 * radius, 0.8), yaw: Math.PI, pitch: 0.6 };
  state.fittedTo = layer;
  state.dirty = true;
}

function maybeFit() {
  if (state.userMoved) return;
  const best = FIT_PRIORITY.find((layer) => state.clouds[layer] && state.clouds[layer].n > 0);
  if (best && (state.fittedTo === null ||
               FIT_PRIORITY.indexOf(best) < FIT_PRIORITY.indexOf(state.fittedTo))) {
    fitView(best);
  }
}

// The eye and its orthonormal basis: forward to the target, right, and up (z-up world).
function cameraBasis(view, width, height) {
  const { target, distance, yaw, pitch } = view;
  const eye = [target[0] + distance * Math.cos(pitch) * Math.cos(yaw),
               target[1] + distance * Math.cos(pitch) * Math.sin(yaw),
               target[2] + distance * Math.sin(pitch)];
  const forward = normalise([target[0] - eye[0], target[1] - eye[1], target[2] - eye[2]]);
  const right = normalise(cross(forward, [0, 0, 1]));
  const up = cross(right, forward);
  // A 60-degree vertical field of view.
  const focal = 0.5 * height / Math.tan(Math.PI / 6);
  return { eye, forward, right, up, focal, cx: 0.5 * width, cy: 0.5 * height };
}

function cross(a, b) {
  return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
}

function normalise(v) {
  const length = Math.hypot(v[0], v[1], v[2]) || 1;
  return [v[0] / length, v[1] / length, v[2] / length];
}

function project(camera, x, y, z) {
  const dx = x - camera.eye[0], dy = y - camera.eye[1], dz = z - camera.eye[2];
  const depthAlong = dx * camera.forward[0] + dy * camera.forward[1] + dz * camera.forward[2];
  if (depthAlong < NEAR) return null;
  const across = dx * camera.right[0] + dy * camera.right[1] + dz * camera.right[2];
  const upward = dx * camera.up[0] + dy * camera.up[1] + dz * camera.up[2];
  return [camera.cx + camera.focal * across / depthAlong,
          camera.cy - camera.focal * upward / depthAlong, depthAlong];
}

// ---- drawing -------------------------------------------------------------------------

function resize() {
  const width = Math.max(1, canvas.clientWidth), height = Math.max(1, canvas.clientHeight);
  if (canvas.width !== width || canvas.height !== height || image === null) {
    canvas.width = width;
    canvas.height = height;
    image = context.createImageData(width, height);
    pixels = new Uint32Array(image.data.buffer);
    depth = new Float32Array(width * height);
    state.dirty = true;
  }
}

// Pixels are RGBA bytes in memory, i.e. 0xAABBGGRR as a little-endian uint32.
function packColour(r, g, b) { return ((255 << 24) | (b << 16) | (g << 8) | r) >>> 0; }

function drawCloud(cloud, camera, size, shade) {
  const { n, xyz, rgb } = cloud;
  const width = canvas.width, height = canvas.height;
  const [ex, ey, ez] = camera.eye;
  const [f0, f1, f2] = camera.forward, [r0, r1, r2] = camera.right, [u0, u1, u2] = camera.up;
  const { focal, cx, cy } = camera;
  let drawn = 0;
  for (let i = 0; i < n; i++) {
    const dx = xyz[3 * i] - ex, dy = xyz[3 * i + 1] - ey, dz = xyz[3 * i + 2] - ez;
    const along = dx * f0 + dy * f1 + dz * f2;
    if (!(along >= NEAR)) continue;  // also drops NaN
    const sx = Math.floor(cx + focal * (dx * r0 + dy * r1 + dz * r2) / along);
    const sy = Math.floor(cy - focal * (dx * u0 + dy * u1 + dz * u2) / along);
    if (sx < 0 || sy < 0 || sx + size > width || sy + size > height) continue;
    const colour = packColour(rgb[3 * i] * shade, rgb[3 * i + 1] * shade, rgb[3 * i + 2] * shade);
    for (let row = 0; row < size; row++) {
      let index = (sy + row) * width + sx;
      for (let column = 0; column < size; column++, index++) {
        if (along < depth[index]) {
          depth[index] = along;
          pixels[index] = colour;
        }
      }
    }
    drawn++;
  }
  return drawn;
}

function drawLabels(camera) {
  context.font = "bold 13px system-ui, sans-serif";
  context.textBaseline = "bottom";
  for (const object of state.detections) {
    const at = project(camera, ...object.centroid);
    if (at === null) continue;
    const text = `${object.label} ${object.confidence.toFixed(2)}`;
    const width = context.measureText(text).width;
    const x = at[0] - width / 2, y = at[1] - 14;
    context.fillStyle = "rgba(0, 0, 0, 0.65)";
    context.fillRect(x - 4, y - 16, width + 8, 19);
    context.fillStyle = "#ffffff";
    context.fillText(text, x, y);
    context.beginPath();
    context.arc(at[0], at[1], 3, 0, 2 * Math.PI);
    context.fill();
  }
}

function render() {
  resize();
  pixels.fill(packColour(...BACKGROUND));
  depth.fill(Infinity);
  let drawn = 0;
  if (state.view) {
    const camera = cameraBasis(state.view, canvas.width, canvas.height);
    for (const layer of DRAW_ORDER) {
      const cloud = state.clouds[layer];
      if (cloud && document.getElementById(`show-${layer}`).checked) {
        drawn += drawCloud(cloud, camera, POINT_SIZE[layer], SHADE[layer]);
      }
    }
    context.putImageData(image, 0, 0);
    drawLabels(camera);
  } else {
    context.putImageData(image, 0, 0);
  }
  setText("points-drawn", drawn);
  state.dirty = false;
}

function tick() {
  if (state.dirty) render();
  requestAnimationFrame(tick);
}

// ---- frames from viewer.py -----------------------------------------------------------

let cameraUrl = null;

function onFrame(buffer) {
  const headerLength = new DataView(buffer).getUint32(0, true);
  const header = JSON.parse(new TextDecoder().decode(new Uint8Array(buffer, 4, headerLength)));
  const offset = 4 + headerLength;
  if (header.kind === "cloud") {
    const n = header.points;
    state.clouds[header.layer] = {
      n, xyz: new Float32Array(buffer, offset, 3 * n), rgb: new Uint8Array(buffer, offset + 12 * n, 3 * n),
    };
    setText(`count-${header.layer}`, n);
    if (header.layer === "raw") setText("stride-raw", header.stride > 1 ? `every ${header.stride}th` : "");
    maybeFit();
  } else if (header.kind === "detections") {
    state.detections = header.objects;
    const table = document.getElementById("labels");
    table.replaceChildren(...header.objects.map((object) => {
      const row = document.createElement("tr");
      row.className = "detection";
      for (const text of [object.label, object.confidence.toFixed(2)]) {
        const cell = document.createElement("td");
        cell.textContent = text;
        row.appendChild(cell);
      }
      row.lastChild.className = "n";
      return row;
    }));
  } else if (header.kind === "image") {
    if (cameraUrl) URL.revokeObjectURL(cameraUrl);
    cameraUrl = URL.createObjectURL(new Blob([new Uint8Array(buffer, offset)], { type: "image/jpeg" }));
    document.getElementById("camera").src = cameraUrl;
  }
  state.frames++;
  document.body.dataset.frames = state.frames;
  setText("frames", state.frames);
  setStatus("live");
  state.dirty = true;
}

function connect() {
  const socket = new WebSocket(`ws://${location.host}/stream`);
  socket.binaryType = "arraybuffer";
  socket.onopen = () => setStatus(state.frames ? "live" : "waiting");
  socket.onmessage = (event) => onFrame(event.data);
  // The viewer restarted or stopped: say so, and try again every second.
  socket.onclose = () => { setStatus("closed"); setTimeout(connect, 1000); };
}

// ---- orbiting with the mouse ---------------------------------------------------------

let drag = null;
canvas.addEventListener("mousedown", (event) => { drag = { x: event.clientX, y: event.clientY }; });
window.addEventListener("mouseup", () => { drag = null; });
window.addEventListener("mousemove", (event) => {
  if (!drag || !state.view) return;
  const dx = event.clientX - drag.x, dy = event.clientY - drag.y;
  drag = { x: event.clientX, y: event.clientY };
  const view = state.view;
  if (event.shiftKey) {
    const camera = cameraBasis(view, canvas.width, canvas.height);
    const metresPerPixel = view.distance / camera.focal;
    for (let a = 0; a < 3; a++) {
      view.target[a] += metresPerPixel * (-dx * camera.right[a] + dy * camera.up[a]);
    }
  } else {
    view.yaw -= 0.01 * dx;
    view.pitch = Math.min(1.55, Math.max(-1.55, view.pitch + 0.01 * dy));
  }
  state.userMoved = true;
  state.dirty = true;
});
canvas.addEventListener("wheel", (event) => {
  event.preventDefault();
  if (!state.view) return;
  state.view.distance *= Math.exp(0.001 * event.deltaY);
  state.userMoved = true;
  state.dirty = true;
}, { passive: false });
document.getElementById("reset-view").addEventListener("click", () => {
  state.userMoved = false;
  state.fittedTo = null;
  maybeFit();
});
for (const layer of DRAW_ORDER) {
  document.getElementById(`show-${layer}`).addEventListener("change", () => { state.dirty = true; });
}
window.addEventListener("resize", () => { state.dirty = true; });

connect();
requestAnimationFrame(tick);
