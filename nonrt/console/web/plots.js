// Live plots and histograms with uPlot (from npm, installed into the build tree). When it is
// missing, loadPlots() returns null and the page says the plots are unavailable.

const WINDOW_S = 30;        // seconds of history on the live plots
const MAX_POINTS = 50 * WINDOW_S + 50;
const DEG = 180 / Math.PI;
const STRUT_COLOURS = ['#2457c5', '#c62828', '#1a7f37', '#b35900', '#7b1fa2', '#00838f'];

export async function loadPlots() {
  let uPlot;
  try {
    uPlot = (await import('/node_modules/uplot/dist/uPlot.esm.js')).default;
  } catch (e) {
    return null;
  }
  const css = document.createElement('link');
  css.rel = 'stylesheet';
  css.href = '/node_modules/uplot/dist/uPlot.min.css';
  document.head.appendChild(css);
  return new Plots(uPlot);
}

function width(el) { return Math.max(300, el.clientWidth || 500); }

class Plots {
  constructor(uPlot) {
    this.uPlot = uPlot;
    this.t = [];
    this.cols = {};
    this.live = [];
    this.dirty = false;
    this.count = 0;
    const line = (label, stroke, extra = {}) => ({ label, stroke, width: 1.5, ...extra });
    const time = { label: 't [s]', value: (u, v) => v == null ? '—' : v.toFixed(2) };
    this.live.push(this.make('plot-speed', 'Speed', 'm/s', [time, line('speed [m/s]', '#2457c5')], ['speed']));
    this.live.push(this.make('plot-steer', 'Steering', 'deg',
      [time, line('steering wheel [deg]', '#2457c5'), line('road wheel ×10 [deg]', '#c62828')], ['sw', 'rw']));
    this.live.push(this.make('plot-lat', 'Lateral acceleration', 'm/s²',
      [time, line('a_y vehicle [m/s²]', '#2457c5'), line('f_y at the head [m/s²]', '#b35900')], ['ay', 'fy']));
    const struts = [time];
    const keys = [];
    for (let i = 0; i < 6; i++) {
      struts.push(line(`strut ${i + 1} set [m]`, STRUT_COLOURS[i]));
      keys.push(`s${i}`);
    }
    for (let i = 0; i < 6; i++) {
      struts.push(line(`strut ${i + 1} meas [m]`, STRUT_COLOURS[i], { dash: [4, 3], width: 1 }));
      keys.push(`m${i}`);
    }
    this.live.push(this.make('plot-struts', 'Platform: strut lengths', 'm', struts, keys, { legend: false }));
    this.hists = {
      wake_latency: this.makeHist('hist-wake', 'Wake-up latency', '#2457c5'),
      compute_time: this.makeHist('hist-compute', 'Compute time per tick', '#1a7f37'),
    };
    window.addEventListener('resize', () => {
      for (const p of [...this.live.map(l => l.u), ...Object.values(this.hists)]) {
        p.setSize({ width: width(p.root.parentElement), height: p.height });
      }
    });
    const draw = () => {
      if (this.dirty) {
        this.dirty = false;
        for (const p of this.live) p.u.setData([this.t, ...p.keys.map(k => this.cols[k])]);
      }
      setTimeout(() => requestAnimationFrame(draw), 100);  // 10 redraws a second are plenty
    };
    requestAnimationFrame(draw);
  }

  make(id, title, unit, series, keys, extra = {}) {
    const el = document.getElementById(id);
    for (const k of keys) this.cols[k] = [];
    const opts = {
      title, width: width(el), height: 220, series,
      scales: { x: { time: false } },
      axes: [{ label: 't [s]', size: 36 }, { label: unit, size: 56 }],
      legend: { show: extra.legend !== false, live: false },
      cursor: { drag: { x: false, y: false } },
    };
    const u = new this.uPlot(opts, [[], ...keys.map(() => [])], el);
    const empty = document.createElement('div');
    empty.className = 'plot-empty';
    empty.textContent = 'waiting for a running core';
    el.appendChild(empty);
    return { u, keys, empty };
  }

  makeHist(id, title, colour) {
    const el = document.getElementById(id);
    const empty = document.createElement('div');
    empty.className = 'plot-empty';
    empty.textContent = 'no samples yet';
    el.appendChild(empty);
    const opts = {
      title, width: width(el), height: 220,
      scales: { x: { time: false }, y: { distr: 3, log: 10 } },
      axes: [{ label: 'µs', size: 36 }, { label: 'count', size: 56 }],
      series: [{ label: 'µs' }, { label: 'ticks', stroke: colour, fill: colour + '55', width: 1,
                                  paths: this.uPlot.paths.stepped({ align: 1 }), spanGaps: false }],
      legend: { show: false },
      cursor: { drag: { x: false, y: false } },
    };
    return new this.uPlot(opts, [[0, 1], [null, null]], el);
  }

  // One sample from the console's 50 Hz stream.
  push(s) {
    if (this.t.length && s.t_s < this.t[this.t.length - 1]) this.reset();  // a new run
    this.t.push(s.t_s);
    const c = this.cols;
    c.speed.push(s.speed_mps);
    c.sw.push(s.steering_wheel_angle_rad * DEG);
    c.rw.push(s.road_wheel_angle_rad * DEG * 10);
    c.ay.push(s.ay_mps2);
    c.fy.push(s.head_fy_mps2);
    for (let i = 0; i < 6; i++) {
      c[`s${i}`].push(s.strut_setpoint_m ? s.strut_setpoint_m[i] : null);
      c[`m${i}`].push(s.strut_measured_m ? s.strut_measured_m[i] : null);
    }
    const t0 = s.t_s - WINDOW_S;
    let drop = 0;
    while (drop < this.t.length && (this.t[drop] < t0 || this.t.length - drop > MAX_POINTS)) drop++;
    if (drop) {
      this.t.splice(0, drop);
      for (const k in c) c[k].splice(0, drop);
    }
    if (this.count++ === 0) for (const p of this.live) p.empty.hidden = true;
    this.dirty = true;
  }

  reset() {
    this.t = [];
    for (const k in this.cols) this.cols[k] = [];
  }

  // The 1 Hz histograms: the non-empty bins, drawn on a dense axis (empty bins are gaps).
  histograms(list) {
    for (const h of list) {
      const u = this.hists[h.name];
      if (!u) continue;
      const empty = u.root.parentElement.querySelector('.plot-empty');
      if (empty) empty.hidden = h.bins.length > 0;
      if (!h.bins.length) { u.setData([[0, 1], [null, null]]); continue; }
      const hi = h.bins[h.bins.length - 1][0] + 2;
      const xs = [], ys = [];
      const byBin = new Map(h.bins);
      for (let b = 0; b <= hi; b++) { xs.push(b); ys.push(byBin.get(b) ?? null); }
      u.setData([xs, ys]);
    }
  }
}
