// surfmap report: the interactive 3D view of the surfel map (WebGL 1, no library), the page's
// controls, and the self-check that a headless browser test reads from #selfcheck.
// Frames: positions in metres in the map frame (URDF root link, z up); the orbit turns about z.
(function () {
  'use strict';
  var R = window.__report;
  var tStart = performance.now();
  var check = { errors: R.errors, webgl: false, canvas_pixels_drawn: 0, canvas_pixels: 0 };
  function writeCheck() {
    check.console_errors = R.errors.length;
    document.getElementById('selfcheck').textContent = JSON.stringify(check);
  }
  R.update = writeCheck;

  // ---- the area table, as the page shows it (exact values from data-value) ----
  function readTable() {
    var rows = [];
    document.querySelectorAll('#area-table tbody tr').forEach(function (tr) {
      var row = { class: tr.getAttribute('data-class') };
      tr.querySelectorAll('td[data-key]').forEach(function (td) {
        row[td.getAttribute('data-key')] = parseFloat(td.getAttribute('data-value'));
      });
      rows.push(row);
    });
    check.table = rows;
    var tot = document.querySelector('#area-table tfoot td[data-key="observed_area_m2"]');
    check.observed_area_m2 = tot ? parseFloat(tot.getAttribute('data-value')) : null;
  }

  // ---- data ----
  var meta = JSON.parse(document.getElementById('report-meta').textContent);
  function bytes(id) {
    var s = document.getElementById(id).textContent;
    var bin = atob(s);
    var n = bin.length, out = new Uint8Array(n);
    for (var i = 0; i < n; i++) out[i] = bin.charCodeAt(i);
    return out.buffer;
  }
  var N = meta.count, K = meta.class_count, M = meta.reflectance_names.length;
  var pos = new Float32Array(bytes('pts-position'));
  var nrm = new Int8Array(bytes('pts-normal'));
  var cls = new Uint8Array(bytes('pts-class'));
  var conf = new Uint16Array(bytes('pts-confidence'));
  var post = new Uint16Array(bytes('pts-posteriors'));
  var obs = new Uint32Array(bytes('pts-observations'));
  var refl = new Float32Array(bytes('pts-reflectance'));
  check.decode_ms = performance.now() - tStart;
  if (pos.length !== 3 * N || nrm.length !== 3 * N || cls.length !== N || conf.length !== N ||
      post.length !== K * N || obs.length !== N || refl.length !== M * N) {
    throw new Error('point data columns have inconsistent lengths');
  }
  check.points_displayed = N;
  check.points_total = meta.total;

  var classColours = meta.classes.map(function (c) { return c.colour; });
  var lo = [Infinity, Infinity, Infinity], hi = [-Infinity, -Infinity, -Infinity];
  for (var i = 0; i < N; i++) {
    for (var k = 0; k < 3; k++) {
      var v = pos[3 * i + k];
      if (v < lo[k]) lo[k] = v;
      if (v > hi[k]) hi[k] = v;
    }
  }
  if (N === 0) { lo = [-0.5, -0.5, -0.5]; hi = [0.5, 0.5, 0.5]; }
  var centre = [0, 1, 2].map(function (k) { return 0.5 * (lo[k] + hi[k]); });
  var radius = Math.max(0.05, 0.5 * Math.hypot(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]));
  var cell = meta.cell_size > 0 ? meta.cell_size : 2 * radius / Math.sqrt(Math.max(1, meta.total));
  var spacing = cell * Math.sqrt(Math.max(1, meta.total) / Math.max(1, N));

  // ---- colours ----
  var VIRIDIS = [[68, 1, 84], [59, 82, 139], [33, 145, 140], [94, 201, 98], [253, 231, 37]];
  function viridis(t) {
    t = Math.min(1, Math.max(0, t)) * (VIRIDIS.length - 1);
    var a = Math.floor(Math.min(t, VIRIDIS.length - 2)), f = t - a;
    return [0, 1, 2].map(function (k) { return VIRIDIS[a][k] + f * (VIRIDIS[a + 1][k] - VIRIDIS[a][k]); });
  }
  function rgbCss(c) { return 'rgb(' + c.map(Math.round).join(',') + ')'; }
  var colourCache = {};
  function colours(mode) {
    if (colourCache[mode]) return colourCache[mode];
    var out = new Uint8Array(3 * N), c, thr = meta.uncertain_threshold * 65535;
    for (var i = 0; i < N; i++) {
      if (mode === 'class') c = classColours[cls[i]] || [136, 136, 136];
      else if (mode === 'confidence') c = viridis(conf[i] / 65535);
      else c = conf[i] < thr ? [255, 96, 40] : [70, 82, 98];
      out[3 * i] = c[0]; out[3 * i + 1] = c[1]; out[3 * i + 2] = c[2];
    }
    colourCache[mode] = out;
    return out;
  }
  function legendHtml(mode) {
    if (mode === 'class') {
      return meta.classes.map(function (c) {
        return '<div><span class="swatch" style="background:' + rgbCss(c.colour) + '"></span>' + esc(c.name) + '</div>';
      }).join('');
    }
    if (mode === 'confidence') {
      var stops = [0, 0.25, 0.5, 0.75, 1].map(function (t) { return rgbCss(viridis(t)) + ' ' + (t * 100) + '%'; });
      return '<div>confidence (max posterior)</div><div class="gradient" style="background:linear-gradient(90deg,' +
        stops.join(',') + ')"></div><div style="display:flex;justify-content:space-between"><span>0</span><span>0.5</span><span>1</span></div>';
    }
    return '<div><span class="swatch" style="background:rgb(255,96,40)"></span>uncertain (&lt; ' + meta.uncertain_threshold +
      ')</div><div><span class="swatch" style="background:rgb(70,82,98)"></span>certain</div>';
  }
  function esc(s) {
    return String(s).replace(/[&<>"']/g, function (c) {
      return { '&': '&amp;', '<': '&lt;', '>': '&gt;', '"': '&quot;', "'": '&#39;' }[c];
    });
  }

  // ---- matrices (column-major) ----
  function perspective(fovy, aspect, near, far) {
    var f = 1 / Math.tan(fovy / 2), nf = 1 / (near - far);
    return new Float32Array([f / aspect, 0, 0, 0, 0, f, 0, 0, 0, 0, (far + near) * nf, -1, 0, 0, 2 * far * near * nf, 0]);
  }
  function sub(a, b) { return [a[0] - b[0], a[1] - b[1], a[2] - b[2]]; }
  function cross(a, b) { return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]; }
  function dot(a, b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
  function normalize(a) { var l = Math.hypot(a[0], a[1], a[2]) || 1; return [a[0] / l, a[1] / l, a[2] / l]; }
  function lookAt(eye, target, up) {
    var z = normalize(sub(eye, target)), x = normalize(cross(up, z)), y = cross(z, x);
    return new Float32Array([x[0], y[0], z[0], 0, x[1], y[1], z[1], 0, x[2], y[2], z[2], 0,
      -dot(x, eye), -dot(y, eye), -dot(z, eye), 1]);
  }
  function mul(a, b) {
    var o = new Float32Array(16);
    for (var c = 0; c < 4; c++) for (var r = 0; r < 4; r++) {
      var s = 0;
      for (var k = 0; k < 4; k++) s += a[k * 4 + r] * b[c * 4 + k];
      o[c * 4 + r] = s;
    }
    return o;
  }
  function quatRotate(q, v) { // q = [x, y, z, w]
    var u = [q[0], q[1], q[2]], w = q[3];
    var t = cross(u, v).map(function (x) { return 2 * x; });
    var c = cross(u, t);
    return [v[0] + w * t[0] + c[0], v[1] + w * t[1] + c[1], v[2] + w * t[2] + c[2]];
  }

  // ---- camera ----
  var FOV = 45 * Math.PI / 180;
  var cam = {};
  // Default view: from the side the surfels were seen from (their normals face the sensor),
  // turned a little so the view is not straight on.
  var meanNormal = [0, 0, 0];
  for (i = 0; i < N; i++) for (k = 0; k < 3; k++) meanNormal[k] += nrm[3 * i + k];
  var mnLen = Math.hypot(meanNormal[0], meanNormal[1], meanNormal[2]);
  var yaw0 = -Math.PI / 2 + 0.5, pitch0 = 0.42;
  if (mnLen > 0.15 * 127 * N) {
    yaw0 = Math.atan2(meanNormal[1], meanNormal[0]) + 0.45;
    pitch0 = Math.max(-1.2, Math.min(1.2, Math.asin(meanNormal[2] / mnLen) * 0.8));
  }
  function resetCamera() {
    cam.target = centre.slice(); cam.yaw = yaw0; cam.pitch = pitch0; cam.dist = radius / Math.sin(FOV / 2) * 0.9;
  }
  resetCamera();
  function eye() {
    var cp = Math.cos(cam.pitch);
    return [cam.target[0] + cam.dist * cp * Math.cos(cam.yaw), cam.target[1] + cam.dist * cp * Math.sin(cam.yaw),
      cam.target[2] + cam.dist * Math.sin(cam.pitch)];
  }

  // ---- WebGL ----
  var canvas = document.getElementById('gl');
  var gl = canvas.getContext('webgl', { antialias: false }) || canvas.getContext('experimental-webgl');
  var overlay = document.getElementById('overlay');
  var legend = document.getElementById('legend3d');
  var mode = 'class';
  legend.innerHTML = legendHtml(mode);
  readTable();
  if (!gl) {
    overlay.textContent = 'WebGL is not available in this browser: the 3D view cannot be drawn.';
    writeCheck();
    return;
  }
  check.webgl = true;
  function shader(type, src) {
    var s = gl.createShader(type);
    gl.shaderSource(s, src); gl.compileShader(s);
    if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) throw new Error('shader: ' + gl.getShaderInfoLog(s));
    return s;
  }
  function program(vs, fs) {
    var p = gl.createProgram();
    gl.attachShader(p, shader(gl.VERTEX_SHADER, vs)); gl.attachShader(p, shader(gl.FRAGMENT_SHADER, fs));
    gl.linkProgram(p);
    if (!gl.getProgramParameter(p, gl.LINK_STATUS)) throw new Error('program: ' + gl.getProgramInfoLog(p));
    return p;
  }
  var pointProg = program(
    'attribute vec3 aPos; attribute vec3 aNrm; attribute vec3 aCol;' +
    'uniform mat4 uMVP; uniform vec3 uEye; uniform float uScale; varying vec3 vCol;' +
    'void main() { vec4 p = uMVP * vec4(aPos, 1.0); gl_Position = p;' +
    ' float len = length(aNrm); float l = len > 0.0 ? abs(dot(aNrm / len, normalize(uEye - aPos))) : 1.0;' +
    ' vCol = aCol * (0.42 + 0.58 * l);' +
    ' gl_PointSize = clamp(uScale / max(p.w, 1e-4), 1.0, 48.0); }',
    'precision mediump float; varying vec3 vCol;' +
    'void main() { vec2 d = gl_PointCoord - 0.5; if (dot(d, d) > 0.25) discard; gl_FragColor = vec4(vCol, 1.0); }');
  var lineProg = program(
    'attribute vec3 aPos; uniform mat4 uMVP; void main() { gl_Position = uMVP * vec4(aPos, 1.0); gl_PointSize = 12.0; }',
    'precision mediump float; uniform vec4 uColour; void main() { gl_FragColor = uColour; }');
  var loc = {
    pos: gl.getAttribLocation(pointProg, 'aPos'), nrm: gl.getAttribLocation(pointProg, 'aNrm'),
    col: gl.getAttribLocation(pointProg, 'aCol'), mvp: gl.getUniformLocation(pointProg, 'uMVP'),
    eye: gl.getUniformLocation(pointProg, 'uEye'), scale: gl.getUniformLocation(pointProg, 'uScale'),
    lpos: gl.getAttribLocation(lineProg, 'aPos'), lmvp: gl.getUniformLocation(lineProg, 'uMVP'),
    lcol: gl.getUniformLocation(lineProg, 'uColour')
  };
  function buffer(data) {
    var b = gl.createBuffer();
    gl.bindBuffer(gl.ARRAY_BUFFER, b); gl.bufferData(gl.ARRAY_BUFFER, data, gl.STATIC_DRAW);
    return b;
  }
  var posBuf = buffer(pos), nrmBuf = buffer(nrm), colBuf = buffer(colours(mode));

  // planned views as frusta (white), the chosen region's box (orange), the picked point
  function frustumLines() {
    var out = [], s = radius * 0.09;
    meta.views.forEach(function (v) {
      var p = v.position, q = v.quaternion_xyzw;
      var corners = [[-0.64, -0.48], [0.64, -0.48], [0.64, 0.48], [-0.64, 0.48]].map(function (c) {
        var d = quatRotate(q, [c[0] * s, c[1] * s, s]);
        return [p[0] + d[0], p[1] + d[1], p[2] + d[2]];
      });
      for (var i = 0; i < 4; i++) {
        out.push(p, corners[i], corners[i], corners[(i + 1) % 4]);
      }
      var up = quatRotate(q, [0, -0.7 * s, s]); // optical y is down: mark the top edge
      out.push(corners[0], [p[0] + up[0], p[1] + up[1], p[2] + up[2]]);
    });
    return new Float32Array([].concat.apply([], out));
  }
  var frusta = frustumLines(), frustaBuf = buffer(frusta);
  var boxBuf = gl.createBuffer(), boxCount = 0, pickBuf = gl.createBuffer(), picked = -1;
  function setBox(r) {
    var a = r.min, b = r.max, c = [];
    var v = function (i) { return [i & 1 ? b[0] : a[0], i & 2 ? b[1] : a[1], i & 4 ? b[2] : a[2]]; };
    [[0, 1], [2, 3], [4, 5], [6, 7], [0, 2], [1, 3], [4, 6], [5, 7], [0, 4], [1, 5], [2, 6], [3, 7]].forEach(function (e) {
      c.push(v(e[0]), v(e[1]));
    });
    gl.bindBuffer(gl.ARRAY_BUFFER, boxBuf);
    gl.bufferData(gl.ARRAY_BUFFER, new Float32Array([].concat.apply([], c)), gl.STATIC_DRAW);
    boxCount = 24;
  }

  var sizeInput = document.getElementById('point-size');
  var mvp = null, currentEye = null;
  function resize() {
    var dpr = window.devicePixelRatio || 1;
    var w = Math.max(1, Math.round(canvas.clientWidth * dpr)), h = Math.max(1, Math.round(canvas.clientHeight * dpr));
    if (canvas.width !== w || canvas.height !== h) { canvas.width = w; canvas.height = h; }
  }
  // While the view moves, draw only a prefix of the (randomly ordered) points, sized to keep a
  // frame under ~30 ms; when it is still, draw them all.
  var budget = Math.min(N, 60000), moving = false, stillTimer = null, lastFrame = 0;
  function draw(count) {
    if (count === undefined) count = N;
    resize();
    gl.viewport(0, 0, canvas.width, canvas.height);
    gl.clearColor(0.102, 0.122, 0.153, 1);
    gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
    gl.enable(gl.DEPTH_TEST);
    currentEye = eye();
    var near = Math.max(cam.dist - 2 * radius, cam.dist * 0.002, 1e-3), far = cam.dist + 3 * radius;
    mvp = mul(perspective(FOV, canvas.width / canvas.height, near, far), lookAt(currentEye, cam.target, [0, 0, 1]));
    gl.useProgram(pointProg);
    gl.uniformMatrix4fv(loc.mvp, false, mvp);
    gl.uniform3fv(loc.eye, currentEye);
    var focal = 0.5 * canvas.height / Math.tan(FOV / 2);
    gl.uniform1f(loc.scale, focal * spacing * parseFloat(sizeInput.value) * Math.sqrt(N / Math.max(1, count)));
    gl.bindBuffer(gl.ARRAY_BUFFER, posBuf); gl.enableVertexAttribArray(loc.pos);
    gl.vertexAttribPointer(loc.pos, 3, gl.FLOAT, false, 0, 0);
    gl.bindBuffer(gl.ARRAY_BUFFER, nrmBuf); gl.enableVertexAttribArray(loc.nrm);
    gl.vertexAttribPointer(loc.nrm, 3, gl.BYTE, true, 0, 0);
    gl.bindBuffer(gl.ARRAY_BUFFER, colBuf); gl.enableVertexAttribArray(loc.col);
    gl.vertexAttribPointer(loc.col, 3, gl.UNSIGNED_BYTE, true, 0, 0);
    if (count > 0) gl.drawArrays(gl.POINTS, 0, count);
    gl.disableVertexAttribArray(loc.nrm); gl.disableVertexAttribArray(loc.col);
    gl.useProgram(lineProg);
    gl.uniformMatrix4fv(loc.lmvp, false, mvp);
    gl.enableVertexAttribArray(loc.lpos);
    if (frusta.length) {
      gl.uniform4fv(loc.lcol, [1, 1, 1, 1]);
      gl.bindBuffer(gl.ARRAY_BUFFER, frustaBuf);
      gl.vertexAttribPointer(loc.lpos, 3, gl.FLOAT, false, 0, 0);
      gl.drawArrays(gl.LINES, 0, frusta.length / 3);
    }
    if (boxCount) {
      gl.uniform4fv(loc.lcol, [1, 0.6, 0.1, 1]);
      gl.bindBuffer(gl.ARRAY_BUFFER, boxBuf);
      gl.vertexAttribPointer(loc.lpos, 3, gl.FLOAT, false, 0, 0);
      gl.drawArrays(gl.LINES, 0, boxCount);
    }
    if (picked >= 0) {
      gl.disable(gl.DEPTH_TEST);
      gl.uniform4fv(loc.lcol, [1, 1, 1, 1]);
      gl.bindBuffer(gl.ARRAY_BUFFER, pickBuf);
      gl.vertexAttribPointer(loc.lpos, 3, gl.FLOAT, false, 0, 0);
      gl.drawArrays(gl.POINTS, 0, 1);
    }
  }
  var pending = false;
  function requestDraw() {
    if (!pending) {
      pending = true;
      requestAnimationFrame(function (t) {
        pending = false;
        if (moving) {
          var dt = t - lastFrame;
          if (lastFrame > 0 && dt < 200) {
            if (dt > 34) budget = Math.max(5000, Math.floor(budget * 0.75));
            else if (dt < 20) budget = Math.min(N, Math.ceil(budget * 1.15));
          }
          lastFrame = t;
          draw(Math.min(N, budget));
        } else {
          lastFrame = 0;
          draw();
        }
      });
    }
  }
  function interact() {
    moving = true;
    clearTimeout(stillTimer);
    stillTimer = setTimeout(function () { moving = false; requestDraw(); }, 160);
    requestDraw();
  }

  // ---- picking: the displayed point nearest the camera within 8 px of the click ----
  function pick(px, py) {
    var w = canvas.width, h = canvas.height, best = -1, bestW = Infinity, r2 = 64 * Math.pow(window.devicePixelRatio || 1, 2);
    var m = mvp;
    for (var i = 0; i < N; i++) {
      var x = pos[3 * i], y = pos[3 * i + 1], z = pos[3 * i + 2];
      var cw = m[3] * x + m[7] * y + m[11] * z + m[15];
      if (cw <= 0) continue;
      var sx = ((m[0] * x + m[4] * y + m[8] * z + m[12]) / cw * 0.5 + 0.5) * w - px;
      var sy = (0.5 - (m[1] * x + m[5] * y + m[9] * z + m[13]) / cw * 0.5) * h - py;
      if (sx * sx + sy * sy <= r2 && cw < bestW) { bestW = cw; best = i; }
    }
    return best;
  }
  var info = document.getElementById('info');
  function showInfo(i) {
    picked = i;
    if (i < 0) { info.hidden = true; requestDraw(); return; }
    gl.bindBuffer(gl.ARRAY_BUFFER, pickBuf);
    gl.bufferData(gl.ARRAY_BUFFER, pos.subarray(3 * i, 3 * i + 3), gl.DYNAMIC_DRAW);
    var c = meta.classes[cls[i]] || { name: 'class ' + cls[i], colour: [136, 136, 136] };
    var h = '<button class="close" title="close">×</button><h4><span class="swatch" style="background:' + rgbCss(c.colour) +
      '"></span>' + esc(c.name) + ' · ' + (conf[i] / 655.35).toFixed(1) + ' %</h4>';
    for (var k = 0; k < K; k++) {
      var p = post[K * i + k] / 65535, ck = meta.classes[k];
      h += '<div class="pbar"><span class="n">' + esc(ck.name) + '</span><span class="b"><i style="width:' + (p * 100).toFixed(1) +
        '%;background:' + rgbCss(ck.colour) + '"></i></span><span class="p">' + p.toFixed(3) + '</span></div>';
    }
    h += '<div class="kv">observations <b>' + obs[i] + '</b></div>';
    var shown = [];
    for (k = 0; k < M; k++) {
      if (isFinite(refl[M * i + k])) shown.push(esc(meta.reflectance_names[k]) + ' <b>' + refl[M * i + k].toPrecision(4) + '</b>');
    }
    if (shown.length > 0) {
      h += '<div class="kv">reflectance ' + shown.join(' · ') + (shown.length < M ? ' <span class="muted">(others not fitted)</span>' : '') + '</div>';
    } else if (M > 0) {
      h += '<div class="kv">reflectance not fitted</div>';
    }
    h += '<div class="kv">position <b>' + [0, 1, 2].map(function (k) { return pos[3 * i + k].toFixed(3); }).join(', ') +
      '</b> m<br>normal <b>' + [0, 1, 2].map(function (k) { return (nrm[3 * i + k] / 127).toFixed(2); }).join(', ') + '</b></div>';
    info.innerHTML = h;
    info.hidden = false;
    info.querySelector('.close').onclick = function () { showInfo(-1); };
    requestDraw();
  }

  // ---- interaction ----
  var drag = null;
  canvas.addEventListener('contextmenu', function (e) { e.preventDefault(); });
  canvas.addEventListener('pointerdown', function (e) {
    drag = { x: e.clientX, y: e.clientY, moved: 0, pan: e.button === 2 || e.shiftKey };
    canvas.setPointerCapture(e.pointerId);
  });
  canvas.addEventListener('pointermove', function (e) {
    if (!drag) return;
    var dx = e.clientX - drag.x, dy = e.clientY - drag.y;
    drag.x = e.clientX; drag.y = e.clientY; drag.moved += Math.abs(dx) + Math.abs(dy);
    if (drag.pan) {
      var s = 2 * cam.dist * Math.tan(FOV / 2) / canvas.clientHeight;
      var f = normalize(sub(cam.target, eye())), right = normalize(cross(f, [0, 0, 1])), up = cross(right, f);
      for (var k = 0; k < 3; k++) cam.target[k] += (-dx * right[k] + dy * up[k]) * s;
    } else {
      cam.yaw -= dx * 0.008;
      cam.pitch = Math.max(-1.55, Math.min(1.55, cam.pitch + dy * 0.008));
    }
    interact();
  });
  canvas.addEventListener('pointerup', function (e) {
    if (drag && drag.moved < 4) {
      var rect = canvas.getBoundingClientRect(), dpr = canvas.width / rect.width;
      showInfo(pick((e.clientX - rect.left) * dpr, (e.clientY - rect.top) * dpr));
    }
    drag = null;
  });
  canvas.addEventListener('wheel', function (e) {
    e.preventDefault();
    cam.dist = Math.max(radius * 0.01, Math.min(radius * 20, cam.dist * Math.exp(e.deltaY * 0.0012)));
    interact();
  }, { passive: false });
  function setMode(m) {
    mode = m;
    document.querySelectorAll('#colour-mode button').forEach(function (b) { b.classList.toggle('on', b.getAttribute('data-mode') === m); });
    gl.bindBuffer(gl.ARRAY_BUFFER, colBuf); gl.bufferData(gl.ARRAY_BUFFER, colours(m), gl.STATIC_DRAW);
    legend.innerHTML = legendHtml(m);
    requestDraw();
  }
  document.querySelectorAll('#colour-mode button').forEach(function (b) {
    b.addEventListener('click', function () { setMode(b.getAttribute('data-mode')); });
  });
  sizeInput.addEventListener('input', requestDraw);
  document.getElementById('reset-view').addEventListener('click', function () { resetCamera(); boxCount = 0; requestDraw(); });
  window.addEventListener('resize', requestDraw);
  function focusViewer() { canvas.scrollIntoView({ behavior: 'smooth', block: 'center' }); }
  document.querySelectorAll('tr[data-region]').forEach(function (tr) {
    tr.addEventListener('click', function () {
      var r = meta.regions[parseInt(tr.getAttribute('data-region'), 10)];
      if (!r) return;
      cam.target = r.centroid.slice();
      var ext = Math.max(r.max[0] - r.min[0], r.max[1] - r.min[1], r.max[2] - r.min[2], cell * 10);
      cam.dist = ext / Math.sin(FOV / 2) * 0.9;
      setBox(r); setMode('uncertain'); focusViewer();
    });
  });
  document.querySelectorAll('tr[data-view]').forEach(function (tr) {
    tr.addEventListener('click', function () {
      var v = meta.views[parseInt(tr.getAttribute('data-view'), 10)];
      if (!v) return;
      var f = normalize(quatRotate(v.quaternion_xyzw, [0, 0, 1]));
      var d = Math.max(radius * 0.05, dot(sub(centre, v.position), f));
      cam.target = [0, 1, 2].map(function (k) { return v.position[k] + f[k] * d; });
      cam.dist = d; cam.pitch = Math.asin(Math.max(-1, Math.min(1, -f[2]))); cam.yaw = Math.atan2(-f[1], -f[0]);
      requestDraw(); focusViewer();
    });
  });

  // ---- first frame, drawn now, and the self-check ----
  draw();
  var w = canvas.width, h = canvas.height, px = new Uint8Array(4 * w * h), drawn = 0;
  gl.readPixels(0, 0, w, h, gl.RGBA, gl.UNSIGNED_BYTE, px);
  for (var j = 0; j < w * h; j++) {
    if (Math.abs(px[4 * j] - 26) + Math.abs(px[4 * j + 1] - 31) + Math.abs(px[4 * j + 2] - 39) > 6) drawn++;
  }
  check.canvas_pixels_drawn = drawn;
  check.canvas_pixels = w * h;
  check.first_frame_ms = performance.now() - tStart;
  check.load_ms = performance.now(); // since navigation start: parse + decode + upload + first frame
  // Exercise the controls once: colour by confidence and back, and a click on a drawn point
  // (the point nearest the centre of the screen) must open its details with one bar per class.
  setMode('confidence'); draw(); setMode('class'); draw();
  if (N > 0) {
    var m = mvp, best = 0, bestD = Infinity;
    for (j = 0; j < N; j += Math.max(1, Math.floor(N / 5000))) {
      var x = pos[3 * j], y = pos[3 * j + 1], z = pos[3 * j + 2], cw = m[3] * x + m[7] * y + m[11] * z + m[15];
      if (cw <= 0) continue;
      var sx = (m[0] * x + m[4] * y + m[8] * z + m[12]) / cw, sy = (m[1] * x + m[5] * y + m[9] * z + m[13]) / cw;
      if (sx * sx + sy * sy < bestD) { bestD = sx * sx + sy * sy; best = j; }
    }
    var bx = pos[3 * best], by = pos[3 * best + 1], bz = pos[3 * best + 2], bw = m[3] * bx + m[7] * by + m[11] * bz + m[15];
    var spx = ((m[0] * bx + m[4] * by + m[8] * bz + m[12]) / bw * 0.5 + 0.5) * canvas.width;
    var spy = (0.5 - (m[1] * bx + m[5] * by + m[9] * bz + m[13]) / bw * 0.5) * canvas.height;
    var hit = pick(spx, spy);
    showInfo(hit);
    check.pick = { picked: hit, info_shown: !info.hidden, posterior_bars: info.querySelectorAll('.pbar').length };
    if (location.hash.indexOf('pick') < 0) showInfo(-1); // #pick keeps the details open (screenshots)
    draw();
  }
  if (location.hash.indexOf('bench') >= 0) {
    // Orbit benchmark: a full turn in 24 frames, each waited for (readPixels of one pixel): once
    // drawing every point, once with the interactive budget adapting as it does while dragging.
    var one = new Uint8Array(4), yawStart = cam.yaw, frames = 24;
    var orbit = function (adapt) {
      var times = [];
      for (var f = 0; f < frames; f++) {
        cam.yaw = yawStart + 2 * Math.PI * (f + 1) / frames;
        var t = performance.now();
        draw(adapt ? Math.min(N, budget) : N);
        gl.readPixels(0, 0, 1, 1, gl.RGBA, gl.UNSIGNED_BYTE, one);
        var dt = performance.now() - t;
        times.push(dt);
        if (adapt) {
          if (dt > 34) budget = Math.max(5000, Math.floor(budget * 0.75));
          else if (dt < 20) budget = Math.min(N, Math.ceil(budget * 1.15));
        }
      }
      var last = times.slice(frames / 2);
      return last.reduce(function (a, b) { return a + b; }, 0) / last.length;
    };
    check.orbit_ms_per_frame = orbit(false);
    check.orbit_interactive_ms_per_frame = orbit(true);
    check.orbit_interactive_points = Math.min(N, budget);
    cam.yaw = yawStart; draw();
  }
  writeCheck();
})();
