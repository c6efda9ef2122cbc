// The episode viewer's scripts (viz/report_viewer_js.h). Rules as report.js: every data string
// goes into the DOM through textContent or setAttribute, never innerHTML; nothing is loaded from
// outside the report folder.
#include "viz/report_viewer_js.h"

namespace idm::viz::report_js {

const char* const kDomJs =
    R"JS(// idm report: DOM helpers shared by every page's script (shipped; no external resources).
// Data strings go into the DOM through textContent or setAttribute only, never innerHTML.
(function () {
  'use strict';
  var SVGNS = 'http://www.w3.org/2000/svg';
  function el(tag, cls, text) {
    var e = document.createElement(tag);
    if (cls) e.className = cls;
    if (text !== undefined && text !== null) e.textContent = String(text);
    return e;
  }
  function svg(tag, attrs, text) {
    var e = document.createElementNS(SVGNS, tag);
    for (var k in attrs) {
      if (Object.prototype.hasOwnProperty.call(attrs, k)) e.setAttribute(k, String(attrs[k]));
    }
    if (text !== undefined) e.textContent = String(text);
    return e;
  }
  function fmt(v, d) { return (typeof v === 'number' && isFinite(v)) ? v.toFixed(d) : 'n/a'; }
  window.IdmDom = {el: el, svg: svg, fmt: fmt, SVGNS: SVGNS};
})();
)JS";

// Flags: window.IdmFlags over localStorage["idm-report-flags:" + key], a JSON array of
// {task, episode, frame (integer or null), note, created}. The export link is a Blob download of
// {"format": "idm-report-flags", "version": 1, "report": title, "flags": [...]}, the file
// `idm report --flags` reads.
const char* const kFlagsJs = R"JS(// idm report: flags (shipped script, no external resources).
(function () {
  'use strict';
  var memory = {};
  function storageKey(key) { return 'idm-report-flags:' + key; }
  function load(key) {
    try {
      var text = window.localStorage.getItem(storageKey(key));
      var list = text ? JSON.parse(text) : [];
      return Array.isArray(list) ? list : [];
    } catch (e) {
      return memory[key] || [];
    }
  }
  function save(key, list) {
    memory[key] = list;
    try { window.localStorage.setItem(storageKey(key), JSON.stringify(list)); return true; }
    catch (e) { return false; }
  }
  function add(key, flag) {
    var list = load(key);
    list.push({task: String(flag.task), episode: String(flag.episode),
               frame: (typeof flag.frame === 'number' && flag.frame >= 0) ? flag.frame : null,
               note: String(flag.note || ''), created: new Date().toISOString()});
    save(key, list);
    return list;
  }
  function remove(key, index) {
    var list = load(key);
    list.splice(index, 1);
    save(key, list);
    return list;
  }
  function exportText(key, title) {
    return JSON.stringify({format: 'idm-report-flags', version: 1, report: String(title),
                           flags: load(key)}, null, 1);
  }
  var lastUrl = null;
  // Points the <a> at a Blob of the export (download = idm-report-flags.json).
  function updateLink(a, key, title) {
    if (!a) return;
    if (lastUrl) URL.revokeObjectURL(lastUrl);
    lastUrl = URL.createObjectURL(new Blob([exportText(key, title)], {type: 'application/json'}));
    a.setAttribute('href', lastUrl);
    a.setAttribute('download', 'idm-report-flags.json');
    a.textContent = 'export flags (' + load(key).length + ')';
  }
  window.IdmFlags = {load: load, save: save, add: add, remove: remove, exportText: exportText,
                     updateLink: updateLink};
})();
)JS";

const char* const kViewerJs =
    R"JS(// idm report: episode page (shipped script; three.js from the report folder when present).
(function () {
  'use strict';
  var SVGNS = window.IdmDom.SVGNS, el = window.IdmDom.el, svg = window.IdmDom.svg,
      fmt = window.IdmDom.fmt;
  function f32(b64) {
    if (!b64) return null;
    var bin = atob(b64), n = bin.length, u8 = new Uint8Array(n);
    for (var i = 0; i < n; ++i) u8[i] = bin.charCodeAt(i);
    return new Float32Array(u8.buffer);
  }

  var data = JSON.parse(document.getElementById('episode-data').textContent);
  var T = data.frames, D = data.action_dim, fps = data.fps > 0 ? data.fps : 15;
  var gt = f32(data.gt), occ = f32(data.occupancy), arms = f32(data.arm_occupancy);
  var orient = f32(data.orientation);
  var A = data.dfa_angles_deg.length;
  var series = data.series.map(function (s) {
    return {method: s.method, pred: f32(s.pred), dfa: f32(s.dfa), posesB64: s.poses,
            poses: null, metrics: s.metrics};
  });
  var methods = data.methods;
  var state = {frame: 0, series: 0};
  var cursors = [];     // {line, x0, x1}
  var listeners = [];   // called with the frame on every change
  var video = document.getElementById('video');

  // ---- hash: #frame=N&method=M (M = method index of the report) ----
  function parseHash() {
    var out = {};
    location.hash.replace(/^#/, '').split('&').forEach(function (kv) {
      var i = kv.indexOf('=');
      if (i > 0) out[kv.slice(0, i)] = kv.slice(i + 1);
    });
    return out;
  }
  var h = parseHash();
  var want = parseInt(h.method, 10);
  series.forEach(function (s, i) { if (s.method === want) state.series = i; });
  if (!(want >= 0) && data.video_method >= 0) {
    series.forEach(function (s, i) { if (s.method === data.video_method) state.series = i; });
  }
  var startFrame = parseInt(h.frame, 10);
  if (!(startFrame >= 0 && startFrame < T)) startFrame = 0;

  // ---- frame / time ----
  function frameOfTime(t) { return Math.max(0, Math.min(T - 1, Math.floor(t * fps + 1e-3))); }
  function setFrame(f) {
    f = Math.max(0, Math.min(T - 1, f | 0));
    state.frame = f;
    cursors.forEach(function (c) {
      var x = c.x0 + (c.x1 - c.x0) * (T > 1 ? f / (T - 1) : 0);
      c.line.setAttribute('x1', x.toFixed(1));
      c.line.setAttribute('x2', x.toFixed(1));
    });
    listeners.forEach(function (fn) { fn(f); });
  }
  function seek(f) {
    f = Math.max(0, Math.min(T - 1, f | 0));
    if (video && video.getAttribute('src')) {
      try { video.currentTime = (f + 0.5) / fps; } catch (e) { /* not seekable yet */ }
    }
    setFrame(f);
  }
  if (video) {
    var tick = function () {
      setFrame(frameOfTime(video.currentTime));
      if (!video.paused && !video.ended) window.requestAnimationFrame(tick);
    };
    video.addEventListener('play', function () { window.requestAnimationFrame(tick); });
    video.addEventListener('timeupdate', function () { setFrame(frameOfTime(video.currentTime)); });
    video.addEventListener('seeked', function () { setFrame(frameOfTime(video.currentTime)); });
    video.addEventListener('loadedmetadata', function () {
      if (state.frame > 0) video.currentTime = (state.frame + 0.5) / fps;
    });
  }

  // ---- plots ----
  var BUCKET_FILL = {1: '#e3e3e3', 2: '#f4c7c7'};
  function plot(title, opts) {
    var w = opts.w || 286, hgt = opts.h || 110, left = 36, right = 4, top = 14, bottom = 14;
    var s = svg('svg', {width: w, height: hgt, 'class': 'plot ' + (opts.cls || '')});
    s.appendChild(svg('text', {x: left, y: 10, 'font-size': 9}, title));
    var x0 = left, x1 = w - right, y0 = top, y1 = hgt - bottom;
    function px(f) { return x0 + (x1 - x0) * (T > 1 ? f / (T - 1) : 0); }
    // truncation spans
    var f = 0;
    while (f < T) {
      var b = data.bucket[f], g = f;
      while (g + 1 < T && data.bucket[g + 1] === b) ++g;
      if (BUCKET_FILL[b]) {
        var xa = px(f - 0.5 < 0 ? 0 : f - 0.5), xb = px(g + 0.5 > T - 1 ? T - 1 : g + 0.5);
        s.appendChild(svg('rect', {x: xa.toFixed(1), y: y0, width: Math.max(0.5, xb - xa).toFixed(1),
                                   height: y1 - y0, fill: BUCKET_FILL[b], 'class': 'span-' + b}));
      }
      f = g + 1;
    }
    s.appendChild(svg('rect', {x: x0, y: y0, width: x1 - x0, height: y1 - y0, fill: 'none',
                               stroke: '#999', 'stroke-width': 0.5}));
    var lo = opts.lo, hi = opts.hi;
    if (lo === undefined) {
      lo = Infinity; hi = -Infinity;
      opts.lines.forEach(function (l) {
        for (var t = 0; t < T; ++t) {
          var v = l.get(t);
          if (isFinite(v)) { if (v < lo) lo = v; if (v > hi) hi = v; }
        }
      });
      if (!(hi > lo)) { lo = isFinite(lo) ? lo - 0.5 : 0; hi = lo + 1; }
      var m = 0.05 * (hi - lo); lo -= m; hi += m;
    }
    function py(v) { return y1 - (y1 - y0) * (v - lo) / (hi - lo); }
    s.appendChild(svg('text', {x: 2, y: y0 + 7, 'font-size': 8}, fmt(hi, 2)));
    s.appendChild(svg('text', {x: 2, y: y1, 'font-size': 8}, fmt(lo, 2)));
    (opts.hlines || []).forEach(function (hl) {
      s.appendChild(svg('line', {x1: x0, x2: x1, y1: py(hl.v).toFixed(1), y2: py(hl.v).toFixed(1),
                                 stroke: hl.color, 'stroke-dasharray': '3,2', 'stroke-width': 0.8}));
    });
    opts.lines.forEach(function (l) {
      var d = '', pen = false;
      for (var t = 0; t < T; ++t) {
        var v = l.get(t);
        if (!isFinite(v)) { pen = false; continue; }
        d += (pen ? 'L' : 'M') + px(t).toFixed(1) + ' ' + py(v).toFixed(1);
        pen = true;
      }
      if (d) {
        s.appendChild(svg('path', {d: d, fill: 'none', stroke: l.color, 'stroke-width': l.width || 1,
                                   'class': l.cls || 'series'}));
      }
    });
    var cur = svg('line', {x1: x0, x2: x0, y1: y0, y2: y1, stroke: '#000', 'stroke-width': 1,
                           'class': 'cursor'});
    s.appendChild(cur);
    cursors.push({line: cur, x0: x0, x1: x1});
    s.addEventListener('click', function (ev) {
      var r = s.getBoundingClientRect();
      var fx = (ev.clientX - r.left - x0) / (x1 - x0);
      seek(Math.round(fx * (T - 1)));
    });
    return s;
  }

  function heatmap(title, values, cols, color, labels) {
    var w = 286, rowH = 9, left = 36, top = 14;
    var s = svg('svg', {width: w, height: top + rowH * cols + 4, 'class': 'plot heat'});
    s.appendChild(svg('text', {x: left, y: 10, 'font-size': 9}, title));
    var x0 = left, x1 = w - 4, cw = (x1 - x0) / Math.max(1, T);
    for (var k = 0; k < cols; ++k) {
      s.appendChild(svg('text', {x: 2, y: top + rowH * k + 7, 'font-size': 7}, labels[k]));
      for (var t = 0; t < T; ++t) {
        var v = values ? values[t * cols + k] : NaN;
        if (!isFinite(v) || v <= 0.01) continue;
        s.appendChild(svg('rect', {x: (x0 + cw * t).toFixed(1), y: top + rowH * k,
                                   width: Math.max(0.6, cw).toFixed(2), height: rowH - 1, fill: color,
                                   'fill-opacity': Math.min(1, v).toFixed(2)}));
      }
    }
    var cur = svg('line', {x1: x0, x2: x0, y1: top, y2: top + rowH * cols, stroke: '#000',
                           'stroke-width': 1, 'class': 'cursor'});
    s.appendChild(cur);
    cursors.push({line: cur, x0: x0 + cw / 2, x1: x1 - cw / 2});
    s.addEventListener('click', function (ev) {
      var r = s.getBoundingClientRect();
      seek(Math.floor((ev.clientX - r.left - x0) / cw));
    });
    return s;
  }

  function legend(box) {
    var lg = el('div', 'legend');
    function item(name, color) {
      var sp = el('span');
      var sv = svg('svg', {width: 14, height: 6});
      sv.appendChild(svg('rect', {x: 0, y: 1, width: 14, height: 4, fill: color}));
      sp.appendChild(sv);
      sp.appendChild(document.createTextNode(' ' + name));
      lg.appendChild(sp);
    }
    item('ground truth', '#000000');
    series.forEach(function (s) { item(methods[s.method].name, methods[s.method].color); });
    item('heavy', BUCKET_FILL[1]);
    item('absent (an arm outside)', BUCKET_FILL[2]);
    box.appendChild(lg);
  }

  function drawTrajectories() {
    var box = document.getElementById('trajectories');
    while (box.firstChild) box.removeChild(box.firstChild);
    legend(box);
    var grid = el('div', 'plots');
    for (var d = 0; d < D; ++d) {
      (function (d) {
        var lines = [{get: function (t) { return gt ? gt[t * D + d] : NaN; }, color: '#000',
                      width: 1.4, cls: 'gt'}];
        series.forEach(function (s, i) {
          lines.push({get: function (t) { return s.pred[t * D + d]; },
                      color: methods[s.method].color, width: i === state.series ? 1.8 : 0.9,
                      cls: 'pred'});
        });
        var name = data.action_names[d] || ('dim ' + d);
        grid.appendChild(plot(name, {lines: lines, w: 286, h: 110, cls: 'traj'}));
      })(d);
    }
    box.appendChild(grid);
  }

  function drawSignals() {
    var box = document.getElementById('signals');
    while (box.firstChild) box.removeChild(box.firstChild);
    var grid = el('div', 'plots');
    var lines = [{get: function (t) { return occ ? occ[t] : NaN; }, color: '#000', width: 1.2}];
    if (arms) {
      lines.push({get: function (t) { return arms[2 * t]; }, color: '#1f77b4'});
      lines.push({get: function (t) { return arms[2 * t + 1]; }, color: '#ff7f0e'});
    }
    grid.appendChild(plot(arms ? 'occupancy: both (black), left (blue), right (orange)'
                               : 'occupancy (per-arm unknown)',
                          {lines: lines, lo: 0, hi: 1, cls: 'occ',
                           hlines: [{v: data.heavy_threshold, color: '#d62728'}]}));
    var labels = data.dfa_angles_deg.map(function (a) { return fmt(a, 0) + '\u00b0'; });
    var s = series[state.series];
    if (A > 0) {
      grid.appendChild(heatmap('DFA weights w_t: ' + methods[s.method].name,
                               s.dfa, A, '#1f77b4', labels));
      grid.appendChild(heatmap('mask link orientation', orient, A, '#ff7f0e', labels));
    }
    box.appendChild(grid);
    if (A === 0) box.appendChild(el('p', 'note', 'No method has DFA weights.'));
  }

  function redrawPlots() {
    cursors = [];
    drawTrajectories();
    drawSignals();
    setFrame(state.frame);
  }

  // ---- per-frame readout ----
  var readout = document.getElementById('readout');
  listeners.push(function (f) {
    if (!readout) return;
    var b = {'-1': 'unknown', '0': 'light', '1': 'heavy', '2': 'absent'}[String(data.bucket[f])];
    var s = series[state.series];
    var l1 = 0, ok = gt && isFinite(gt[f * D]) && isFinite(s.pred[f * D]);
    if (ok) for (var d = 0; d < D; ++d) l1 += Math.abs(s.pred[f * D + d] - gt[f * D + d]);
    readout.textContent = 'frame ' + f + ' / ' + (T - 1) + '  t = ' + fmt(f / fps, 2) + ' s  ' +
        'occupancy ' + (occ ? fmt(100 * occ[f], 1) + '%' : 'n/a') + ' (' + b + ')' +
        (data.corrupted[f] ? ', corrupted mask' : '') + '  L1 of ' + methods[s.method].name +
        ': ' + (ok ? fmt(l1, 3) : 'n/a');
  });

  // ---- method selector ----
  var sel = document.getElementById('method');
  if (sel) {
    series.forEach(function (s, i) {
      var o = el('option', null, methods[s.method].name);
      o.value = String(i);
      sel.appendChild(o);
    });
    sel.value = String(state.series);
    sel.addEventListener('change', function () {
      state.series = parseInt(sel.value, 10) || 0;
      redrawPlots();
      if (view) view.pose(state.frame);
    });
  }
  var step = function (id, delta) {
    var b = document.getElementById(id);
    if (b) b.addEventListener('click', function () { if (video) video.pause(); seek(state.frame + delta); });
  };
  step('prev', -1);
  step('next', 1);

  // ---- 3D view (three.js) ----
  var view = null;
  function setup3d() {
    var canvas = document.getElementById('three-view');
    var note = document.getElementById('three-note');
    if (!canvas) return null;
    if (typeof THREE === 'undefined' || !window.IDM_ROBOT || !data.gt_poses) {
      if (note) note.textContent = 'No 3D view (three.js or the robot meshes are not in the report).';
      return null;
    }
    var renderer;
    try {
      renderer = new THREE.WebGLRenderer({canvas: canvas, antialias: true,
                                          preserveDrawingBuffer: true});
    } catch (e) {
      if (note) note.textContent = 'No 3D view: WebGL is not available (' + e.message + ').';
      return null;
    }
    renderer.setPixelRatio(window.devicePixelRatio || 1);
    renderer.setSize(canvas.clientWidth || 384, canvas.clientHeight || 384, false);
    renderer.setClearColor(0xffffff, 1);
    var scene = new THREE.Scene();
    var cam = new THREE.PerspectiveCamera(40, 1, 0.01, 50);
    cam.up.set(0, 0, 1);
    scene.add(new THREE.AmbientLight(0xffffff, 0.55));
    var sun = new THREE.DirectionalLight(0xffffff, 0.6);
    sun.position.set(1, -1, 2);
    scene.add(sun);
    var robot = window.IDM_ROBOT;
    var geoms = robot.meshes.map(function (m) {
      var g = new THREE.BufferGeometry();
      var v = f32(m.v);
      g.setAttribute('position', new THREE.BufferAttribute(v, 3));
      var bin = atob(m.i), u8 = new Uint8Array(bin.length);
      for (var i = 0; i < bin.length; ++i) u8[i] = bin.charCodeAt(i);
      g.setIndex(new THREE.BufferAttribute(new Uint32Array(u8.buffer), 1));
      g.computeVertexNormals();
      return g;
    });
    function material(color, opacity) {
      return new THREE.MeshLambertMaterial({color: color, transparent: opacity < 1,
                                            opacity: opacity, side: THREE.DoubleSide});
    }
    var grey = material(0xb0b0b0, 1), green = material(0x2ca02c, 0.55), red = material(0xd62728, 0.9);
    function place(obj, p, k) {
      obj.quaternion.set(p[k], p[k + 1], p[k + 2], p[k + 3]);
      obj.position.set(p[k + 4], p[k + 5], p[k + 6]);
    }
    robot.fixed.forEach(function (part) {
      var mesh = new THREE.Mesh(geoms[part.mesh], grey);
      place(mesh, part.pose, 0);
      scene.add(mesh);
    });
    var gtPoses = f32(data.gt_poses), P = robot.moving.length;
    var gtMeshes = [], predMeshes = [];
    robot.moving.forEach(function (part) {
      var a = new THREE.Mesh(geoms[part.mesh], green);
      var b = new THREE.Mesh(geoms[part.mesh], red);
      a.renderOrder = 1;
      scene.add(b);
      scene.add(a);
      gtMeshes.push(a);
      predMeshes.push(b);
    });
    // camera frustum: apex + 4 image corners at 0.25 m depth
    var frustum = null, camPoses = f32(data.camera_poses);
    if (camPoses && data.camera) {
      var c = data.camera, z = 0.25, pts = [];
      var corners = [[0, 0], [c.width, 0], [c.width, c.height], [0, c.height]].map(function (uv) {
        return new THREE.Vector3((uv[0] - c.cx) / c.fx * z, (uv[1] - c.cy) / c.fy * z, z);
      });
      var o = new THREE.Vector3(0, 0, 0);
      for (var i = 0; i < 4; ++i) { pts.push(o, corners[i], corners[i], corners[(i + 1) % 4]); }
      var fg = new THREE.BufferGeometry().setFromPoints(pts);
      frustum = new THREE.LineSegments(fg, new THREE.LineBasicMaterial({color: 0x1f4fbf}));
      scene.add(frustum);
    }
    var boxGt = document.getElementById('show-gt'), boxPred = document.getElementById('show-pred');
    [boxGt, boxPred].forEach(function (b) {
      if (b) b.addEventListener('change', function () { pose(state.frame); draw(); });
    });
    function pose(f) {
      var cur = series[state.series];
      if (!cur.poses && cur.posesB64) cur.poses = f32(cur.posesB64);  // decoded when first shown
      var sp = cur.poses;
      for (var k = 0; k < P; ++k) {
        var at = (f * P + k) * 7;
        var showGt = !boxGt || boxGt.checked, showPred = !boxPred || boxPred.checked;
        if (gtPoses && isFinite(gtPoses[at])) { place(gtMeshes[k], gtPoses, at); gtMeshes[k].visible = showGt; }
        else gtMeshes[k].visible = false;
        if (sp && isFinite(sp[at])) { place(predMeshes[k], sp, at); predMeshes[k].visible = showPred; }
        else predMeshes[k].visible = false;
      }
      if (frustum) place(frustum, camPoses, f * 7);
    }
    // view: look at the robot's box at frame 0
    pose(0);
    var box = new THREE.Box3();
    gtMeshes.forEach(function (m) { box.expandByObject(m); });
    robot.fixed.length && scene.children.forEach(function (m) { if (m.isMesh) box.expandByObject(m); });
    var centre = box.getCenter(new THREE.Vector3()), size = box.getSize(new THREE.Vector3()).length();
    if (!isFinite(size) || size <= 0) { size = 1; centre.set(0, 0, 0); }
    cam.position.set(centre.x + 1.1 * size, centre.y - 1.1 * size, centre.z + 0.7 * size);
    cam.lookAt(centre);
    var draw = function () { renderer.render(scene, cam); };
    if (THREE.OrbitControls) {
      var controls = new THREE.OrbitControls(cam, canvas);
      controls.target.copy(centre);
      controls.update();
      controls.addEventListener('change', draw);
    } else {
      // minimal orbit (z up): drag rotates about the centre, the wheel zooms
      var off = cam.position.clone().sub(centre);
      var radius = off.length(), azim = Math.atan2(off.y, off.x);
      var polar = Math.acos(Math.max(-1, Math.min(1, off.z / radius)));
      var drag = null;
      var update = function () {
        cam.position.set(centre.x + radius * Math.sin(polar) * Math.cos(azim),
                         centre.y + radius * Math.sin(polar) * Math.sin(azim),
                         centre.z + radius * Math.cos(polar));
        cam.lookAt(centre);
        draw();
      };
      canvas.addEventListener('mousedown', function (e) { drag = [e.clientX, e.clientY]; });
      window.addEventListener('mouseup', function () { drag = null; });
      window.addEventListener('mousemove', function (e) {
        if (!drag) return;
        azim -= 0.01 * (e.clientX - drag[0]);
        polar = Math.max(0.05, Math.min(Math.PI - 0.05, polar - 0.01 * (e.clientY - drag[1])));
        drag = [e.clientX, e.clientY];
        update();
      });
      canvas.addEventListener('wheel', function (e) {
        e.preventDefault();
        radius *= e.deltaY > 0 ? 1.1 : 0.9;
        update();
      }, {passive: false});
    }
    return {pose: function (f) { pose(f); draw(); }, draw: draw, canvas: canvas};
  }
  // The 3D view is set up after the plots are drawn (WebGL start-up and shader compilation are
  // the slowest part of the page), so the page is usable before it.
  var threeDone = false;
  function start3d() {
    try {
      view = setup3d();
    } catch (e) {
      var n3 = document.getElementById('three-note');
      if (n3) n3.textContent = 'No 3D view: ' + e.message;
      view = null;
    }
    if (view) {
      listeners.push(function (f) { view.pose(f); });
      view.pose(state.frame);
    }
    threeDone = true;
  }

  // ---- flags ----
  var flagKey = data.flags_key;
  var flagsList = document.getElementById('flags');
  var exportLink = document.getElementById('flags-export');
  function showFlags() {
    if (!window.IdmFlags || !flagsList) return;
    while (flagsList.firstChild) flagsList.removeChild(flagsList.firstChild);
    IdmFlags.load(flagKey).forEach(function (fl, i) {
      if (fl.task !== data.task || fl.episode !== data.episode) return;
      var li = el('li', 'flag');
      li.setAttribute('data-frame', fl.frame === null ? '' : String(fl.frame));
      var label = fl.frame === null ? 'episode' : 'frame ' + fl.frame;
      if (fl.frame !== null) {
        var a = el('a', null, label);
        a.setAttribute('href', '#frame=' + fl.frame);
        a.addEventListener('click', function (e) { e.preventDefault(); seek(fl.frame); });
        li.appendChild(a);
      } else {
        li.appendChild(el('b', null, label));
      }
      li.appendChild(document.createTextNode(': ' + fl.note + ' '));
      var rm = el('button', null, 'remove');
      rm.addEventListener('click', function () { IdmFlags.remove(flagKey, i); showFlags(); });
      li.appendChild(rm);
      flagsList.appendChild(li);
    });
    IdmFlags.updateLink(exportLink, flagKey, data.title);
  }
  function flag(frame) {
    var note = document.getElementById('flag-note');
    IdmFlags.add(flagKey, {task: data.task, episode: data.episode, frame: frame,
                           note: note ? note.value : ''});
    if (note) note.value = '';
    showFlags();
  }
  var bf = document.getElementById('flag-frame'), be = document.getElementById('flag-episode');
  if (bf) bf.addEventListener('click', function () { flag(state.frame); });
  if (be) be.addEventListener('click', function () { flag(null); });
  showFlags();

  redrawPlots();
  seek(startFrame);
  window.setTimeout(start3d, 0);
  // For tests and the console: the page's state.
  window.idmViewer = {
    frame: function () { return state.frame; },
    seek: seek,
    cursorX: function () { return cursors.length ? parseFloat(cursors[0].line.getAttribute('x1')) : NaN; },
    has3d: function () { return view !== null; },
    done3d: function () { return threeDone; },
    draw3d: function () { if (view) view.pose(state.frame); },
    flag: flag
  };
})();
)JS";

const char* const kEpisodesJs =
    R"JS(// idm report: episode index (shipped script). State in the URL hash:
// episodes.html#task=...&method=...&occ=all|light|heavy|absent&min=0.5&sort=l1&dir=desc
(function () {
  'use strict';
  var DEFAULTS = {task: '', method: '', occ: 'all', min: '', sort: 'l1', dir: 'desc'};
  var el = window.IdmDom.el, fmt = window.IdmDom.fmt;
  var data = JSON.parse(document.getElementById('episodes-data').textContent);
  var rows = data.rows, methods = data.methods, state = {};
  function parseHash() {
    var s = {};
    for (var k in DEFAULTS) s[k] = DEFAULTS[k];
    location.hash.replace(/^#/, '').split('&').forEach(function (kv) {
      var i = kv.indexOf('=');
      if (i <= 0) return;
      try {
        var key = decodeURIComponent(kv.slice(0, i)), val = decodeURIComponent(kv.slice(i + 1));
        if (Object.prototype.hasOwnProperty.call(DEFAULTS, key)) s[key] = val;
      } catch (e) { /* ignore a malformed pair */ }
    });
    return s;
  }
  function writeHash() {
    var parts = [];
    for (var k in DEFAULTS) {
      if (state[k] !== DEFAULTS[k]) parts.push(encodeURIComponent(k) + '=' + encodeURIComponent(state[k]));
    }
    var h = parts.length ? '#' + parts.join('&') : '';
    if (h !== location.hash && !(h === '' && location.hash === '#')) location.hash = h;
  }
  function bucket(r) { return r.metrics[state.occ] || r.metrics.all; }
  function methodName(r) { return methods[r.method] ? methods[r.method].name : String(r.method); }
  function matches(r) {
    if (state.task !== '' && r.task !== state.task) return false;
    if (state.method !== '' && methodName(r) !== state.method) return false;
    var b = bucket(r);
    if (state.occ !== 'all' && !(b.known && b.frames > 0)) return false;
    var min = parseFloat(state.min);
    if (isFinite(min) && !(b.l1 >= min)) return false;
    return true;
  }
  var KEYS = {
    task: function (r) { return r.task; },
    episode: function (r) { return r.episode; },
    method: methodName,
    frames: function (r) { return r.frames; },
    light: function (r) { return r.light_share; },
    heavy: function (r) { return r.heavy_share; },
    absent: function (r) { return r.absent_share; },
    acc: function (r) { return bucket(r).frames ? bucket(r).acc : -1; },
    l1: function (r) { return bucket(r).frames ? bucket(r).l1 : -1; },
    max: function (r) { return r.metrics.max_l1; }
  };
  function compare(a, b) {
    var f = KEYS[state.sort] || KEYS.l1, va = f(a), vb = f(b);
    var r = (typeof va === 'number' && typeof vb === 'number') ? va - vb : String(va).localeCompare(String(vb));
    if (r === 0) r = a.index - b.index;
    return state.dir === 'asc' ? r : -r;
  }
  function row(r) {
    var tr = el('tr', 'episode-row');
    tr.setAttribute('data-task', r.task);
    tr.setAttribute('data-method', String(r.method));
    tr.setAttribute('data-l1', String(bucket(r).l1));
    function cell(text, cls) { var td = el('td', cls, text); tr.appendChild(td); return td; }
    cell(r.task);
    var a = el('a', null, r.episode);
    a.setAttribute('href', r.page + '#method=' + r.method);
    cell('').appendChild(a);
    cell(methodName(r));
    cell(r.frames, 'num');
    cell(fmt(100 * r.light_share, 0) + '%', 'num');
    cell(fmt(100 * r.heavy_share, 0) + '%', 'num');
    cell(r.absent_known ? fmt(100 * r.absent_share, 0) + '%' : 'n/a', 'num');
    var b = bucket(r);
    cell(b.known && b.frames ? b.frames : 'n/a', 'num');
    cell(b.known && b.frames ? fmt(b.acc, 3) : 'n/a', 'num');
    cell(b.known && b.frames ? fmt(b.l1, 3) : 'n/a', 'num');
    var mx = cell('', 'num');
    if (r.metrics.max_l1_frame >= 0) {
      var m = el('a', null, fmt(r.metrics.max_l1, 3) + ' @' + r.metrics.max_l1_frame);
      m.setAttribute('href', r.page + '#frame=' + r.metrics.max_l1_frame + '&method=' + r.method);
      mx.appendChild(m);
    } else {
      mx.textContent = 'n/a';
    }
    return tr;
  }
  function fill(id, values, label) {
    var sel = document.getElementById(id);
    var all = el('option', null, label);
    all.value = '';
    sel.appendChild(all);
    values.forEach(function (v) { var o = el('option', null, v); o.value = v; sel.appendChild(o); });
    sel.addEventListener('change', function () { state[sel.getAttribute('data-key')] = sel.value; writeHash(); });
  }
  var tasks = {};
  rows.forEach(function (r, i) { r.index = i; tasks['k' + r.task] = r.task; });
  fill('e-task', Object.keys(tasks).map(function (k) { return tasks[k]; }).sort(), 'all tasks');
  fill('e-method', methods.map(function (m) { return m.name; }), 'all methods');
  var occSel = document.getElementById('e-occ');
  occSel.addEventListener('change', function () { state.occ = occSel.value; writeHash(); });
  var minIn = document.getElementById('e-min');
  minIn.addEventListener('change', function () { state.min = minIn.value; writeHash(); });
  Array.prototype.forEach.call(document.querySelectorAll('#episodes-table th[data-sort]'), function (th) {
    th.classList.add('sortable');
    th.addEventListener('click', function () {
      var key = th.getAttribute('data-sort');
      if (state.sort === key) state.dir = state.dir === 'asc' ? 'desc' : 'asc';
      else { state.sort = key; state.dir = (key === 'task' || key === 'episode' || key === 'method') ? 'asc' : 'desc'; }
      writeHash();
    });
  });
  function render() {
    state = parseHash();
    document.getElementById('e-task').value = state.task;
    document.getElementById('e-method').value = state.method;
    occSel.value = state.occ;
    minIn.value = state.min;
    var shown = rows.filter(matches).sort(compare);
    var body = document.getElementById('episodes-body');
    while (body.firstChild) body.removeChild(body.firstChild);
    shown.forEach(function (r) { body.appendChild(row(r)); });
    document.getElementById('e-status').textContent = 'showing ' + shown.length + ' of ' + rows.length + ' rows';
    Array.prototype.forEach.call(document.querySelectorAll('#episodes-table th[data-sort]'), function (th) {
      th.classList.remove('sorted-asc', 'sorted-desc');
      if (th.getAttribute('data-sort') === state.sort) th.classList.add(state.dir === 'asc' ? 'sorted-asc' : 'sorted-desc');
    });
  }
  // flags of this report, with the export link
  function showFlags() {
    var list = document.getElementById('flags');
    if (!window.IdmFlags || !list) return;
    while (list.firstChild) list.removeChild(list.firstChild);
    var pages = {};
    rows.forEach(function (r) { pages[r.task + '\u0000' + r.episode] = r.page; });
    IdmFlags.load(data.flags_key).forEach(function (fl) {
      var li = el('li', 'flag');
      var page = pages[fl.task + '\u0000' + fl.episode];
      var label = fl.task + ' / ' + fl.episode + (fl.frame === null ? '' : ' frame ' + fl.frame);
      if (page) {
        var a = el('a', null, label);
        a.setAttribute('href', page + (fl.frame === null ? '' : '#frame=' + fl.frame));
        li.appendChild(a);
      } else {
        li.appendChild(el('span', null, label));
      }
      li.appendChild(document.createTextNode(': ' + fl.note));
      list.appendChild(li);
    });
    IdmFlags.updateLink(document.getElementById('flags-export'), data.flags_key, data.title);
  }
  window.addEventListener('hashchange', render);
  render();
  showFlags();
})();
)JS";

}  // namespace idm::viz::report_js
