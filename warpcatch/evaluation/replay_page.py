# ruff: noqa: E501 - the page's script is kept as written, one statement a line
"""The self-contained replay page (:func:`warpcatch.evaluation.replay.write_html` fills in the data).

Our own small viewer on a 2-D canvas (no library, nothing fetched): each geom is a triangle mesh
built once from its primitive (box, sphere, capsule, cylinder, ellipsoid) or its mesh, placed
per step by the recorded position and rotation, flat-shaded and drawn far to near. The floor is a
grid at z = 0; the predicted trajectory is the blue line, the target the green dot, the object
red. ``#frame=K`` in the address opens step K (the tests take a screenshot that way).
"""

PAGE = r"""<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>warpcatch replay: __TITLE__</title>
<style>
body{margin:0;background:#1b1d22;color:#e8e8e8;font:14px system-ui,sans-serif}
#bar{padding:6px 10px;display:flex;gap:10px;align-items:center}
#t{flex:1} canvas{display:block;cursor:grab} #info{padding:0 10px 6px;white-space:pre}
</style></head><body>
<div id="bar"><button id="play">play</button><input id="t" type="range" min="0" value="0"><span id="clock"></span></div>
<canvas id="c"></canvas><div id="info"></div>
<script id="data" type="application/json">__DATA__</script>
<script>
"use strict";
const D = JSON.parse(document.getElementById("data").textContent);
const cv = document.getElementById("c"), ctx = cv.getContext("2d");
const slider = document.getElementById("t"), info = document.getElementById("info");
const clock = document.getElementById("clock"), playBtn = document.getElementById("play");
slider.max = D.frames.length - 1;
const cam = {az: -2.4, el: 0.35, dist: 2.4, at: [0.45, -0.3, 0.6]};
function sub(a, b) { return [a[0] - b[0], a[1] - b[1], a[2] - b[2]]; }
function dot(a, b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
function cross(a, b) { return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]; }
function norm(a) { const l = Math.hypot(a[0], a[1], a[2]) || 1; return [a[0] / l, a[1] / l, a[2] / l]; }
// unit meshes in the geom's frame: lists of triangles [[x,y,z] x 3]
function ring(n, r, z) { const out = []; for (let i = 0; i < n; i++) { const a = 2 * Math.PI * i / n; out.push([r * Math.cos(a), r * Math.sin(a), z]); } return out; }
function sphereTris(rx, ry, rz) {
  const T = [], nu = 14, nv = 8;
  const p = (i, j) => { const u = 2 * Math.PI * i / nu, v = Math.PI * j / nv;
    return [rx * Math.sin(v) * Math.cos(u), ry * Math.sin(v) * Math.sin(u), rz * Math.cos(v)]; };
  for (let i = 0; i < nu; i++) for (let j = 0; j < nv; j++) {
    T.push([p(i, j), p(i + 1, j), p(i + 1, j + 1)]); T.push([p(i, j), p(i + 1, j + 1), p(i, j + 1)]); }
  return T;
}
function cylTris(r, h, caps) {
  const T = [], n = 16, a = ring(n, r, -h), b = ring(n, r, h);
  for (let i = 0; i < n; i++) { const k = (i + 1) % n;
    T.push([a[i], a[k], b[k]]); T.push([a[i], b[k], b[i]]);
    if (caps) { T.push([[0, 0, -h], a[k], a[i]]); T.push([[0, 0, h], b[i], b[k]]); } }
  return T;
}
function boxTris(x, y, z) {
  const v = [[-x,-y,-z],[x,-y,-z],[x,y,-z],[-x,y,-z],[-x,-y,z],[x,-y,z],[x,y,z],[-x,y,z]];
  const f = [[0,2,1],[0,3,2],[4,5,6],[4,6,7],[0,1,5],[0,5,4],[1,2,6],[1,6,5],[2,3,7],[2,7,6],[3,0,4],[3,4,7]];
  return f.map(t => t.map(i => v[i]));
}
function meshTris(g) { const T = [], V = g.verts;
  for (let i = 0; i < g.faces.length; i += 3) T.push([0, 1, 2].map(k => { const j = 3 * g.faces[i + k]; return [V[j], V[j + 1], V[j + 2]]; }));
  return T; }
const shapes = D.geoms.map(g => { const s = g.size;
  if (g.kind === "box") return boxTris(s[0], s[1], s[2]);
  if (g.kind === "sphere") return sphereTris(s[0], s[0], s[0]);
  if (g.kind === "ellipsoid") return sphereTris(s[0], s[1], s[2]);
  if (g.kind === "cylinder") return cylTris(s[0], s[1], true);
  if (g.kind === "capsule") { const T = cylTris(s[0], s[1], false);
    for (const t of sphereTris(s[0], s[0], s[0])) T.push(t.map(p => [p[0], p[1], p[2] + (p[2] >= 0 ? s[1] : -s[1])]));
    return T; }
  return meshTris(g); });
const light = norm([0.4, -0.6, 0.8]);
function view() {
  const eye = [cam.at[0] + cam.dist * Math.cos(cam.el) * Math.cos(cam.az),
               cam.at[1] + cam.dist * Math.cos(cam.el) * Math.sin(cam.az), cam.at[2] + cam.dist * Math.sin(cam.el)];
  const fw = norm(sub(cam.at, eye)), rt = norm(cross(fw, [0, 0, 1])), up = cross(rt, fw);
  const f = 0.9 * Math.min(cv.width, cv.height);
  return p => { const d = sub(p, eye), z = dot(d, fw);
    return [cv.width / 2 + f * dot(d, rt) / z, cv.height / 2 - f * dot(d, up) / z, z]; };
}
function draw(k) {
  const F = D.frames[k], P = view(), tris = [];
  ctx.fillStyle = "#f2f2ee"; ctx.fillRect(0, 0, cv.width, cv.height);
  ctx.strokeStyle = "#c8c8c0"; ctx.lineWidth = 1;  // the floor: a 0.25 m grid
  for (let i = -8; i <= 16; i++) { const x = i * 0.25;
    for (const [a, b] of [[[x, -3, 0], [x, 3, 0]], [[-2, x - 1, 0], [4, x - 1, 0]]]) {
      const pa = P(a), pb = P(b); if (pa[2] > 0.05 && pb[2] > 0.05) { ctx.beginPath(); ctx.moveTo(pa[0], pa[1]); ctx.lineTo(pb[0], pb[1]); ctx.stroke(); } } }
  D.geoms.forEach((g, gi) => {
    const p = F.pos.slice(3 * gi, 3 * gi + 3), m = F.mat.slice(9 * gi, 9 * gi + 9);
    const W = q => [p[0] + m[0] * q[0] + m[1] * q[1] + m[2] * q[2], p[1] + m[3] * q[0] + m[4] * q[1] + m[5] * q[2],
                    p[2] + m[6] * q[0] + m[7] * q[1] + m[8] * q[2]];
    for (const t of shapes[gi]) { const w = t.map(W), s = w.map(P);
      if (s[0][2] < 0.05 || s[1][2] < 0.05 || s[2][2] < 0.05) continue;
      const n = norm(cross(sub(w[1], w[0]), sub(w[2], w[0]))), lit = 0.35 + 0.65 * Math.abs(dot(n, light));
      tris.push([(s[0][2] + s[1][2] + s[2][2]) / 3, s, g.rgb.map(c => Math.round(255 * c * lit))]); } });
  tris.sort((a, b) => b[0] - a[0]);
  for (const [, s, c] of tris) { ctx.fillStyle = ctx.strokeStyle = `rgb(${c[0]},${c[1]},${c[2]})`;
    ctx.beginPath(); ctx.moveTo(s[0][0], s[0][1]); ctx.lineTo(s[1][0], s[1][1]); ctx.lineTo(s[2][0], s[2][1]);
    ctx.closePath(); ctx.fill(); ctx.stroke(); }
  if (F.traj.length >= 6) { ctx.strokeStyle = "#1a73e8"; ctx.lineWidth = 3; ctx.beginPath();
    for (let i = 0; i < F.traj.length; i += 3) { const s = P(F.traj.slice(i, i + 3)); i ? ctx.lineTo(s[0], s[1]) : ctx.moveTo(s[0], s[1]); }
    ctx.stroke(); }
  if (F.target) { const s = P(F.target); ctx.fillStyle = "#12b83a"; ctx.beginPath(); ctx.arc(s[0], s[1], 7, 0, 2 * Math.PI); ctx.fill(); }
  const t = ((k + 1) * D.dt).toFixed(2), last = k === D.frames.length - 1;
  const phase = D.switch_step >= 0 && k >= D.switch_step ? "grasping (after the switch)" : "reaching";
  clock.textContent = `t = ${t} s  step ${k + 1}/${D.frames.length}`;
  info.textContent = `${D.object} - ${D.scenario} - seed ${D.seed} world ${D.world}\n` +
    `${last ? D.outcome : phase}   w_g = ${F.w_g.toFixed(2)}` +
    (D.switch_step >= 0 ? `   switch at t = ${((D.switch_step + 1) * D.dt).toFixed(2)} s` : "   no switch") +
    "\nblue: predicted trajectory, green: target, red: the object; drag to turn, wheel to zoom";
  document.body.dataset.frame = k; document.body.dataset.drawn = tris.length;
}
function resize() { cv.width = window.innerWidth; cv.height = Math.max(200, window.innerHeight - 90); draw(+slider.value); }
let timer = null;
playBtn.onclick = () => { if (timer) { clearInterval(timer); timer = null; playBtn.textContent = "play"; return; }
  playBtn.textContent = "pause";
  timer = setInterval(() => { slider.value = (+slider.value + 1) % D.frames.length; draw(+slider.value); }, 80); };
slider.oninput = () => draw(+slider.value);
let drag = null;
cv.onmousedown = e => { drag = [e.clientX, e.clientY]; };
window.onmouseup = () => { drag = null; };
window.onmousemove = e => { if (!drag) return; cam.az -= (e.clientX - drag[0]) * 0.01;
  cam.el = Math.max(-0.2, Math.min(1.5, cam.el + (e.clientY - drag[1]) * 0.01)); drag = [e.clientX, e.clientY]; draw(+slider.value); };
cv.onwheel = e => { e.preventDefault(); cam.dist = Math.max(0.4, Math.min(8, cam.dist * Math.exp(e.deltaY * 0.001))); draw(+slider.value); };
const m = /frame=(\d+)/.exec(location.hash);
slider.value = m ? Math.min(+m[1], D.frames.length - 1) : (D.switch_step >= 0 ? D.switch_step : 0);
window.onresize = resize; resize();
</script></body></html>
"""
