// flightschool replay player: decodes the embedded episodes and plays them in a 2D canvas side
// view (planar worlds) or a three.js perspective view (3D worlds). Written for this project;
// three.js is vendored (MIT). The page reports its state in data- attributes on <body> for
// headless-browser tests: state, errors, episode, frame, frames, outcomeShown, expectedOutcome,
// ink (non-background pixels of the view), plotInk.
"use strict";

const TERM_COLOURS = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#17becf"];
const W = 760, H = 560;

async function unpack(b64) {
  const text = b64.trim();
  const bin = Uint8Array.from(atob(text), (c) => c.charCodeAt(0));
  const stream = new Blob([bin]).stream().pipeThrough(new DecompressionStream("gzip"));
  return await new Response(stream).text();
}

function decodeEpisode(ep, scales, dt, stride) {
  const ch = {};
  for (const [name, deltas] of Object.entries(ep.ch)) {
    const s = scales[name] || 100;
    const out = new Float64Array(deltas.length);
    let acc = 0;
    for (let i = 0; i < deltas.length; i++) { acc += deltas[i]; out[i] = acc / s; }
    ch[name] = out;
  }
  const frames = ch.x.length;
  const times = new Float64Array(frames);
  for (let j = 0; j < frames; j++) times[j] = Math.min(j * stride, ep.steps) * dt;
  return Object.assign({}, ep, { ch, frames, times, duration: ep.steps * dt });
}

function fmt(v, d) { return (Math.abs(v) < 1e-9 ? 0 : v).toFixed(d); }
function outcomeLabel(o) { return o.replace(/_/g, " "); }

class Player {
  constructor(data) {
    this.data = data;
    this.scene = data.scene;
    this.dim = data.scene.dim;
    this.episodes = data.episodes.map((e) => decodeEpisode(e, data.scales, data.dt, data.stride));
    this.ep = 0; this.t = 0; this.playing = false; this.speed = 1;
    try {
      this.view = this.dim === 3 ? new View3D(this) : new View2D(this);
    } catch (e) {
      // No WebGL (or no canvas): keep the readouts and the plot, say why the view is empty.
      __report("view: " + (e && e.message || e));
      this.view = { draw() {}, episodeChanged() {}, ink() { return 0; } };
    }
    this.plot = document.getElementById("plot");
    this.setupControls();
    this.setupReadouts();
  }

  get episode() { return this.episodes[this.ep]; }

  // Interpolated state at time t: { j (frame at or before t), f (fraction to j + 1), v(name) }.
  sample(t) {
    const e = this.episode;
    const period = this.data.stride * this.data.dt;
    let j = Math.min(Math.floor(t / period + 1e-9), e.frames - 1);
    while (j > 0 && e.times[j] > t) j--;
    const k = Math.min(j + 1, e.frames - 1);
    const span = e.times[k] - e.times[j];
    const f = k > j && span > 0 ? Math.min(Math.max((t - e.times[j]) / span, 0), 1) : 0;
    const v = (name) => {
      const c = e.ch[name];
      if (!c) return 0;
      if (name === "ang") {
        let d = c[k] - c[j];
        d -= 2 * Math.PI * Math.round(d / (2 * Math.PI));
        return c[j] + f * d;
      }
      if (name === "tg") return c[j];
      return c[j] + f * (c[k] - c[j]);
    };
    const atEnd = t >= e.duration - 1e-9;
    return { j: atEnd ? e.frames - 1 : j, f, k, v, atEnd };
  }

  quat(s) {
    const e = this.episode, j = s.j, k = s.k, f = s.f;
    const a = [e.ch.qx[j], e.ch.qy[j], e.ch.qz[j], e.ch.qw[j]];
    let b = [e.ch.qx[k], e.ch.qy[k], e.ch.qz[k], e.ch.qw[k]];
    if (a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3] < 0) b = b.map((x) => -x);
    const q = a.map((x, i) => x + f * (b[i] - x));
    const n = Math.hypot(q[0], q[1], q[2], q[3]) || 1;
    return q.map((x) => x / n);
  }

  setupControls() {
    const $ = (id) => document.getElementById(id);
    this.playBtn = $("play"); this.slider = $("slider"); this.picker = $("episode");
    this.episodes.forEach((e, i) => {
      const o = document.createElement("option");
      o.value = String(i);
      const tg = this.scene.vehicle === "lander" ? "" : `, ${e.targets} targets`;
      o.textContent = `episode ${i + 1}: ${outcomeLabel(e.outcome)}${e.success ? " ✓" : ""} (return ${e.return.toFixed(1)}${tg})`;
      this.picker.appendChild(o);
    });
    this.playBtn.onclick = () => this.toggle();
    $("speed").onchange = (ev) => { this.speed = parseFloat(ev.target.value); };
    this.slider.oninput = () => { this.pause(); this.seek(this.slider.value / 1000 * this.episode.duration); };
    this.picker.onchange = () => this.select(parseInt(this.picker.value, 10));
    $("prev").onclick = () => this.select((this.ep + this.episodes.length - 1) % this.episodes.length);
    $("next").onclick = () => this.select((this.ep + 1) % this.episodes.length);
    document.addEventListener("keydown", (ev) => {
      if (ev.code === "Space" && ev.target.tagName !== "SELECT") { ev.preventDefault(); this.toggle(); }
    });
  }

  setupReadouts() {
    const rows = [["time", "time"], ["position", "pos"], ["speed", "spd"], ["tilt", "tilt"]];
    if (this.episodes[0].ch.fuel) rows.push(["fuel", "fuel"]);
    if (this.episodes[0].ch.tg && !this.episodes[0].geometry.reference) rows.push([this.scene.vehicle === "quadrotor" && this.data.world !== "waypoints3d-quadrotor" ? "goals passed" : "targets reached", "tg"]);
    rows.push(["return so far", "ret"], ["outcome", "outcome"], ["episode seed", "seed"]);
    const table = document.getElementById("rtable");
    this.cells = {};
    for (const [label, key] of rows) {
      const tr = document.createElement("tr");
      const a = document.createElement("td"); a.textContent = label;
      const b = document.createElement("td"); b.id = key === "outcome" ? "outcome" : "r-" + key;
      tr.append(a, b); table.appendChild(tr); this.cells[key] = b;
    }
    const act = document.getElementById("act");
    act.innerHTML = "<div style='font-size:12px;color:#555;margin-bottom:2px'>actuator commands</div>";
    this.bars = (this.scene.actuators || []).map((name) => {
      const row = document.createElement("div"); row.className = "bar";
      const n = document.createElement("span"); n.className = "name"; n.textContent = name;
      const track = document.createElement("div"); track.className = "track";
      const fill = document.createElement("div"); fill.className = "fill"; track.appendChild(fill);
      const val = document.createElement("span"); val.style.width = "40px";
      row.append(n, track, val); act.appendChild(row);
      return { fill, val };
    });
  }

  toggle() { this.playing ? this.pause() : this.play(); }
  play() {
    if (this.t >= this.episode.duration - 1e-9) this.t = 0;
    this.playing = true; this.playBtn.textContent = "❚❚ pause"; this.last = performance.now();
  }
  pause() { this.playing = false; this.playBtn.textContent = "▶ play"; }
  select(i) {
    this.ep = i; this.picker.value = String(i); this.t = 0;
    this.view.episodeChanged();
    this.render();
  }
  seek(t) { this.t = Math.min(Math.max(t, 0), this.episode.duration); this.render(); }

  tick(now) {
    if (this.playing) {
      const dtReal = Math.min((now - this.last) / 1000, 0.25);
      this.last = now;
      this.t += dtReal * this.speed;
      if (this.t >= this.episode.duration) { this.t = this.episode.duration; this.pause(); }
      this.render();
    }
    requestAnimationFrame((n) => this.tick(n));
  }

  render() {
    const e = this.episode, s = this.sample(this.t), c = this.cells;
    this.view.draw(s);
    this.slider.value = String(Math.round(e.duration > 0 ? this.t / e.duration * 1000 : 0));
    c.time.textContent = `${fmt(this.t, 2)} s of ${fmt(e.duration, 2)} s`;
    c.pos.textContent = this.dim === 3
      ? `(${fmt(s.v("x"), 2)}, ${fmt(s.v("y"), 2)}, ${fmt(s.v("z"), 2)}) m`
      : `(${fmt(s.v("x"), 2)}, ${fmt(s.v("y"), 2)}) m`;
    c.spd.textContent = `${fmt(s.v("spd"), 2)} m/s`;
    c.tilt.textContent = `${fmt(s.v("tilt"), 1)}°`;
    if (c.fuel) c.fuel.textContent = `${fmt(s.v("fuel"), 0)} of ${this.scene.fuel}`;
    if (c.tg) c.tg.textContent = String(Math.round(s.v("tg")));
    let ret = 0;
    this.data.terms.forEach((_, i) => { ret += s.v("r" + i); });
    c.ret.textContent = fmt(ret, 2);
    const shown = s.atEnd ? e.outcome : "in flight";
    c.outcome.textContent = s.atEnd ? outcomeLabel(e.outcome) + (e.success ? " (success)" : "") : "in flight";
    c.outcome.className = s.atEnd ? e.outcome : "";
    c.seed.textContent = e.seed;
    const [lo, hi] = this.scene.range || [0, 1];
    this.bars.forEach((b, i) => {
      const v = s.v("a" + i);
      if (lo < 0) {
        const x = (v - lo) / (hi - lo);
        b.fill.style.left = `${Math.min(x, 0.5) * 100}%`;
        b.fill.style.width = `${Math.abs(x - 0.5) * 100}%`;
      } else {
        b.fill.style.left = "0"; b.fill.style.width = `${Math.min(Math.max(v, 0), 1) * 100}%`;
      }
      b.val.textContent = fmt(v, 2);
    });
    this.drawPlot();
    const d = document.body.dataset;
    d.episode = String(this.ep); d.frame = String(s.j); d.frames = String(e.frames);
    d.time = fmt(this.t, 3); d.outcomeShown = shown; d.expectedOutcome = e.outcome;
  }

  drawPlot() {
    const cv = this.plot, g = cv.getContext("2d"), e = this.episode, terms = this.data.terms;
    const w = cv.width, h = cv.height, L = 44, R = 8, B = 20, T = 12 + Math.ceil((terms.length + 1) / 2) * 13;
    g.fillStyle = "#fff"; g.fillRect(0, 0, w, h);
    const total = new Float64Array(e.frames);
    terms.forEach((_, i) => { const c = e.ch["r" + i]; for (let j = 0; j < e.frames; j++) total[j] += c[j]; });
    let lo = 0, hi = 0;
    const series = terms.map((_, i) => e.ch["r" + i]).concat([total]);
    for (const c of series) for (const v of c) { lo = Math.min(lo, v); hi = Math.max(hi, v); }
    if (hi - lo < 1e-6) { hi += 1; lo -= 1; }
    const pad = (hi - lo) * 0.06; lo -= pad; hi += pad;
    const X = (t) => L + (w - L - R) * (e.duration > 0 ? t / e.duration : 0);
    const Y = (v) => T + (h - T - B) * (1 - (v - lo) / (hi - lo));
    g.strokeStyle = "#ccc"; g.lineWidth = 1; g.beginPath(); g.moveTo(L, Y(0)); g.lineTo(w - R, Y(0)); g.stroke();
    g.strokeStyle = "#888"; g.strokeRect(L, T, w - L - R, h - T - B);
    g.fillStyle = "#555"; g.font = "11px sans-serif"; g.textAlign = "right";
    g.fillText(fmt(hi - pad, 1), L - 3, T + 9); g.fillText(fmt(lo + pad, 1), L - 3, h - B);
    g.textAlign = "center"; g.fillText("0 s", L, h - 5); g.fillText(`${fmt(e.duration, 1)} s`, w - R - 12, h - 5);
    series.forEach((c, i) => {
      g.strokeStyle = i < terms.length ? TERM_COLOURS[i % TERM_COLOURS.length] : "#000";
      g.lineWidth = i < terms.length ? 1.6 : 1; g.setLineDash(i < terms.length ? [] : [4, 3]);
      g.beginPath();
      for (let j = 0; j < e.frames; j++) { const x = X(e.times[j]), y = Y(c[j]); j ? g.lineTo(x, y) : g.moveTo(x, y); }
      g.stroke();
    });
    g.setLineDash([]);
    g.strokeStyle = "#000"; g.lineWidth = 1; g.beginPath(); g.moveTo(X(this.t), T); g.lineTo(X(this.t), h - B); g.stroke();
    g.textAlign = "left"; g.font = "11px sans-serif";
    const names = terms.concat(["return"]);
    const s = this.sample(this.t);
    names.forEach((n, i) => {
      const val = i < terms.length ? s.v("r" + i) : terms.reduce((a, _, k) => a + s.v("r" + k), 0);
      g.fillStyle = i < terms.length ? TERM_COLOURS[i % TERM_COLOURS.length] : "#000";
      g.fillText(`${n} ${fmt(val, 2)}`, L + (i % 2) * 170, 11 + Math.floor(i / 2) * 13);
    });
  }

  // Non-background pixels of the view and the plot, for the headless test.
  report() {
    const d = document.body.dataset;
    d.ink = String(this.view.ink());
    const g = this.plot.getContext("2d");
    const px = g.getImageData(0, 0, this.plot.width, this.plot.height).data;
    let n = 0;
    for (let i = 0; i < px.length; i += 4) if (px[i] + px[i + 1] + px[i + 2] < 720) n++;
    d.plotInk = String(n);
  }
}

// ---- 2D: a side view to scale on a canvas ----
class View2D {
  constructor(p) {
    this.p = p; const sc = p.scene;
    const dpr = window.devicePixelRatio || 1;
    this.cv = document.createElement("canvas");
    this.cv.width = W * dpr; this.cv.height = H * dpr;
    this.cv.style.width = W + "px"; this.cv.style.height = H + "px";
    document.getElementById("view").prepend(this.cv);
    this.g = this.cv.getContext("2d"); this.g.scale(dpr, dpr);
    const m = sc.margin || 0.3;
    this.box = sc.vehicle === "lander"
      ? [-m, 0, sc.width + m, sc.height + m]
      : [-0.3, -0.3, sc.width + 0.3, sc.height + 0.3];
    const [x0, y0, x1, y1] = this.box;
    this.k = Math.min((W - 20) / (x1 - x0), (H - 20) / (y1 - y0));
    this.ox = (W - this.k * (x1 - x0)) / 2 - this.k * x0;
    this.oy = (H + this.k * (y1 - y0)) / 2 + this.k * y0;
    document.getElementById("hint").textContent = "side view to scale; trail = path so far";
  }
  X(x) { return this.ox + this.k * x; }
  Y(y) { return this.oy - this.k * y; }
  episodeChanged() {}
  draw(s) {
    const g = this.g, sc = this.p.scene, e = this.p.episode, k = this.k;
    g.setTransform(1, 0, 0, 1, 0, 0); g.scale(window.devicePixelRatio || 1, window.devicePixelRatio || 1);
    g.fillStyle = "#fff"; g.fillRect(0, 0, W, H);
    // grid every metre
    g.strokeStyle = "#eef"; g.lineWidth = 1;
    for (let x = Math.ceil(this.box[0]); x <= this.box[2]; x++) { g.beginPath(); g.moveTo(this.X(x), this.Y(this.box[1])); g.lineTo(this.X(x), this.Y(this.box[3])); g.stroke(); }
    for (let y = Math.ceil(this.box[1]); y <= this.box[3]; y++) { g.beginPath(); g.moveTo(this.X(this.box[0]), this.Y(y)); g.lineTo(this.X(this.box[2]), this.Y(y)); g.stroke(); }
    // world and out-of-bounds lines
    g.strokeStyle = "#999"; g.setLineDash([6, 4]);
    g.strokeRect(this.X(0), this.Y(sc.height), k * sc.width, k * sc.height);
    if (sc.vehicle === "lander") {
      g.strokeStyle = "#d88";
      g.strokeRect(this.X(-sc.margin), this.Y(sc.height + sc.margin), k * (sc.width + 2 * sc.margin), k * (sc.height + sc.margin));
    }
    g.setLineDash([]);
    if (sc.vehicle === "lander") {
      g.fillStyle = "#b89a6a"; g.fillRect(this.X(this.box[0]), this.Y(sc.ground), k * (this.box[2] - this.box[0]), k * sc.ground);
      g.fillStyle = "#6a9a4a"; g.fillRect(this.X(this.box[0]), this.Y(sc.ground), k * (this.box[2] - this.box[0]), 3);
      const [px, py] = e.geometry.platform, [hx, hy] = sc.platform_half;
      g.fillStyle = "#556"; g.fillRect(this.X(px - hx), this.Y(py + hy), 2 * hx * k, 2 * hy * k);
      g.fillStyle = "#fc0"; g.fillRect(this.X(px - hx), this.Y(py + hy), 2 * hx * k, 3);
      g.strokeStyle = "#889"; g.lineWidth = 2; g.beginPath(); g.moveTo(this.X(px), this.Y(py - hy)); g.lineTo(this.X(px), this.Y(sc.ground)); g.stroke();
    } else {
      const cur = Math.round(s.v("tg"));
      e.geometry.targets.forEach(([tx, ty], i) => {
        g.beginPath(); g.arc(this.X(tx), this.Y(ty), sc.reach_radius * k, 0, 2 * Math.PI);
        g.fillStyle = i < cur ? "rgba(120,120,120,0.25)" : i === cur ? "rgba(40,170,60,0.35)" : "rgba(40,170,60,0.08)";
        g.fill(); g.strokeStyle = i < cur ? "#999" : "#2a6"; g.lineWidth = i === cur ? 2 : 1; g.stroke();
        g.fillStyle = "#333"; g.font = "13px sans-serif"; g.textAlign = "center"; g.fillText(String(i + 1), this.X(tx), this.Y(ty) + 4);
      });
    }
    // trail
    g.strokeStyle = "rgba(31,119,180,0.7)"; g.lineWidth = 2; g.beginPath();
    for (let j = 0; j <= s.j; j++) { const x = this.X(e.ch.x[j]), y = this.Y(e.ch.y[j]); j ? g.lineTo(x, y) : g.moveTo(x, y); }
    g.lineTo(this.X(s.v("x")), this.Y(s.v("y"))); g.stroke();
    // vehicle
    const [bx, by] = sc.body_half, ang = s.v("ang");
    g.save(); g.translate(this.X(s.v("x")), this.Y(s.v("y"))); g.rotate(-ang); g.scale(k, -k);
    const flame = (x, y, len, w) => {
      if (len <= 0.001) return;
      g.beginPath(); g.moveTo(x - w, y); g.lineTo(x + w, y); g.lineTo(x, y - len); g.closePath();
      g.fillStyle = "rgba(255,120,0,0.85)"; g.fill();
    };
    if (sc.vehicle === "lander") {
      flame(0, -by, 0.45 * s.v("a0"), 0.07);
      flame(-bx + 0.04, -by, 0.22 * s.v("a1"), 0.035);
      flame(bx - 0.04, -by, 0.22 * s.v("a2"), 0.035);
      g.fillStyle = "#345"; g.fillRect(-bx, -by, 2 * bx, 2 * by);
      g.fillStyle = "#8cf"; g.fillRect(-bx * 0.35, 0, bx * 0.7, by * 0.8);
    } else {
      const arm = sc.arm;
      g.fillStyle = "#345"; g.fillRect(-arm, -by, 2 * arm, 2 * by);
      [[-arm, s.v("a0")], [arm, s.v("a1")]].forEach(([x, v]) => {
        g.fillStyle = "#222"; g.fillRect(x - 0.12, by, 0.24, 0.03);
        g.fillStyle = "rgba(255,120,0,0.8)"; g.fillRect(x - 0.025, by + 0.03, 0.05, 0.6 * v);
      });
    }
    g.restore();
    // scale bar
    g.strokeStyle = "#333"; g.lineWidth = 2; g.beginPath(); g.moveTo(W - 50 - k, H - 14); g.lineTo(W - 50, H - 14); g.stroke();
    g.fillStyle = "#333"; g.font = "12px sans-serif"; g.textAlign = "left"; g.fillText("1 m", W - 44, H - 10);
  }
  ink() {
    const g = this.g, px = g.getImageData(0, 0, this.cv.width, this.cv.height).data;
    let n = 0;
    for (let i = 0; i < px.length; i += 4) if (px[i] + px[i + 1] + px[i + 2] < 700) n++;
    return n;
  }
}

// ---- 3D: three.js perspective view you can orbit (drag) and zoom (wheel) ----
class View3D {
  constructor(p) {
    this.p = p; const sc = p.scene, T = window.THREE;
    if (!T) throw new Error("three.js did not load");
    const r = this.renderer = new T.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
    r.setPixelRatio(window.devicePixelRatio || 1); r.setSize(W, H);
    document.getElementById("view").prepend(r.domElement);
    const scene = this.scene = new T.Scene();
    scene.background = new T.Color(0xeef2f6);
    const cam = this.camera = new T.PerspectiveCamera(45, W / H, 0.02, 200);
    cam.up.set(0, 0, 1);
    scene.add(new T.HemisphereLight(0xffffff, 0x667755, 1.6));
    const sun = new T.DirectionalLight(0xffffff, 1.6); sun.position.set(3, -4, 8); scene.add(sun);
    const [x0, y0, z0] = sc.bounds_min, [x1, y1, z1] = sc.bounds_max;
    const span = Math.max(x1 - x0, y1 - y0, 2);
    // ground and grid (1 m)
    const ground = new T.Mesh(new T.PlaneGeometry(span * 2, span * 2), new T.MeshStandardMaterial({ color: 0xc9d3bd }));
    ground.position.set((x0 + x1) / 2, (y0 + y1) / 2, 0); scene.add(ground);
    const grid = new T.GridHelper(Math.ceil(span * 2), Math.ceil(span * 2), 0x778866, 0xa4ae98);
    grid.rotation.x = Math.PI / 2; grid.position.set((x0 + x1) / 2, (y0 + y1) / 2, 0.002); scene.add(grid);
    // bounds
    const bmin = new T.Vector3(x0, y0, Math.max(z0, 0)), bmax = new T.Vector3(x1, y1, z1);
    scene.add(new T.Box3Helper(new T.Box3(bmin, bmax), 0xcc8888));
    if (sc.target_min) scene.add(new T.Box3Helper(new T.Box3(new T.Vector3(...sc.target_min), new T.Vector3(...sc.target_max)), 0x99bb99));
    // obstacles
    for (const o of sc.obstacles || []) { const m = this.obstacleMesh(o); if (m) scene.add(m); }
    this.targets = new T.Group(); scene.add(this.targets);
    // trail, shadow and drop line
    this.trailGeom = new T.BufferGeometry();
    this.trail = new T.Line(this.trailGeom, new T.LineBasicMaterial({ color: 0x1f77b4 }));
    scene.add(this.trail);
    this.shadow = new T.Mesh(new T.RingGeometry(0, 0.12, 24), new T.MeshBasicMaterial({ color: 0x333333, transparent: true, opacity: 0.35 }));
    scene.add(this.shadow);
    this.dropGeom = new T.BufferGeometry(); this.dropGeom.setAttribute("position", new T.Float32BufferAttribute(new Float32Array(6), 3));
    this.drop = new T.Line(this.dropGeom, new T.LineBasicMaterial({ color: 0x777777 })); scene.add(this.drop);
    this.vehicle = this.buildVehicle(); scene.add(this.vehicle);
    // orbit camera
    this.centre = new T.Vector3((x0 + x1) / 2, (y0 + y1) / 2, Math.min(1.0, z1 / 2));
    this.az = -Math.PI / 2 + 0.5; this.el = 0.5; this.dist = span * 1.3;
    this.setupOrbit();
    document.getElementById("hint").textContent =
      "drag: orbit · shift-drag: pan · wheel: zoom" + (sc.draw_scale > 1 ? ` · vehicle drawn ×${sc.draw_scale}` : "");
    this.episodeChanged();
  }

  buildVehicle() {
    const T = window.THREE, sc = this.p.scene, g = new T.Group(), s = sc.draw_scale || 1;
    const dark = new T.MeshStandardMaterial({ color: 0x334455 });
    this.rotors = []; this.sticks = []; this.elevons = [];
    const rotorMat = () => new T.MeshStandardMaterial({ color: 0x888888, transparent: true, opacity: 0.85 });
    const stickMat = new T.MeshBasicMaterial({ color: 0xff7a00 });
    const addRotor = (x, y, z, radius) => {
      const disc = new T.Mesh(new T.CylinderGeometry(radius, radius, radius * 0.08, 24), rotorMat());
      disc.rotation.x = Math.PI / 2; disc.position.set(x, y, z); g.add(disc); this.rotors.push(disc);
      const stick = new T.Mesh(new T.CylinderGeometry(radius * 0.08, radius * 0.08, 1, 8), stickMat);
      stick.rotation.x = Math.PI / 2; stick.position.set(x, y, z); g.add(stick); this.sticks.push({ mesh: stick, x, y, z, len: radius * 4 });
    };
    if (sc.vehicle === "quadrotor") {
      const a = sc.arm * s, d = a / Math.SQRT2;
      for (const ang of [Math.PI / 4, -Math.PI / 4]) {
        const arm = new T.Mesh(new T.BoxGeometry(2 * a, a * 0.12, a * 0.08), dark);
        arm.rotation.z = ang; g.add(arm);
      }
      g.add(new T.Mesh(new T.BoxGeometry(a * 0.6, a * 0.4, a * 0.25), dark));
      const nose = new T.Mesh(new T.ConeGeometry(a * 0.12, a * 0.4, 12), new T.MeshBasicMaterial({ color: 0xd62728 }));
      nose.rotation.z = -Math.PI / 2; nose.position.set(a * 0.5, 0, 0); g.add(nose);
      for (const [x, y] of [[d, d], [d, -d], [-d, -d], [-d, d]]) addRotor(x, y, a * 0.1, a * 0.55);
    } else {
      g.scale.setScalar(s);
      const [hx, hy, hz] = sc.body_half;
      const wing = new T.Mesh(new T.BoxGeometry(2 * hx, 2 * hy, 2 * hz), new T.MeshStandardMaterial({ color: 0x3b6ea8 }));
      g.add(wing);
      const belly = new T.Mesh(new T.BoxGeometry(0.004, 2 * hy * 0.98, 2 * hz * 0.9), new T.MeshBasicMaterial({ color: 0xf0c040 }));
      belly.position.set(hx + 0.002, 0, 0); g.add(belly);
      for (const side of [1, -1]) addRotor(0, side * sc.rotor_offset, hz + 0.01, 0.07);
      for (const side of [1, -1]) {
        const pivot = new T.Group(); pivot.position.set(0, side * sc.elevon_offset, -hz);
        const flap = new T.Mesh(new T.BoxGeometry(hx * 0.8, 0.16, 0.06), new T.MeshStandardMaterial({ color: 0xd0d0d0 }));
        flap.position.set(0, 0, -0.03); pivot.add(flap); g.add(pivot); this.elevons.push(pivot);
      }
    }
    return g;
  }

  setupOrbit() {
    const el = this.renderer.domElement;
    let drag = null;
    el.addEventListener("pointerdown", (e) => { drag = { x: e.clientX, y: e.clientY, pan: e.shiftKey || e.button === 2 }; el.setPointerCapture(e.pointerId); });
    el.addEventListener("pointerup", () => { drag = null; });
    el.addEventListener("contextmenu", (e) => e.preventDefault());
    el.addEventListener("pointermove", (e) => {
      if (!drag) return;
      const dx = e.clientX - drag.x, dy = e.clientY - drag.y; drag.x = e.clientX; drag.y = e.clientY;
      if (drag.pan) {
        const T = window.THREE, k = this.dist * 0.0015;
        const right = new T.Vector3(-Math.sin(this.az), Math.cos(this.az), 0);
        this.centre.addScaledVector(right, -dx * k); this.centre.z += dy * k;
      } else {
        this.az -= dx * 0.008; this.el = Math.min(Math.max(this.el + dy * 0.008, -0.2), 1.5);
      }
      this.p.render();
    });
    el.addEventListener("wheel", (e) => { e.preventDefault(); this.dist = Math.min(Math.max(this.dist * Math.exp(e.deltaY * 0.001), 0.3), 60); this.p.render(); }, { passive: false });
  }

  obstacleMesh(o) {
    const T = window.THREE;
    const grey = this.grey || (this.grey = new T.MeshStandardMaterial({ color: 0x8a8f99, roughness: 0.8 }));
    let m;
    if (o.shape === "box") m = new T.Mesh(new T.BoxGeometry(2 * o.half_extents[0], 2 * o.half_extents[1], 2 * o.half_extents[2]), grey);
    else if (o.shape === "sphere") m = new T.Mesh(new T.SphereGeometry(o.radius, 24, 16), grey);
    else if (o.shape === "cylinder") { m = new T.Mesh(new T.CylinderGeometry(o.radius, o.radius, 2 * o.half_height, 24), grey); m.rotation.x = Math.PI / 2; }
    else if (o.shape === "capsule") { m = new T.Mesh(new T.CapsuleGeometry(o.radius, 2 * o.half_height, 8, 16), grey); m.rotation.x = Math.PI / 2; }
    if (m) m.position.set(...o.centre);
    return m;
  }

  episodeChanged() {
    const T = window.THREE, e = this.p.episode, sc = this.p.scene;
    const pos = new Float32Array(e.frames * 3 + 3);
    for (let j = 0; j < e.frames; j++) { pos[3 * j] = e.ch.x[j]; pos[3 * j + 1] = e.ch.y[j]; pos[3 * j + 2] = e.ch.z[j]; }
    this.trailPos = pos;
    this.trailGeom.setAttribute("position", new T.BufferAttribute(pos, 3));
    this.targets.clear();
    this.targetMeshes = [];
    // A moving reference (track3d): its whole curve as a line, and a marker where it is now.
    this.refMarker = null;
    if (e.geometry.reference) {
      const g = new T.BufferGeometry();
      g.setAttribute("position", new T.Float32BufferAttribute(new Float32Array(e.geometry.reference.flat()), 3));
      this.targets.add(new T.Line(g, new T.LineBasicMaterial({ color: 0xe07000 })));
      this.refMarker = new T.Mesh(new T.SphereGeometry(0.03, 16, 12), new T.MeshStandardMaterial({ color: 0xe07000 }));
      this.targets.add(this.refMarker);
    }
    // A delivery (delivery3d): this episode's obstacles, the two pads, and where it touched down.
    if (e.geometry.obstacles) e.geometry.obstacles.forEach((o) => { const m = this.obstacleMesh(o); if (m) this.targets.add(m); });
    if (e.geometry.pads) {
      e.geometry.pads.forEach((p, i) => {
        const m = new T.Mesh(new T.CircleGeometry(e.geometry.pad_radius, 32), new T.MeshBasicMaterial({ color: i ? 0x2ca02c : 0x888888, transparent: true, opacity: 0.6 }));
        m.position.set(p[0], p[1], 0.003); this.targets.add(m);
      });
      const j = e.frames - 1, good = e.outcome === "delivered";
      if (["delivered", "crashed", "landed_off_pad"].includes(e.outcome) && e.ch.z[j] < 0.2) {
        const m = new T.Mesh(new T.RingGeometry(0.04, 0.07, 24), new T.MeshBasicMaterial({ color: good ? 0x1a7f1a : 0xd62728 }));
        m.position.set(e.ch.x[j], e.ch.y[j], 0.006); this.targets.add(m);
      }
    }
    const list = e.geometry.reference ? [] : e.geometry.goals || e.visited || [];
    list.forEach((t, i) => {
      const last = i === list.length - 1;
      const rad = sc.target_radius || Math.max(sc.goal_radius || 0.1, 0.08);
      const m = new T.Mesh(new T.SphereGeometry(rad, 24, 16), new T.MeshStandardMaterial({ color: e.geometry.goals && last ? 0xe0a000 : 0x2ca02c, transparent: true, opacity: 0.5 }));
      m.position.set(...t); this.targets.add(m); this.targetMeshes.push(m);
    });
  }

  draw(s) {
    const sc = this.p.scene, e = this.p.episode;
    const x = s.v("x"), y = s.v("y"), z = s.v("z");
    this.vehicle.position.set(x, y, z);
    const q = this.p.quat(s); this.vehicle.quaternion.set(q[0], q[1], q[2], q[3]);
    const [lo, hi] = sc.range;
    const nRotors = this.rotors.length;
    for (let i = 0; i < nRotors; i++) {
      const v = s.v("a" + i), u = (v - lo) / (hi - lo);
      this.rotors[i].material.color.setRGB(0.2 + 0.8 * u, 0.35, 1.0 - 0.8 * u);
      const st = this.sticks[i], len = Math.max(st.len * (0.15 + u), 1e-3);
      st.mesh.scale.set(1, len, 1);
      st.mesh.position.set(st.x, st.y, st.z + len / 2);
    }
    this.elevons.forEach((pivot, i) => { pivot.rotation.y = -0.5 * s.v("a" + (2 + i)); });
    // trail up to now
    const p = this.trailPos, n = s.j + 1;
    p[3 * n] = x; p[3 * n + 1] = y; p[3 * n + 2] = z;
    this.trailGeom.attributes.position.needsUpdate = true;
    this.trailGeom.setDrawRange(0, n + 1);
    this.shadow.position.set(x, y, 0.004);
    const d = this.dropGeom.attributes.position.array; d.set([x, y, 0, x, y, z]); this.dropGeom.attributes.position.needsUpdate = true;
    if (this.refMarker) this.refMarker.position.set(s.v("tx"), s.v("ty"), s.v("tz"));
    // targets: reached ones fade, the current one stands out
    const cur = Math.round(s.v("tg"));
    this.targetMeshes.forEach((m, i) => {
      if (e.geometry.goals) { m.material.opacity = 0.45; return; }
      m.visible = i <= cur;
      m.material.opacity = i < cur ? 0.15 : 0.6;
      m.material.color.setHex(i < cur ? 0x888888 : 0x2ca02c);
    });
    const c = this.camera, ce = this.centre;
    c.position.set(ce.x + this.dist * Math.cos(this.el) * Math.cos(this.az), ce.y + this.dist * Math.cos(this.el) * Math.sin(this.az), ce.z + this.dist * Math.sin(this.el));
    c.lookAt(ce);
    this.renderer.render(this.scene, c);
  }

  ink() {
    const gl = this.renderer.getContext(), w = gl.drawingBufferWidth, h = gl.drawingBufferHeight;
    const px = new Uint8Array(w * h * 4);
    gl.readPixels(0, 0, w, h, gl.RGBA, gl.UNSIGNED_BYTE, px);
    const bg = [0xee, 0xf2, 0xf6];
    let n = 0;
    for (let i = 0; i < px.length; i += 4) {
      if (Math.abs(px[i] - bg[0]) + Math.abs(px[i + 1] - bg[1]) + Math.abs(px[i + 2] - bg[2]) > 24) n++;
    }
    return n;
  }
}

function parseHash() {
  const out = {};
  for (const part of location.hash.replace(/^#/, "").split("&")) {
    if (!part) continue;
    const [k, v] = part.split("=");
    out[decodeURIComponent(k)] = v === undefined ? "" : decodeURIComponent(v);
  }
  return out;
}

(async function main() {
  const data = JSON.parse(await unpack(document.getElementById("payload").textContent));
  if (data.scene.dim === 3 && !window.THREE) {
    const s = document.createElement("script");
    s.textContent = await unpack(document.getElementById("three-src").textContent);
    document.head.appendChild(s);
  }
  const p = new Player(data);
  window.replay = p;
  const h = parseHash();
  const ep = Math.min(Math.max(parseInt(h.episode || "1", 10) - 1 || 0, 0), p.episodes.length - 1);
  p.select(ep);
  if ("seek" in h) {
    p.seek(h.seek === "end" ? p.episode.duration : parseFloat(h.seek) || 0);
  } else {
    p.play();
  }
  p.report();
  const d = document.body.dataset;
  d.episodes = String(p.episodes.length); d.dim = String(p.dim); d.world = data.world;
  d.state = "ready";
  requestAnimationFrame((n) => p.tick(n));
})().catch((e) => __report(e && e.stack || e));
