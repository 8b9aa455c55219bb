// The console's page: one WebSocket to the console (status 10 Hz, plot samples 50 Hz,
// histograms 1 Hz, events, replies to commands), a status table, plots, controls, an event log.
import { loadPlots } from './plots.js';

const $ = (id) => document.getElementById(id);
const state = { ws: null, info: null, scenarios: [], nextId: 1, pending: new Map(), plots: null,
                samples: 0, lastStatus: null, run: null };

function esc(s) {
  return String(s ?? '').replace(/[&<>"']/g, (c) => ({ '&': '&amp;', '<': '&lt;', '>': '&gt;', '"': '&quot;', "'": '&#39;' })[c]);
}
function pill(el, text, cls) { el.textContent = text; el.className = `pill pill-${cls}`; }

function connect() {
  const ws = new WebSocket(`${location.protocol === 'https:' ? 'wss' : 'ws'}://${location.host}/ws`);
  state.ws = ws;
  ws.onopen = () => pill($('conn'), 'connected', 'connected');
  ws.onclose = () => {
    pill($('conn'), 'disconnected', 'disconnected');
    for (const [, p] of state.pending) p.reject(new Error('connection lost'));
    state.pending.clear();
    setTimeout(connect, 1000);
  };
  ws.onmessage = (ev) => {
    const m = JSON.parse(ev.data);
    switch (m.type) {
      case 'hello': onHello(m); break;
      case 'status': onStatus(m); break;
      case 'plot': onPlot(m); break;
      case 'histograms': onHistograms(m); break;
      case 'event': addEvent(m); break;
      case 'reply': {
        const p = state.pending.get(m.id);
        if (p) { state.pending.delete(m.id); p.resolve(m); }
        break;
      }
    }
  };
}

function onHello(m) {
  state.info = m;
  $('instance').textContent = `instance ${m.instance} · v${m.version}`;
  $('token-row').hidden = !m.token_required;
  const sel = $('scenario');
  const keep = sel.value;
  sel.innerHTML = '';
  state.scenarios = m.scenarios;
  for (const s of m.scenarios) {
    const o = document.createElement('option');
    o.value = s.file;
    o.textContent = s.error ? `${s.file} (does not load)` : `${s.name} — ${s.duration_s} s`;
    o.disabled = !!s.error;
    sel.appendChild(o);
  }
  if (keep) sel.value = keep;
  else if (m.scenarios.some((s) => s.file === 'demo.toml')) sel.value = 'demo.toml';
  showScenario();
  $('event-log').innerHTML = '';
  for (const e of m.events) addEvent(e);
  if (!m.plots_available) {
    const w = $('plots-unavailable');
    w.hidden = false;
    w.textContent = 'Plots unavailable: the plotting package (uPlot) was not installed when the console was built ' +
      '(npm could not reach its registry). Status, histogram figures, controls and the event log work without it.';
  }
}

function showScenario() {
  const s = state.scenarios.find((x) => x.file === $('scenario').value);
  $('scenario-desc').textContent = s ? (s.error || s.description || s.file) : '';
}

function fmtAge(a) {
  if (a == null) return '—';
  return a < 1 ? `${(a * 1000).toFixed(0)} ms` : `${a.toFixed(1)} s`;
}
function fmtNum(v) {
  return Number.isInteger(v) ? v.toLocaleString('en-US') : v.toFixed(2);
}

function onStatus(m) {
  state.lastStatus = m;
  $('status-time').textContent = m.time_utc.replace('T', ' ').replace('Z', ' UTC');
  const rows = m.processes.map((p) => {
    const stale = p.state === 'alive' && p.heartbeat_age_s != null && p.heartbeat_age_s > 0.5;
    const st = stale ? 'stale' : p.state;
    const counters = p.counters.map(([k, v]) => `${esc(k)} ${fmtNum(v)}`).join(' · ');
    const detail = p.detail ? `<div>${esc(p.detail)}</div>` : '';
    return `<tr data-name="${esc(p.name)}" data-state="${esc(p.state)}" data-heartbeat="${p.heartbeat}">` +
      `<td>${esc(p.name)}</td><td><span class="pill pill-${esc(st)}">${esc(st)}</span></td>` +
      `<td class="num">${p.pid || '—'}</td><td class="num hb">${p.heartbeat ? p.heartbeat.toLocaleString('en-US') : '—'}</td>` +
      `<td class="num">${fmtAge(p.heartbeat_age_s)}</td>` +
      `<td class="fault">${p.faults.map(esc).join(', ')}</td><td class="counters">${counters}${detail}</td></tr>`;
  });
  $('status-body').innerHTML = rows.join('');
  const r = m.run;
  state.run = r;
  const running = r && r.state === 'running';
  if (r) pill($('run-badge'), `run ${r.state}`, r.state); else pill($('run-badge'), 'no run', 'unknown');
  $('estop-badge').hidden = !m.operator.estop_latched;
  $('start').disabled = !!running;
  $('stop').disabled = !running;
  const kv = $('run-info');
  kv.innerHTML = r ? [['run', r.id], ['state', r.state], ['scenario', r.scenario_name], ['participant', r.participant],
                      ['folder', r.dir], ['operator', m.operator.last || '—']]
    .map(([k, v]) => `<dt>${esc(k)}</dt><dd>${esc(v)}</dd>`).join('') : '';
}

function onPlot(s) {
  state.samples++;
  $('plot-info').textContent = `t = ${s.t_s.toFixed(2)} s · tick ${s.tick.toLocaleString('en-US')} · ${state.samples} samples`;
  $('plot-info').dataset.samples = state.samples;
  $('plot-info').dataset.tick = s.tick;
  if (state.plots) state.plots.push(s);
  const note = $('struts-note');
  note.hidden = false;
  note.textContent = s.strut_setpoint_m
    ? `Struts 1–6 (blue, red, green, orange, purple, teal): setpoints solid${s.strut_measured_m ? ', measured by the DAQ dashed' : ''}.` +
      ` Platform ${['HOLD', 'HOMING', 'PARKED', 'RESUMING', 'RUN', 'FAULT'][s.motion_state] ?? '?'}` +
      (s.platform_pose
        ? ` at x ${(s.platform_pose[0] * 1e3).toFixed(0)} y ${(s.platform_pose[1] * 1e3).toFixed(0)} z ${(s.platform_pose[2] * 1e3).toFixed(0)} mm,` +
          ` roll ${(s.platform_pose[3] * 180 / Math.PI).toFixed(2)}° pitch ${(s.platform_pose[4] * 180 / Math.PI).toFixed(2)}° yaw ${(s.platform_pose[5] * 180 / Math.PI).toFixed(2)}°.`
        : '.')
    : 'No strut lengths from this core: with the in-process simulated rig it publishes them only in the telemetry ' +
      'ring, which the console leaves to the recorder; a run with the DAQ link (--rig-set full) shows them.';
}

function onHistograms(m) {
  for (const h of m.histograms) {
    const el = $(h.name === 'wake_latency' ? 'hist-wake-stats' : 'hist-compute-stats');
    el.textContent = h.count
      ? `${h.count.toLocaleString('en-US')} ticks · min ${h.min_us.toFixed(1)} µs · mean ${h.mean_us.toFixed(1)} µs · max ${h.max_us.toFixed(1)} µs` +
        (h.p99_us !== undefined ? ` · p50 ${h.p50_us.toFixed(0)} · p99 ${h.p99_us.toFixed(0)} · p99.9 ${h.p999_us.toFixed(0)} µs (figures from DDS, no bins)` : '') +
        (h.overflow ? ` · ${h.overflow} ≥ 10 ms` : '')
      : 'no samples yet';
  }
  if (state.plots) state.plots.histograms(m.histograms);
}

function addEvent(e) {
  const li = document.createElement('li');
  li.innerHTML = `<span class="t">${esc(e.time_utc.slice(11, 19))}</span><span class="${esc(e.level)}">${esc(e.text)}</span>`;
  const log = $('event-log');
  log.prepend(li);
  while (log.children.length > 200) log.lastChild.remove();
}

function send(cmd) {
  const id = state.nextId++;
  const msg = { ...cmd, id };
  if (state.info && state.info.token_required) msg.token = $('token').value;
  return new Promise((resolve, reject) => {
    if (!state.ws || state.ws.readyState !== WebSocket.OPEN) { reject(new Error('not connected to the console')); return; }
    state.pending.set(id, { resolve, reject });
    state.ws.send(JSON.stringify(msg));
  });
}

async function command(cmd) {
  const out = $('reply');
  out.className = 'reply';
  out.textContent = `${cmd.cmd}…`;
  try {
    const r = await send(cmd);
    out.className = r.ok ? 'reply ok' : 'reply err';
    out.textContent = r.ok ? r.message : r.error;
  } catch (e) {
    out.className = 'reply err';
    out.textContent = e.message;
  }
}

$('scenario').addEventListener('change', showScenario);
$('start').addEventListener('click', () => command({ cmd: 'start', scenario: $('scenario').value,
  participant: $('participant').value.trim(), notes: $('notes').value }));
$('stop').addEventListener('click', () => command({ cmd: 'stop' }));
$('estop').addEventListener('click', () => command({ cmd: 'estop' }));
$('safehome').addEventListener('click', () => command({ cmd: 'safe_home' }));
$('resume').addEventListener('click', () => command({ cmd: 'resume' }));
$('clear').addEventListener('click', () => command({ cmd: 'clear' }));

loadPlots().then((p) => {
  state.plots = p;
  document.body.dataset.plots = p ? 'yes' : 'no';
  if (!p) {
    const w = $('plots-unavailable');
    w.hidden = false;
    if (!w.textContent) w.textContent = 'Plots unavailable: the plotting package (uPlot) could not be loaded.';
  }
});
connect();
