// hdt viewer: the measured BTF drawn in WebGL2, per pixel, as hdt_btf.osl and
// `hdt render --interp barycentric --angles pixel` compute it (the data: hdt_pipeline/viewer).
"use strict";
(function () {
  const D = window.HDT_DATA;
  const M = D.meta;
  const HALF_PI = Math.PI / 2;
  const api = { ready: false, errors: [], loadMs: null, frameMs: null, draws: 0 };
  window.hdt = api;

  function decode(entry) {
    const bin = atob(entry.b64);
    const bytes = new Uint8Array(bin.length);
    for (let i = 0; i < bin.length; i++) bytes[i] = bin.charCodeAt(i);
    const kinds = { float32: Float32Array, float16: Uint16Array };
    return new kinds[entry.dtype](bytes.buffer);
  }

  const canvas = document.getElementById("view");
  const gl = canvas.getContext("webgl2", { antialias: false, alpha: false, preserveDrawingBuffer: true });
  if (!gl) throw new Error("WebGL2 is not available in this browser");

  const VS = `#version 300 es
  in vec3 a_pos; in vec3 a_normal; in vec3 a_tangent; in float a_sign; in vec2 a_st;
  uniform mat4 u_viewproj;
  out vec3 v_pos; out vec3 v_normal; out vec3 v_tangent; out float v_sign; out vec2 v_st;
  void main() {
    v_pos = a_pos; v_normal = a_normal; v_tangent = a_tangent; v_sign = a_sign; v_st = a_st;
    gl_Position = u_viewproj * vec4(a_pos, 1.0);
  }`;

  const FS = `#version 300 es
  precision highp float; precision highp int; precision highp sampler2DArray;
  #define HALF_PI 1.5707963267948966
  in vec3 v_pos; in vec3 v_normal; in vec3 v_tangent; in float v_sign; in vec2 v_st;
  uniform highp sampler2DArray u_atlas;
  uniform highp sampler2D u_smap, u_cells;
  uniform highp sampler2D u_vt, u_vw, u_vs, u_lt, u_lw, u_ls;
  uniform int u_map_n, u_ex_w, u_ex_h, u_columns, u_rows, u_exemplar, u_light_count, u_mode;
  uniform vec3 u_cam;
  uniform int u_kind[4]; uniform vec3 u_lvec[4]; uniform vec3 u_lrad[4];
  uniform float u_exposure;
  out vec4 o_color;

  void taps(highp sampler2D tt, highp sampler2D tw, highp sampler2D ts, vec3 d, out ivec3 tap, out vec3 w) {
    int n = u_map_n;
    vec3 v = normalize(vec3(d.xy, max(d.z, 0.0)));
    float rho = length(v.xy);
    float theta = atan(rho, v.z);
    vec2 p = rho > 0.0 ? theta * v.xy / rho : vec2(0.0);
    int col = clamp(int(floor((p.x / HALF_PI + 1.0) * 0.5 * float(n))), 0, n - 1);
    int row = clamp(int(floor((1.0 - p.y / HALF_PI) * 0.5 * float(n))), 0, n - 1);
    vec3 t = texelFetch(tt, ivec2(col, row), 0).rgb;
    vec3 a = texelFetch(tw, ivec2(col, row), 0).rgb;
    vec3 b = texelFetch(ts, ivec2(col, row), 0).rgb;
    float dx = p.x - ((float(col) + 0.5) / float(n) * 2.0 - 1.0) * HALF_PI;
    float dy = p.y - (1.0 - (float(row) + 0.5) / float(n) * 2.0) * HALF_PI;
    float w0 = a.x + a.z * dx + b.y * dy;
    float w1 = a.y + b.x * dx + b.z * dy;
    w = clamp(vec3(w0, w1, 1.0 - w0 - w1), 0.0, 1.0);
    w /= (w.x + w.y + w.z);
    tap = ivec3(floor(t + 0.5));
  }

  vec3 cell_texel(int c, ivec2 src) {
    int per = u_columns * u_rows;
    int layer = c / per;
    int rest = c - layer * per;
    int r = rest / u_columns;
    int k = rest - r * u_columns;
    return texelFetch(u_atlas, ivec3(k * u_ex_w + src.y, r * u_ex_h + src.x, layer), 0).rgb;
  }

  void main() {
    vec3 n = normalize(v_normal);
    vec3 t = normalize(v_tangent);
    t = normalize(t - dot(t, n) * n);
    vec3 bt = (v_sign < 0.0 ? -1.0 : 1.0) * cross(n, t);
    vec3 V = normalize(u_cam - v_pos);
    vec3 view = vec3(dot(V, t), dot(V, bt), dot(V, n));
    if (u_mode == 1) { o_color = vec4(normalize(vec3(view.xy, max(view.z, 0.0))) * 0.5 + 0.5, 1.0); return; }

    // the four source texels of the repeating tile and their bilinear weights
    ivec2 size = u_exemplar == 1 ? ivec2(u_ex_w, u_ex_h) : textureSize(u_smap, 0);
    float tu = (v_st.x - floor(v_st.x)) * float(size.x) - 0.5;
    float tv = (1.0 - (v_st.y - floor(v_st.y))) * float(size.y) - 0.5;
    float cf = floor(tu), rf = floor(tv);
    float fx = tu - cf, fy = tv - rf;
    int ca = ((int(cf) % size.x) + size.x) % size.x;
    int cb = (ca + 1) % size.x;
    int ra = ((int(rf) % size.y) + size.y) % size.y;
    int rb = (ra + 1) % size.y;
    ivec2 q[4] = ivec2[4](ivec2(ra, ca), ivec2(ra, cb), ivec2(rb, ca), ivec2(rb, cb));
    float bw[4] = float[4]((1.0 - fy) * (1.0 - fx), (1.0 - fy) * fx, fy * (1.0 - fx), fy * fx);
    ivec2 src[4];
    for (int k = 0; k < 4; k++) {
      src[k] = u_exemplar == 1 ? q[k] : ivec2(floor(texelFetch(u_smap, ivec2(q[k].y, q[k].x), 0).rg + 0.5));
    }
    ivec3 vt; vec3 vw;
    taps(u_vt, u_vw, u_vs, view, vt, vw);

    vec3 total = vec3(0.0);
    for (int i = 0; i < 4; i++) {
      if (i >= u_light_count) break;
      vec3 d = u_lvec[i];
      float falloff = 1.0;
      if (u_kind[i] == 1) {
        d = u_lvec[i] - v_pos;
        falloff = 1.0 / max(dot(d, d), 1e-30);
      }
      d = normalize(d);
      vec3 l = vec3(dot(d, t), dot(d, bt), dot(d, n));
      if (u_mode == 2 && i == 0) { o_color = vec4(normalize(vec3(l.xy, max(l.z, 0.0))) * 0.5 + 0.5, 1.0); return; }
      if (l.z <= 0.0) continue;  // below the horizon: unlit
      ivec3 lt; vec3 lw;
      taps(u_lt, u_lw, u_ls, l, lt, lw);
      vec3 val = vec3(0.0);
      for (int a = 0; a < 3; a++) {
        for (int b = 0; b < 3; b++) {
          float wk = vw[a] * lw[b];
          if (wk <= 0.0) continue;
          vec2 cell = texelFetch(u_cells, ivec2(lt[b], vt[a]), 0).rg;
          int c = int(floor(cell.x + 0.5));
          if (c < 0) continue;
          vec3 tap = vec3(0.0);
          for (int k = 0; k < 4; k++) tap += bw[k] * cell_texel(c, src[k]);
          val += wk * cell.y * tap;  // the tap's own cosine divided out (guarded)
        }
      }
      // the blend clamped at 0, times the exact cosine of the query light
      val = max(val, vec3(0.0)) * max(l.z, 0.0);
      total += falloff * u_lrad[i] * val;
    }
    vec3 x = max(total * u_exposure, 0.0);
    // the sRGB transfer function of the working-space values (no gamut conversion)
    vec3 lo = 12.92 * x;
    vec3 hi = 1.055 * pow(x, vec3(1.0 / 2.4)) - 0.055;
    o_color = vec4(mix(hi, lo, vec3(lessThanEqual(x, vec3(0.0031308)))), 1.0);
  }`;

  function compile(type, src) {
    const s = gl.createShader(type);
    gl.shaderSource(s, src);
    gl.compileShader(s);
    if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) throw new Error(gl.getShaderInfoLog(s));
    return s;
  }
  const prog = gl.createProgram();
  gl.attachShader(prog, compile(gl.VERTEX_SHADER, VS));
  gl.attachShader(prog, compile(gl.FRAGMENT_SHADER, FS));
  gl.linkProgram(prog);
  if (!gl.getProgramParameter(prog, gl.LINK_STATUS)) throw new Error(gl.getProgramInfoLog(prog));
  gl.useProgram(prog);
  const U = (name) => gl.getUniformLocation(prog, name);

  // ------------------------------------------------------------------ textures
  function tex2d(unit, name, data, w, h, channels) {
    const fmt = { 2: [gl.RG32F, gl.RG], 3: [gl.RGB32F, gl.RGB] }[channels];
    const t = gl.createTexture();
    gl.activeTexture(gl.TEXTURE0 + unit);
    gl.bindTexture(gl.TEXTURE_2D, t);
    gl.pixelStorei(gl.UNPACK_ALIGNMENT, 1);
    gl.texImage2D(gl.TEXTURE_2D, 0, fmt[0], w, h, 0, fmt[1], gl.FLOAT, data);
    for (const p of [gl.TEXTURE_MIN_FILTER, gl.TEXTURE_MAG_FILTER]) gl.texParameteri(gl.TEXTURE_2D, p, gl.NEAREST);
    gl.uniform1i(U(name), unit);
  }
  const A = {};
  for (const [k, v] of Object.entries(D.arrays)) A[k] = { data: decode(v), shape: v.shape };
  const at = A.atlas.shape; // layers, H, W, 3
  const atlasTex = gl.createTexture();
  gl.activeTexture(gl.TEXTURE0);
  gl.bindTexture(gl.TEXTURE_2D_ARRAY, atlasTex);
  gl.pixelStorei(gl.UNPACK_ALIGNMENT, 1);
  gl.texImage3D(gl.TEXTURE_2D_ARRAY, 0, gl.RGB16F, at[2], at[1], at[0], 0, gl.RGB, gl.HALF_FLOAT, A.atlas.data);
  for (const p of [gl.TEXTURE_MIN_FILTER, gl.TEXTURE_MAG_FILTER]) gl.texParameteri(gl.TEXTURE_2D_ARRAY, p, gl.NEAREST);
  gl.uniform1i(U("u_atlas"), 0);
  const sm = A.source_map.shape;
  tex2d(1, "u_smap", A.source_map.data, sm[1], sm[0], 2);
  const cs = A.cells.shape;
  tex2d(2, "u_cells", A.cells.data, cs[1], cs[0], 2);
  const n = M.map_size;
  function mapParts(dmap) { // (n, n, 9) -> three (n, n, 3)
    const parts = [new Float32Array(n * n * 3), new Float32Array(n * n * 3), new Float32Array(n * n * 3)];
    for (let i = 0; i < n * n; i++) for (let c = 0; c < 9; c++) parts[(c / 3) | 0][i * 3 + (c % 3)] = dmap[i * 9 + c];
    return parts;
  }
  const vParts = mapParts(A.view_map.data);
  const lParts = mapParts(A.light_map.data);
  ["u_vt", "u_vw", "u_vs"].forEach((u, k) => tex2d(3 + k, u, vParts[k], n, n, 3));
  ["u_lt", "u_lw", "u_ls"].forEach((u, k) => tex2d(6 + k, u, lParts[k], n, n, 3));
  gl.uniform1i(U("u_map_n"), n);
  gl.uniform1i(U("u_ex_w"), M.exemplar.width);
  gl.uniform1i(U("u_ex_h"), M.exemplar.height);
  gl.uniform1i(U("u_columns"), M.atlas.columns);
  gl.uniform1i(U("u_rows"), M.atlas.rows);

  // ------------------------------------------------------------------ shapes
  const shapes = {};
  for (const [name, s] of Object.entries(D.shapes)) {
    const vao = gl.createVertexArray();
    gl.bindVertexArray(vao);
    const attrs = [["a_pos", "position", 3], ["a_normal", "normal", 3], ["a_tangent", "tangent", 3], ["a_sign", "sign", 1], ["a_st", "st", 2]];
    let count = 0;
    for (const [attr, key, size] of attrs) {
      const data = decode(s[key]);
      const buf = gl.createBuffer();
      gl.bindBuffer(gl.ARRAY_BUFFER, buf);
      gl.bufferData(gl.ARRAY_BUFFER, data, gl.STATIC_DRAW);
      const loc = gl.getAttribLocation(prog, attr);
      gl.enableVertexAttribArray(loc);
      gl.vertexAttribPointer(loc, size, gl.FLOAT, false, 0, 0);
      count = data.length / size;
    }
    shapes[name] = { vao, count, camera: s.camera, cull: s.cull };
  }

  // ------------------------------------------------------------------ camera, lights
  const vsub = (a, b) => [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
  const vadd = (a, b) => [a[0] + b[0], a[1] + b[1], a[2] + b[2]];
  const vscale = (a, s) => [a[0] * s, a[1] * s, a[2] * s];
  const vdot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
  const vcross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
  const vnorm = (a) => vscale(a, 1 / Math.hypot(a[0], a[1], a[2]));

  const state = { shape: null, cam: null, lights: D.lights.map((l) => ({ ...l })), exemplar: 0, exposure: 1 };

  function setCamera(c) { state.cam = { pos: c.pos.slice(), target: c.target.slice(), up: c.up.slice(), fov: c.fov }; }

  function viewProj(c) {
    const z = vnorm(vsub(c.pos, c.target)); // the camera looks along its -Z
    const x = vnorm(vcross(c.up, z));
    const y = vcross(z, x);
    const dist = Math.hypot(...vsub(c.pos, c.target));
    const near = Math.max(dist * 1e-3, 1e-4), far = dist * 100;
    const fy = 1 / Math.tan(c.fov / 2), fx = fy * canvas.height / canvas.width;
    const view = [x[0], y[0], z[0], 0, x[1], y[1], z[1], 0, x[2], y[2], z[2], 0, -vdot(x, c.pos), -vdot(y, c.pos), -vdot(z, c.pos), 1];
    const proj = [fx, 0, 0, 0, 0, fy, 0, 0, 0, 0, (far + near) / (near - far), -1, 0, 0, (2 * far * near) / (near - far), 0];
    const out = new Float32Array(16);
    for (let i = 0; i < 4; i++) for (let j = 0; j < 4; j++) {
      let s = 0;
      for (let k = 0; k < 4; k++) s += proj[k * 4 + j] * view[i * 4 + k];
      out[i * 4 + j] = s;
    }
    return out;
  }

  function draw(mode = 0) {
    const t0 = performance.now();
    const s = shapes[state.shape];
    gl.viewport(0, 0, canvas.width, canvas.height);
    gl.clearColor(0.1, 0.1, 0.1, 1);
    gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
    gl.enable(gl.DEPTH_TEST);
    if (s.cull === 0) gl.disable(gl.CULL_FACE);
    else { gl.enable(gl.CULL_FACE); gl.cullFace(gl.BACK); gl.frontFace(s.cull > 0 ? gl.CCW : gl.CW); }
    gl.uniformMatrix4fv(U("u_viewproj"), false, viewProj(state.cam));
    gl.uniform3fv(U("u_cam"), state.cam.pos);
    gl.uniform1i(U("u_exemplar"), state.exemplar);
    gl.uniform1i(U("u_mode"), mode);
    gl.uniform1f(U("u_exposure"), state.exposure);
    const L = state.lights.slice(0, 4);
    gl.uniform1i(U("u_light_count"), L.length);
    L.forEach((l, i) => {
      gl.uniform1i(U(`u_kind[${i}]`), l.kind === "sphere" ? 1 : 0);
      gl.uniform3fv(U(`u_lvec[${i}]`), l.vector);
      gl.uniform3fv(U(`u_lrad[${i}]`), l.radiance);
    });
    gl.bindVertexArray(s.vao);
    gl.drawArrays(gl.TRIANGLES, 0, s.count);
    if (mode === 0) {
      gl.readPixels(0, 0, 1, 1, gl.RGBA, gl.UNSIGNED_BYTE, syncPixel); // waits for the frame
      api.frameMs = performance.now() - t0;
      api.draws += 1;
      document.getElementById("frame").textContent = api.frameMs.toFixed(1) + " ms";
    }
  }
  const syncPixel = new Uint8Array(4);
  let pending = false;
  function redraw() {
    if (pending) return;
    pending = true;
    requestAnimationFrame(() => { pending = false; draw(); });
  }

  // ------------------------------------------------------------------ inspector
  function mapTaps(dmap, d) { // as the shader's taps(): indices and weights of a local unit vector
    const z = Math.max(d[2], 0), len = Math.hypot(d[0], d[1], z);
    const v = [d[0] / len, d[1] / len, z / len];
    const rho = Math.hypot(v[0], v[1]), theta = Math.atan2(rho, v[2]);
    const x = rho > 0 ? theta * v[0] / rho : 0, y = rho > 0 ? theta * v[1] / rho : 0;
    const col = Math.min(Math.max(Math.floor((x / HALF_PI + 1) * 0.5 * n), 0), n - 1);
    const row = Math.min(Math.max(Math.floor((1 - y / HALF_PI) * 0.5 * n), 0), n - 1);
    const T = dmap.subarray((row * n + col) * 9, (row * n + col) * 9 + 9);
    const dx = x - ((col + 0.5) / n * 2 - 1) * HALF_PI, dy = y - (1 - (row + 0.5) / n * 2) * HALF_PI;
    const w0 = T[3] + T[5] * dx + T[7] * dy, w1 = T[4] + T[6] * dx + T[8] * dy;
    let w = [w0, w1, 1 - w0 - w1].map((q) => Math.min(Math.max(q, 0), 1));
    const s = w[0] + w[1] + w[2];
    w = w.map((q) => q / s);
    return [[0, 1, 2].map((k) => Math.round(T[k])), w];
  }
  function readDirection(mode, px, py) {
    draw(mode);
    const out = new Uint8Array(4);
    gl.readPixels(px, canvas.height - 1 - py, 1, 1, gl.RGBA, gl.UNSIGNED_BYTE, out);
    return [0, 1, 2].map((k) => out[k] / 255 * 2 - 1);
  }
  function half(h) {
    const e = (h >> 10) & 31, f = h & 1023, s = h >> 15 ? -1 : 1;
    if (e === 0) return s * f * 2 ** -24;
    if (e === 31) return f ? NaN : s * Infinity;
    return s * (1 + f / 1024) * 2 ** (e - 15);
  }
  function inspect(px, py) { // the nearest captured condition at a canvas pixel
    const view = readDirection(1, px, py);
    const light = readDirection(2, px, py);
    draw();
    const [vt, vw] = mapTaps(A.view_map.data, view);
    const [lt, lw] = mapTaps(A.light_map.data, light);
    const vi = vt[vw.indexOf(Math.max(...vw))], li = lt[lw.indexOf(Math.max(...lw))];
    const cell = Math.round(A.cells.data[(vi * cs[1] + li) * 2]);
    const info = { cell, row: M.condition_rows[cell], view: M.view_directions[vi], light: M.light_directions[li] };
    showCell(info);
    return info;
  }
  function showCell(info) {
    const w = M.exemplar.width, h = M.exemplar.height;
    const per = M.atlas.columns * M.atlas.rows, layer = Math.floor(info.cell / per);
    const rest = info.cell - layer * per, r = Math.floor(rest / M.atlas.columns), k = rest % M.atlas.columns;
    const c2 = document.getElementById("cell");
    c2.width = w; c2.height = h;
    const ctx = c2.getContext("2d");
    const img = ctx.createImageData(w, h);
    const AW = at[2], AH = at[1];
    for (let y = 0; y < h; y++) for (let x = 0; x < w; x++) {
      const base = ((layer * AH + r * h + y) * AW + k * w + x) * 3;
      for (let c = 0; c < 3; c++) {
        const v = Math.max(half(A.atlas.data[base + c]) * state.exposure, 0);
        const e = v <= 0.0031308 ? 12.92 * v : 1.055 * v ** (1 / 2.4) - 0.055;
        img.data[(y * w + x) * 4 + c] = Math.round(Math.min(e, 1) * 255);
      }
      img.data[(y * w + x) * 4 + 3] = 255;
    }
    ctx.putImageData(img, 0, 0);
    document.getElementById("cellinfo").textContent =
      `condition ${info.row}: view theta ${info.view[0].toFixed(1)}, phi ${info.view[1].toFixed(1)}; ` +
      `light theta ${info.light[0].toFixed(1)}, phi ${info.light[1].toFixed(1)} (degrees)`;
  }

  // ------------------------------------------------------------------ interaction
  function orbit(p, centre, dx, dy, up) { // p rotated about centre: dx around up, dy over the horizon
    const r = vsub(p, centre), dist = Math.hypot(...r);
    let yawAxis = vnorm(up);
    let el = Math.asin(Math.max(-1, Math.min(1, vdot(r, yawAxis) / dist)));
    const flat = vsub(r, vscale(yawAxis, vdot(r, yawAxis)));
    let ex = Math.hypot(...flat) > 1e-9 ? vnorm(flat) : vnorm(vcross(yawAxis, [1, 0, 0]));
    const ey = vcross(yawAxis, ex);
    const az = dx;
    const dir = vadd(vscale(ex, Math.cos(az)), vscale(ey, -Math.sin(az)));
    el = Math.max(-1.5, Math.min(1.5, el + dy));
    return vadd(centre, vscale(vadd(vscale(dir, Math.cos(el)), vscale(yawAxis, Math.sin(el))), dist));
  }
  let drag = null;
  canvas.addEventListener("pointerdown", (e) => {
    drag = { x: e.clientX, y: e.clientY, light: e.shiftKey || e.altKey, moved: false };
    canvas.setPointerCapture && canvas.setPointerCapture(e.pointerId);
  });
  canvas.addEventListener("pointermove", (e) => {
    if (!drag) return;
    const dx = (e.clientX - drag.x) * 0.01, dy = (e.clientY - drag.y) * 0.01;
    drag.x = e.clientX; drag.y = e.clientY;
    if (dx === 0 && dy === 0) return;
    drag.moved = true;
    const c = state.cam;
    if (drag.light) {
      const l = state.lights[0];
      if (l.kind === "sphere") l.vector = orbit(l.vector, c.target, dx, -dy, c.up);
      else l.vector = vnorm(orbit(l.vector, [0, 0, 0], dx, -dy, c.up));
    } else {
      c.pos = orbit(c.pos, c.target, -dx, dy, c.up);
    }
    redraw();
  });
  canvas.addEventListener("pointerup", (e) => {
    if (drag && !drag.moved) {
      const rect = canvas.getBoundingClientRect();
      inspect(Math.floor(e.clientX - rect.left), Math.floor(e.clientY - rect.top));
    }
    drag = null;
  });
  canvas.addEventListener("wheel", (e) => {
    e.preventDefault();
    const c = state.cam;
    c.pos = vadd(c.target, vscale(vsub(c.pos, c.target), Math.exp(e.deltaY * 0.001)));
    redraw();
  }, { passive: false });

  function selectShape(name) {
    state.shape = name;
    setCamera(shapes[name].camera);
    state.lights = D.lights.map((l) => ({ ...l, vector: l.vector.slice() }));
    redraw();
  }
  const shapeSel = document.getElementById("shape");
  for (const name of Object.keys(shapes)) shapeSel.add(new Option(name, name));
  shapeSel.addEventListener("change", () => selectShape(shapeSel.value));
  const tileSel = document.getElementById("tile");
  tileSel.addEventListener("change", () => { state.exemplar = tileSel.value === "exemplar" ? 1 : 0; redraw(); });
  const expo = document.getElementById("exposure");
  expo.addEventListener("input", () => { state.exposure = 2 ** Number(expo.value); redraw(); });

  document.getElementById("held").textContent =
    `${M.conditions_held} of ${M.conditions_total} conditions held (budget ${M.budget}): ` +
    `${M.view_directions.length} view x ${M.light_directions.length} light directions; ` +
    `${M.dropped_light_directions.length} light directions dropped` +
    (M.dropped_light_directions.length ? ": " + M.dropped_light_directions.map((d) => `(${d[0].toFixed(0)}, ${d[1].toFixed(0)})`).join(" ") : "");

  // ------------------------------------------------------------------ the page's API (tests, bench)
  api.shapes = Object.keys(shapes);
  api.select = (name) => { shapeSel.value = name; selectShape(name); draw(); };
  api.setCamera = (c) => { setCamera(c); draw(); };
  api.setLights = (ls) => { state.lights = ls.map((l) => ({ ...l })); draw(); };
  api.setTile = (mode) => { tileSel.value = mode; state.exemplar = mode === "exemplar" ? 1 : 0; draw(); };
  api.setExposure = (stops) => { expo.value = stops; state.exposure = 2 ** stops; draw(); };
  api.inspect = inspect;
  api.state = state;
  api.benchFrames = (count) => {
    const t0 = performance.now();
    for (let i = 0; i < count; i++) draw();
    return (performance.now() - t0) / count;
  };
  selectShape(D.initial_shape);
  shapeSel.value = D.initial_shape;
  draw();
  api.loadMs = performance.now();
  api.ready = true;
})();
