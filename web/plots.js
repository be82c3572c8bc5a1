// flightdeck-cosim: the view's own streaming plots (web/plots.py sends the data).
//
// Each plot is a <div class="fd-plot" data-plot=NAME data-spec=JSON> holding a <canvas>; its
// samples arrive in hidden <i class="fd-data" data-plot=NAME data-epoch=E data-i0=I> elements
// (fixed chunks created once, and one growing tail), each row "t,v1,v2,...;" (an empty value
// is a gap). Samples are kept by index, so a tail resent or a chunk seen twice adds nothing;
// a new epoch (a run restart, a replay seek) replaces the data once it has two samples, so the
// plot never goes blank in between. Plots are redrawn only when their data or size changed.
(function () {
  if (window.fdPlots) return;
  const plots = {}; // name -> {epoch, rows: Map(index -> array), dirty, w, h}
  const seen = new WeakMap(); // element -> the text parsed from it
  const stats = { draws: 0, frames: 0, parsed: 0, ms: 0 };
  window.fdPlots = { plots, stats };

  function plot(name) {
    let p = plots[name];
    if (!p) p = plots[name] = { epoch: -1, rows: new Map(), next: null, dirty: true, w: 0, h: 0 };
    return p;
  }

  function parse(el) {
    const text = el.getAttribute("data-rows") || "";
    if (seen.get(el) === text) return;
    seen.set(el, text);
    stats.parsed++;
    const p = plot(el.getAttribute("data-plot"));
    const epoch = +el.getAttribute("data-epoch");
    let i = +el.getAttribute("data-i0");
    let target;
    if (epoch === p.epoch) target = p.rows;
    else if (epoch > p.epoch) {
      if (!p.next || p.next.epoch !== epoch) p.next = { epoch, rows: new Map() };
      target = p.next.rows;
    } else return; // an element of an older epoch, not removed yet
    for (const r of text.split(";")) {
      if (!r) continue;
      target.set(i++, r.split(",").map((v) => (v === "" ? NaN : +v)));
    }
    // a new epoch replaces the data once it has two samples (or at once if there is none)
    if (p.next && (p.next.rows.size >= 2 || p.rows.size === 0)) {
      p.epoch = p.next.epoch;
      p.rows = p.next.rows;
      p.next = null;
    }
    p.dirty = true;
  }

  function fmt(v) {
    const a = Math.abs(v);
    if (a >= 1000) return v.toFixed(0);
    if (a >= 10) return v.toFixed(0);
    if (a >= 1) return v.toFixed(1);
    return v.toFixed(2);
  }

  function ticks(lo, hi, n) {
    const span = hi - lo;
    if (!(span > 0)) return [lo];
    const raw = span / n;
    const mag = Math.pow(10, Math.floor(Math.log10(raw)));
    const step = [1, 2, 5, 10].map((m) => m * mag).find((s) => s >= raw) || raw;
    const out = [];
    for (let v = Math.ceil(lo / step) * step; v <= hi + 1e-9 * span; v += step) out.push(v);
    return out;
  }

  function draw(div, p, spec, w) {
    const canvas = div.querySelector("canvas");
    const dpr = window.devicePixelRatio || 1;
    const h = Math.round(w / (spec.aspect || 2));
    if (w === 0) return;
    if (canvas.width !== Math.round(w * dpr) || canvas.height !== Math.round(h * dpr)) {
      canvas.width = Math.round(w * dpr);
      canvas.height = Math.round(h * dpr);
      canvas.style.width = w + "px";
      canvas.style.height = h + "px";
    }
    const g = canvas.getContext("2d");
    g.setTransform(dpr, 0, 0, dpr, 0, 0);
    g.clearRect(0, 0, w, h);
    const keys = [...p.rows.keys()].sort((a, b) => a - b);
    const cap = spec.capacity || 1e9;
    while (keys.length > cap) p.rows.delete(keys.shift());
    const rows = keys.map((k) => p.rows.get(k));
    const L = 38, R = 6, T = 18, B = 16;
    const pw = w - L - R, ph = h - T - B;
    g.font = "11px sans-serif";
    g.fillStyle = "#222";
    g.fillText(spec.title, L, 12);
    let x = L + g.measureText(spec.title).width + 10;
    spec.series.forEach((s, j) => {
      if (x > w - 40) return;
      g.fillStyle = s.color;
      g.fillRect(x, 6, 10, 3);
      g.fillStyle = "#444";
      const last = rows.length ? rows[rows.length - 1][j + 1] : NaN;
      const label = s.label + (Number.isFinite(last) ? " " + fmt(last) : "");
      g.fillText(label, x + 13, 12);
      x += 13 + g.measureText(label).width + 10;
    });
    g.strokeStyle = "#ccc";
    g.strokeRect(L, T, pw, ph);
    if (rows.length < 1) return;
    let t0 = rows[0][0], t1 = rows[rows.length - 1][0];
    if (spec.window_s && t1 - t0 < spec.window_s * 0.02) t0 = t1 - spec.window_s * 0.02;
    if (!(t1 > t0)) t1 = t0 + 1;
    let lo = Infinity, hi = -Infinity;
    for (const r of rows)
      for (let j = 1; j < r.length; j++) if (Number.isFinite(r[j])) { lo = Math.min(lo, r[j]); hi = Math.max(hi, r[j]); }
    if (spec.y_min !== undefined) lo = Math.min(lo, spec.y_min);
    if (spec.y_max !== undefined) hi = Math.max(hi, spec.y_max);
    if (!Number.isFinite(lo)) { lo = 0; hi = 1; }
    if (hi - lo < 1e-9) { lo -= 1; hi += 1; }
    const pad = 0.05 * (hi - lo);
    lo -= pad; hi += pad;
    const X = (t) => L + ((t - t0) / (t1 - t0)) * pw;
    const Y = (v) => T + (1 - (v - lo) / (hi - lo)) * ph;
    g.fillStyle = "#666";
    g.strokeStyle = "#eee";
    for (const v of ticks(lo, hi, 4)) {
      const y = Y(v);
      g.beginPath(); g.moveTo(L, y); g.lineTo(L + pw, y); g.stroke();
      g.fillText(fmt(v), 2, y + 4);
    }
    for (const t of ticks(t0, t1, 5)) {
      const xx = X(t);
      g.fillText(fmt(t), xx - 10, h - 3);
    }
    spec.series.forEach((s, j) => {
      g.strokeStyle = s.color;
      g.lineWidth = 1.5;
      g.beginPath();
      let pen = false;
      for (const r of rows) {
        const v = r[j + 1];
        if (!Number.isFinite(v)) { pen = false; continue; }
        const xx = X(r[0]), yy = Y(v);
        if (pen) g.lineTo(xx, yy); else g.moveTo(xx, yy);
        pen = true;
      }
      g.stroke();
      if (rows.length === 1 && Number.isFinite(rows[0][j + 1])) {
        g.fillStyle = s.color; // a single sample: a dot, not an invisible line
        g.fillRect(X(rows[0][0]) - 2, Y(rows[0][j + 1]) - 2, 4, 4);
      }
    });
    stats.draws++;
  }

  const MIN_REDRAW_MS = 100; // a plot is redrawn at most 10 times a second
  function frame(now) {
    const t0 = performance.now();
    stats.frames++;
    for (const el of document.querySelectorAll("i.fd-data")) parse(el);
    for (const div of document.querySelectorAll("div.fd-plot")) {
      const name = div.getAttribute("data-plot");
      const p = plot(name);
      const canvas = div.querySelector("canvas");
      if (!canvas) continue;
      const fresh = !canvas._fd; // mounted again (a tab or a folder opened)
      if (!fresh && !p.dirty && now - (p.sized || 0) < 1000) continue;
      if (!fresh && now - (p.drawn || 0) < MIN_REDRAW_MS) continue;
      const w = div.clientWidth; // a layout read: only when about to draw, or once a second
      p.sized = now;
      if (!fresh && !p.dirty && w === p.w) continue;
      let spec = div._fdSpec;
      if (!spec) spec = div._fdSpec = JSON.parse(div.getAttribute("data-spec"));
      canvas._fd = true;
      draw(div, p, spec, w);
      p.w = w;
      p.drawn = now;
      p.dirty = false;
    }
    stats.ms += performance.now() - t0;
    requestAnimationFrame(frame);
  }
  requestAnimationFrame(frame);
})();
