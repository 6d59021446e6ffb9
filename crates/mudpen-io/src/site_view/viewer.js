// The site scene viewer: WebGL 1, no library. It reads the scene (site frame: north, east,
// depth below datum positive down, metres) and the view constants from the page's JSON
// blocks, draws meshes with Lambert shading, the bore as a coloured tube, markers as spheres
// with labels, a legend and an N/E/Down triad. When the first frame is drawn, body's
// data-status is "ok:<triangles drawn>"; on any error it is "error:<message>", shown too.
// body's data-frames counts the frames drawn.
"use strict";

var FOV = 45 * Math.PI / 180;
var LIGHT = normalize([0.35, 0.55, 0.76]);

function fail(message) {
  document.body.setAttribute("data-status", "error:" + message);
  var box = document.getElementById("error");
  box.textContent = "The 3D view failed: " + message;
  box.style.display = "block";
}

window.addEventListener("error", function (e) { fail(e.message); });

// ---- vectors and matrices (column-major 4x4, as WebGL takes them) ----

function sub(a, b) { return [a[0] - b[0], a[1] - b[1], a[2] - b[2]]; }
function add(a, b) { return [a[0] + b[0], a[1] + b[1], a[2] + b[2]]; }
function scale(a, s) { return [a[0] * s, a[1] * s, a[2] * s]; }
function dot(a, b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
function cross(a, b) {
  return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
}
function norm(a) { return Math.sqrt(dot(a, a)); }
function normalize(a) { var l = norm(a); return l > 0 ? scale(a, 1 / l) : a; }

// The site frame (north, east, down) to the Y-up GL frame, relative to origin o:
// x = east, y = up = -down, z = south = -north (geometry.rs: site_to_gl).
function siteToGl(p, o) { return [p[1] - o[1], -(p[2] - o[2]), -(p[0] - o[0])]; }

function perspective(fovy, aspect, near, far) {
  var f = 1 / Math.tan(fovy / 2), nf = 1 / (near - far);
  return [f / aspect, 0, 0, 0, 0, f, 0, 0, 0, 0, (far + near) * nf, -1,
    0, 0, 2 * far * near * nf, 0];
}

function ortho(h) {
  return [1 / h, 0, 0, 0, 0, 1 / h, 0, 0, 0, 0, -1 / h, 0, 0, 0, 0, 1];
}

// The view matrix of a camera at eye looking at target, y up.
function lookAt(eye, target) {
  var z = normalize(sub(eye, target));
  var x = normalize(cross([0, 1, 0], z));
  var y = cross(z, x);
  return [x[0], y[0], z[0], 0, x[1], y[1], z[1], 0, x[2], y[2], z[2], 0,
    -dot(x, eye), -dot(y, eye), -dot(z, eye), 1];
}

function multiply(a, b) {
  var out = new Array(16);
  for (var c = 0; c < 4; c++) {
    for (var r = 0; r < 4; r++) {
      var s = 0;
      for (var k = 0; k < 4; k++) s += a[k * 4 + r] * b[c * 4 + k];
      out[c * 4 + r] = s;
    }
  }
  return out;
}

function project(m, p) {
  var x = m[0] * p[0] + m[4] * p[1] + m[8] * p[2] + m[12];
  var y = m[1] * p[0] + m[5] * p[1] + m[9] * p[2] + m[13];
  var w = m[3] * p[0] + m[7] * p[1] + m[11] * p[2] + m[15];
  return w > 0 ? [x / w, y / w] : null;
}

function rotationOf(view) {
  return [view[0], view[1], view[2], view[4], view[5], view[6], view[8], view[9], view[10]];
}

// ---- colour ----

// The colour of value v under a colour map (scene.rs: ColourMap::colour), 0-255 RGBA.
function mapColour(map, v) {
  var s = map.stops;
  for (var i = 0; i + 1 < s.length; i++) {
    if (v < s[i + 1].value) {
      if (v <= s[i].value) return rgba(s[i].colour);
      var t = (v - s[i].value) / (s[i + 1].value - s[i].value);
      var a = rgba(s[i].colour), b = rgba(s[i + 1].colour);
      return a.map(function (c, k) { return Math.round(c + t * (b[k] - c)); });
    }
  }
  return rgba(s[s.length - 1].colour);
}

function rgba(c) { return [c.r, c.g, c.b, c.a]; }
function css(c) { return "rgba(" + c[0] + "," + c[1] + "," + c[2] + "," + c[3] / 255 + ")"; }
function unit(c) { return c.map(function (x) { return x / 255; }); }

// ---- geometry (the same shapes as geometry.rs) ----

function faceNormals(v, tris) {
  return tris.map(function (t) {
    var a = v[t[0]];
    return cross(sub(v[t[1]], a), sub(v[t[2]], a));
  });
}

// Three vertices per triangle, each corner's normal the area-weighted mean of the faces at
// that vertex within the crease angle of this face.
function shaded(v, tris, creaseDeg) {
  var faces = faceNormals(v, tris), units = faces.map(normalize);
  var around = v.map(function () { return []; });
  tris.forEach(function (t, f) { t.forEach(function (i) { around[i].push(f); }); });
  var cosCrease = Math.cos(creaseDeg * Math.PI / 180), pos = [], nor = [];
  tris.forEach(function (t, f) {
    t.forEach(function (i) {
      var n = [0, 0, 0];
      around[i].forEach(function (g) {
        if (dot(units[g], units[f]) >= cosCrease) n = add(n, faces[g]);
      });
      n = norm(n) > 0 ? normalize(n) : units[f];
      pos.push(v[i][0], v[i][1], v[i][2]);
      nor.push(n[0], n[1], n[2]);
    });
  });
  return { pos: pos, nor: nor, col: null };
}

function tangents(p) {
  var last = [1, 0, 0];
  return p.map(function (_, i) {
    var d = sub(p[Math.min(i + 1, p.length - 1)], p[Math.max(i - 1, 0)]);
    if (norm(d) > 1e-12) last = normalize(d);
    return last;
  });
}

// A tube of radius r round the points with colours[i] at points[i], framed by parallel
// transport; open ends, (n - 1) * sides * 2 triangles.
function tube(points, colours, r, sides) {
  var ts = tangents(points), normal = cross(ts[0], [0, 1, 0]);
  if (norm(normal) < 1e-6) normal = cross(ts[0], [1, 0, 0]);
  var ring = [], out = { pos: [], nor: [], col: [] };
  points.forEach(function (p, i) {
    var t = ts[i];
    normal = sub(normal, scale(t, dot(normal, t)));
    normal = norm(normal) > 1e-12 ? normalize(normal) : normalize(cross(t, [0, 0, 1]));
    var bi = cross(t, normal);
    for (var j = 0; j < sides; j++) {
      var a = 2 * Math.PI * j / sides;
      var n = add(scale(normal, Math.cos(a)), scale(bi, Math.sin(a)));
      ring.push({ p: add(p, scale(n, r)), n: n, c: colours[i] });
    }
  });
  for (var i = 0; i + 1 < points.length; i++) {
    for (var j = 0; j < sides; j++) {
      var k = (j + 1) % sides, q = [i * sides + j, (i + 1) * sides + j, (i + 1) * sides + k,
        i * sides + k];
      [q[0], q[1], q[2], q[0], q[2], q[3]].forEach(function (v) { emit(out, ring[v]); });
    }
  }
  return out;
}

function emit(out, v) {
  out.pos.push(v.p[0], v.p[1], v.p[2]);
  out.nor.push(v.n[0], v.n[1], v.n[2]);
  if (v.c) out.col.push(v.c[0], v.c[1], v.c[2], v.c[3]);
}

// A sphere of radius r at the origin: rings * segments * 2 triangles.
function sphere(r, rings, segs) {
  var grid = [], out = { pos: [], nor: [], col: null };
  for (var i = 0; i <= rings; i++) {
    var polar = Math.PI * i / rings;
    for (var s = 0; s <= segs; s++) {
      var az = 2 * Math.PI * s / segs;
      var n = [Math.sin(polar) * Math.cos(az), Math.cos(polar), -Math.sin(polar) * Math.sin(az)];
      grid.push({ p: scale(n, r), n: n });
    }
  }
  for (var a = 0; a < rings; a++) {
    for (var b = 0; b < segs; b++) {
      var p = a * (segs + 1) + b, q = p + segs + 1;
      [p, q, q + 1, p, q + 1, p + 1].forEach(function (v) { emit(out, grid[v]); });
    }
  }
  return out;
}

// ---- GL ----

var VERTEX_SHADER = [
  "attribute vec3 aPos; attribute vec3 aNor; attribute vec4 aCol;",
  "uniform mat4 uMvp; uniform mat3 uRot; uniform vec3 uOffset;",
  "varying vec3 vNor; varying vec4 vCol;",
  "void main() {",
  "  gl_Position = uMvp * vec4(aPos + uOffset, 1.0);",
  "  vNor = uRot * aNor; vCol = aCol;",
  "}"].join("\n");

var FRAGMENT_SHADER = [
  "precision mediump float;",
  "varying vec3 vNor; varying vec4 vCol;",
  "uniform vec4 uCol; uniform vec3 uLight; uniform float uFlat;",
  "void main() {",
  "  float d = abs(dot(normalize(vNor), uLight));",
  "  vec4 c = vCol * uCol;",
  "  float shade = mix(0.45 + 0.55 * d, 1.0, uFlat);",
  "  gl_FragColor = vec4(c.rgb * shade, c.a);",
  "}"].join("\n");

function compile(gl, type, source) {
  var s = gl.createShader(type);
  gl.shaderSource(s, source);
  gl.compileShader(s);
  if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) throw new Error(gl.getShaderInfoLog(s));
  return s;
}

function program(gl) {
  var p = gl.createProgram();
  gl.attachShader(p, compile(gl, gl.VERTEX_SHADER, VERTEX_SHADER));
  gl.attachShader(p, compile(gl, gl.FRAGMENT_SHADER, FRAGMENT_SHADER));
  gl.linkProgram(p);
  if (!gl.getProgramParameter(p, gl.LINK_STATUS)) throw new Error(gl.getProgramInfoLog(p));
  var loc = {};
  ["aPos", "aNor", "aCol"].forEach(function (n) { loc[n] = gl.getAttribLocation(p, n); });
  ["uMvp", "uRot", "uOffset", "uCol", "uLight", "uFlat"].forEach(function (n) {
    loc[n] = gl.getUniformLocation(p, n);
  });
  return { p: p, loc: loc };
}

function buffer(gl, data) {
  var b = gl.createBuffer();
  gl.bindBuffer(gl.ARRAY_BUFFER, b);
  gl.bufferData(gl.ARRAY_BUFFER, new Float32Array(data), gl.STATIC_DRAW);
  return b;
}

// Uploads a shape; an item is drawn with colour (0-1 RGBA) at offset.
function upload(gl, shape) {
  return {
    pos: buffer(gl, shape.pos), nor: buffer(gl, shape.nor),
    col: shape.col ? buffer(gl, shape.col) : null, count: shape.pos.length / 3
  };
}

function attribute(gl, location, buf, size) {
  gl.bindBuffer(gl.ARRAY_BUFFER, buf);
  gl.enableVertexAttribArray(location);
  gl.vertexAttribPointer(location, size, gl.FLOAT, false, 0, 0);
}

function drawItem(gl, prog, item, mode) {
  var l = prog.loc, g = item.geom;
  attribute(gl, l.aPos, g.pos, 3);
  attribute(gl, l.aNor, g.nor, 3);
  if (g.col) {
    attribute(gl, l.aCol, g.col, 4);
  } else {
    gl.disableVertexAttribArray(l.aCol);
    gl.vertexAttrib4f(l.aCol, 1, 1, 1, 1);
  }
  gl.uniform4fv(l.uCol, item.colour);
  gl.uniform3fv(l.uOffset, item.offset || [0, 0, 0]);
  gl.drawArrays(mode, 0, g.count);
  return mode === gl.TRIANGLES ? g.count / 3 : 0;
}

// ---- the scene ----

// The drawables: {geom, colour, offset, translucent, name}. The origin is subtracted in
// double precision, before the Float32Array, so far-off site coordinates keep their detail.
function buildItems(gl, scene, view, box) {
  var items = [], o = box.origin;
  scene.meshes.forEach(function (m) {
    var v = m.vertices.map(function (p) { return siteToGl(p, o); });
    var c = rgba(m.colour);
    items.push({ geom: upload(gl, shaded(v, m.triangles, view.crease_angle_deg)),
      colour: unit(c), translucent: c[3] < 255, name: m.name });
  });
  scene.lines.forEach(function (l) {
    var p = l.points.map(function (q) { return siteToGl(q, o); });
    var c = l.values.map(function (v) { return unit(mapColour(l.colour_map, v)); });
    var shape = tube(p, c, view.tube_radius_fraction * box.size, view.tube_sides);
    items.push({ geom: upload(gl, shape), colour: [1, 1, 1, 1], translucent: false, name: l.name });
  });
  var ball = upload(gl, sphere(view.sphere_radius_fraction * box.size, view.sphere_rings,
    view.sphere_segments));
  scene.markers.forEach(function (m) {
    items.push({ geom: ball, colour: unit(rgba(m.colour)), offset: siteToGl(m.position, o),
      translucent: m.colour.a < 255, name: m.name });
  });
  return items;
}

// ---- the camera ----

function homeCamera(box) {
  return { yaw: -0.5, pitch: -0.2, dist: 1.0 * box.size, target: [0, 0, 0], size: box.size };
}

function eyeOf(cam) {
  var c = Math.cos(cam.pitch);
  return add(cam.target, scale([c * Math.sin(cam.yaw), Math.sin(cam.pitch), c * Math.cos(cam.yaw)], cam.dist));
}

function matrices(cam, aspect) {
  var view = lookAt(eyeOf(cam), cam.target);
  var proj = perspective(FOV, aspect, cam.dist / 200, cam.dist + 4 * cam.size);
  return { view: view, mvp: multiply(proj, view), rot: rotationOf(view) };
}

// ---- drawing ----

function drawScene(app, m) {
  var gl = app.gl, l = app.prog.loc, tris = 0;
  gl.uniformMatrix4fv(l.uMvp, false, m.mvp);
  gl.uniformMatrix3fv(l.uRot, false, m.rot);
  gl.uniform1f(l.uFlat, 0);
  gl.disable(gl.BLEND);
  gl.depthMask(true);
  app.items.forEach(function (it) { if (!it.translucent) tris += drawItem(gl, app.prog, it, gl.TRIANGLES); });
  gl.enable(gl.BLEND);
  gl.blendFunc(gl.SRC_ALPHA, gl.ONE_MINUS_SRC_ALPHA);
  gl.depthMask(false);
  app.items.forEach(function (it) { if (it.translucent) tris += drawItem(gl, app.prog, it, gl.TRIANGLES); });
  gl.depthMask(true);
  gl.disable(gl.BLEND);
  return tris;
}

var AXES = [
  { label: "N", dir: [0, 0, -1], colour: [0.85, 0.1, 0.1, 1] },
  { label: "E", dir: [1, 0, 0], colour: [0.1, 0.6, 0.1, 1] },
  { label: "Down", dir: [0, -1, 0], colour: [0.1, 0.25, 0.85, 1] }
];

// The N/E/Down triad in the lower left corner, turned with the camera.
function drawTriad(app, m, px) {
  var gl = app.gl, l = app.prog.loc, mvp = multiply(ortho(1.3), m.view.slice(0, 12).concat([0, 0, 0, 1]));
  gl.viewport(0, 0, px, px);
  gl.clear(gl.DEPTH_BUFFER_BIT);
  gl.uniformMatrix4fv(l.uMvp, false, mvp);
  gl.uniform1f(l.uFlat, 1);
  AXES.forEach(function (a, i) {
    drawItem(gl, app.prog, { geom: app.axes[i], colour: a.colour }, gl.LINES);
  });
  return mvp;
}

function placeTriadLabels(app, mvp, css) {
  AXES.forEach(function (a, i) {
    var s = project(mvp, scale(a.dir, 1.15));
    app.axisLabels[i].style.left = ((s[0] + 1) / 2 * css) + "px";
    app.axisLabels[i].style.top = (window.innerHeight - (s[1] + 1) / 2 * css) + "px";
  });
}

function placeMarkerLabels(app, m) {
  var w = window.innerWidth, h = window.innerHeight;
  app.markerLabels.forEach(function (lab) {
    var s = project(m.mvp, lab.at);
    lab.el.style.display = s ? "block" : "none";
    if (s) { lab.el.style.left = ((s[0] + 1) / 2 * w) + "px"; lab.el.style.top = ((1 - s[1]) / 2 * h) + "px"; }
  });
}

function draw(app) {
  var gl = app.gl, canvas = gl.canvas, dpr = window.devicePixelRatio || 1;
  var w = Math.round(window.innerWidth * dpr), h = Math.round(window.innerHeight * dpr);
  if (canvas.width !== w || canvas.height !== h) { canvas.width = w; canvas.height = h; }
  gl.viewport(0, 0, canvas.width, canvas.height);
  gl.clearColor(0.933, 0.945, 0.957, 1);
  gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
  var m = matrices(app.cam, canvas.width / canvas.height);
  var tris = drawScene(app, m);
  placeMarkerLabels(app, m);
  placeTriadLabels(app, drawTriad(app, m, Math.round(110 * dpr)), 110);
  app.frames += 1;
  document.body.setAttribute("data-frames", app.frames);
  return tris;
}

function redraw(app) {
  if (app.pending) return;
  app.pending = true;
  requestAnimationFrame(function () { app.pending = false; draw(app); });
}

// ---- controls ----

function orbitOrPan(app, e, dx, dy) {
  var cam = app.cam;
  if (e.buttons === 2 || e.shiftKey) {
    var m = lookAt(eyeOf(cam), cam.target), perPx = 2 * cam.dist * Math.tan(FOV / 2) / window.innerHeight;
    var right = [m[0], m[4], m[8]], up = [m[1], m[5], m[9]];
    cam.target = add(cam.target, add(scale(right, -dx * perPx), scale(up, dy * perPx)));
  } else {
    cam.yaw -= dx * 0.008;
    cam.pitch = Math.max(-1.55, Math.min(1.55, cam.pitch + dy * 0.008));
  }
}

// Pointer events: mouse, pen and one finger alike (touch-action: none on the canvas).
function bindControls(app, box) {
  var canvas = app.gl.canvas, last = null;
  canvas.addEventListener("contextmenu", function (e) { e.preventDefault(); });
  canvas.addEventListener("pointerdown", function (e) {
    last = [e.clientX, e.clientY];
    if (canvas.setPointerCapture && e.pointerId !== undefined) {
      try { canvas.setPointerCapture(e.pointerId); } catch (err) { /* a synthetic pointer */ }
    }
  });
  window.addEventListener("pointerup", function () { last = null; });
  window.addEventListener("pointercancel", function () { last = null; });
  window.addEventListener("pointermove", function (e) {
    if (!last) return;
    orbitOrPan(app, e, e.clientX - last[0], e.clientY - last[1]);
    last = [e.clientX, e.clientY];
    redraw(app);
  });
  canvas.addEventListener("wheel", function (e) {
    e.preventDefault();
    var cam = app.cam;
    cam.dist = Math.max(0.02 * cam.size, Math.min(20 * cam.size, cam.dist * Math.exp(e.deltaY * 0.001)));
    redraw(app);
  }, { passive: false });
  window.addEventListener("resize", function () { redraw(app); });
  document.getElementById("reset").addEventListener("click", function () { app.cam = homeCamera(box); redraw(app); });
}

// ---- panels ----

function element(tag, cls, text) {
  var e = document.createElement(tag);
  if (cls) e.className = cls;
  if (text !== undefined) e.textContent = text;
  return e;
}

function fixed(x) { return (Math.abs(x) >= 1000 ? x.toFixed(1) : x.toFixed(2)); }

function buildInfo(scene, box, tris) {
  var info = document.getElementById("info"), o = box.origin;
  info.appendChild(element("h1", null, scene.title));
  info.appendChild(element("p", null, "Site frame: north, east, depth below datum (down), in " + scene.units + "."));
  info.appendChild(element("p", null, "Centre (N, E, depth): " + o.map(fixed).join(", ") + " " + scene.units));
  info.appendChild(element("p", null, scene.meshes.length + " mesh(es), " + scene.lines.length +
    " line(s), " + scene.markers.length + " marker(s), " + tris + " triangles drawn."));
  info.appendChild(element("p", "hint", "Drag: turn. Wheel: zoom. Right-drag or shift-drag: pan."));
  var reset = element("button", null, "Reset view");
  reset.id = "reset";
  info.appendChild(reset);
}

function legend(line) {
  var map = line.colour_map, s = map.stops, lo = s[0].value, hi = s[s.length - 1].value;
  var at = function (v) { return hi > lo ? 100 * (v - lo) / (hi - lo) : 50; };
  var box = element("div", "legend"), bar = element("div", "bar"), ticks = element("div", "ticks");
  bar.style.background = "linear-gradient(to top, " + s.map(function (st) {
    return css(rgba(st.colour)) + " " + at(st.value).toFixed(2) + "%";
  }).join(", ") + ")";
  s.forEach(function (st, i) {
    if (i > 0 && st.value === s[i - 1].value) return;
    var t = element("div", "tick", "\u2014 " + st.value.toPrecision(3));
    t.style.bottom = at(st.value) + "%";
    ticks.appendChild(t);
  });
  var wrap = element("div");
  wrap.appendChild(element("div", "title", line.name + ": " + map.label));
  box.appendChild(bar);
  box.appendChild(ticks);
  wrap.appendChild(box);
  return wrap;
}

function buildOverlay(app, scene, box) {
  var overlay = document.getElementById("overlay"), legends = document.getElementById("legends");
  scene.lines.forEach(function (l) { legends.appendChild(legend(l)); });
  if (!scene.lines.length) legends.style.display = "none";
  app.markerLabels = scene.markers.map(function (m) {
    var el = element("div", "label", m.label);
    el.style.borderColor = css([m.colour.r, m.colour.g, m.colour.b, 255]);
    overlay.appendChild(el);
    return { el: el, at: siteToGl(m.position, box.origin) };
  });
  app.axisLabels = AXES.map(function (a) {
    var el = element("div", "axis", a.label);
    el.style.color = css(a.colour.map(function (c) { return Math.round(255 * c); }));
    overlay.appendChild(el);
    return el;
  });
}

// ---- start ----

function axisGeometry(gl) {
  return AXES.map(function (a) {
    return upload(gl, { pos: [0, 0, 0].concat(a.dir), nor: [0, 1, 0, 0, 1, 0], col: null });
  });
}

function start() {
  var scene = JSON.parse(document.getElementById("scene-data").textContent);
  var view = JSON.parse(document.getElementById("view-data").textContent);
  var canvas = document.getElementById("view");
  var gl = canvas.getContext("webgl", { alpha: false, antialias: true, preserveDrawingBuffer: true });
  if (!gl) throw new Error("this browser has no WebGL");
  gl.enable(gl.DEPTH_TEST);
  var box = { origin: view.origin, size: view.size }, prog = program(gl);
  gl.useProgram(prog.p);
  gl.uniform3fv(prog.loc.uLight, LIGHT);
  var app = { gl: gl, prog: prog, cam: homeCamera(box), pending: false, frames: 0, axes: axisGeometry(gl) };
  app.items = buildItems(gl, scene, view, box);
  buildOverlay(app, scene, box);
  var tris = draw(app);
  buildInfo(scene, box, tris);
  bindControls(app, box);
  document.body.setAttribute("data-status", "ok:" + tris);
}

try { start(); } catch (e) { fail(e && e.message ? e.message : String(e)); }
