// cw-safety operator display: live bird's-eye view, alert banner, DANGER sound, watchdog.
// Everything is local: the state streams from the display node as Server-Sent Events.
'use strict';

const COLOURS = {
  outdoor: '#33cc4d', semi_outdoor: '#ff7300', semi_underground: '#9a5a26',
  underground: '#5a4d99',
};
const LEVEL_COLOURS = { CLEAR: '#5fd37f', CAUTION: '#ffc933', DANGER: '#ff2d48', FAULT: '#a070e0' };
const banner = document.getElementById('banner');
const bannerLevel = document.getElementById('banner-level');
const bannerDetail = document.getElementById('banner-detail');
const canvas = document.getElementById('view');
const ctx = canvas.getContext('2d');

// Exposed for the operator's browser console and the headless-browser tests.
window.cw = { state: null, lastAlertMs: null, lastSeq: -1, beeps: 0, events: 0, shown: 'FAULT' };

// --- sound: Web Audio beeps while DANGER (no file fetched) -------------------------------
let audio = null;
function audioContext() {
  if (!audio) {
    const AC = window.AudioContext || window.webkitAudioContext;
    if (AC) audio = new AC();
  }
  return audio;
}
function beep(freq, dur) {
  const ac = audioContext();
  if (!ac) return;
  if (ac.state === 'suspended') ac.resume();
  const osc = ac.createOscillator();
  const gain = ac.createGain();
  osc.type = 'square';
  osc.frequency.value = freq;
  gain.gain.setValueAtTime(0.25, ac.currentTime);
  gain.gain.exponentialRampToValueAtTime(0.001, ac.currentTime + dur);
  osc.connect(gain).connect(ac.destination);
  osc.start();
  osc.stop(ac.currentTime + dur);
  window.cw.beeps += 1;
}
const soundButton = document.getElementById('sound');
soundButton.addEventListener('click', () => {
  const ac = audioContext();
  if (ac) ac.resume().then(() => { soundButton.hidden = true; });
});
setInterval(() => {
  const ac = audioContext();
  soundButton.hidden = !!ac && ac.state === 'running';
}, 1000);

// --- banner ------------------------------------------------------------------------------
function agentLabel(a) { return a.worker_name || ('track ' + a.track_id); }

function decide(now) {
  const st = window.cw.state;
  const watchdogMs = 1000 * ((st && st.watchdog_s) || 1.0);
  if (window.cw.lastAlertMs === null || !st || !st.alerts) {
    return { level: 'FAULT', source: 'watchdog', detail: 'no alert messages yet: protection unknown' };
  }
  const age = now - window.cw.lastAlertMs;
  if (age > watchdogMs) {
    return { level: 'FAULT', source: 'watchdog',
             detail: 'no alert messages for ' + (age / 1000).toFixed(1) + ' s: protection unknown' };
  }
  const al = st.alerts;
  const level = al.level;
  let detail = '';
  if (level === 'FAULT') {
    detail = 'protection degraded: stale ' + (al.faults || 'inputs');
  } else if (level === 'CLEAR') {
    detail = 'no worker near the machine';
  } else {
    const who = (al.agents || []).filter((a) => a.level === level)
      .map((a) => agentLabel(a) + (a.zone ? ' (' + a.zone.replace('_', ' ') + ')' : ''));
    detail = who.join(', ');
  }
  return { level: level, source: 'alerts', detail: detail };
}

let lastBeep = 0;
function renderBanner() {
  const now = performance.now();
  const d = decide(now);
  banner.className = 'banner level-' + d.level;
  banner.dataset.level = d.level;
  banner.dataset.source = d.source;
  bannerLevel.textContent = d.level;
  bannerDetail.textContent = d.detail;
  window.cw.shown = d.level;
  if (d.level === 'DANGER' && now - lastBeep > 600) {
    lastBeep = now;
    beep(880, 0.18);
  }
  const st = window.cw.state;
  document.getElementById('alert-age').textContent = window.cw.lastAlertMs === null ? 'never'
    : ((now - window.cw.lastAlertMs) / 1000).toFixed(1) + ' s ago';
  if (st && st.alerts) {
    document.getElementById('protection').textContent = d.source === 'watchdog' ? 'unknown'
      : st.alerts.protection;
    document.getElementById('faults').textContent = st.alerts.faults || 'none';
    document.getElementById('machine-state').textContent = st.alerts.machine_state || '-';
  }
}
setInterval(renderBanner, 100);

// --- table and activities ----------------------------------------------------------------
function renderLists(st) {
  const tbody = document.querySelector('#agents tbody');
  const status = {};
  for (const t of st.tracks || []) status[t.id] = t.status;
  const rows = ((st.alerts && st.alerts.agents) || []).map((a) => {
    const tr = document.createElement('tr');
    tr.dataset.trackId = a.track_id;
    tr.dataset.level = a.level;
    const cells = [agentLabel(a), a.level, a.zone || '-',
      a.distance_to_bucket_m === null ? '-' : a.distance_to_bucket_m.toFixed(1),
      a.status || status[a.track_id] || '-'];
    cells.forEach((text, i) => {
      const td = document.createElement('td');
      td.textContent = text;
      if (i === 1) td.className = 'lv-' + a.level;
      tr.appendChild(td);
    });
    return tr;
  });
  tbody.replaceChildren(...rows);
  const ul = document.getElementById('activities');
  ul.replaceChildren(...(st.activities || []).map((act) => {
    const li = document.createElement('li');
    li.textContent = '#' + act.agent_id + ' ' + act.text + ' (' + act.subject + ')';
    return li;
  }));
}

// --- bird's-eye view ---------------------------------------------------------------------
function draw(st) {
  const px = Math.round(canvas.clientWidth * (window.devicePixelRatio || 1)) || 800;
  if (canvas.width !== px) { canvas.width = px; canvas.height = px; }
  const W = canvas.width;
  const m = st.machine;
  const cx = m ? m.x : 0, cy = m ? m.y : 0;
  const R = st.view_radius_m || 15;
  const s = W / (2 * R);
  const X = (x) => W / 2 + (x - cx) * s;
  const Y = (y) => W / 2 - (y - cy) * s;
  ctx.clearRect(0, 0, W, W);
  ctx.lineWidth = 1;
  ctx.strokeStyle = '#333';
  ctx.fillStyle = '#777';
  ctx.font = Math.round(W / 60) + 'px sans-serif';
  for (let r = 5; r <= R * 1.5; r += 5) {
    ctx.beginPath(); ctx.arc(X(cx), Y(cy), r * s, 0, 2 * Math.PI); ctx.stroke();
    ctx.fillText(r + ' m', X(cx) + r * s + 3, Y(cy) - 3);
  }
  for (const z of st.zones || []) {
    const col = COLOURS[z.category] || '#ccc';
    for (const ring of z.rings) {
      ctx.beginPath();
      ring.forEach(([x, y], i) => (i ? ctx.lineTo(X(x), Y(y)) : ctx.moveTo(X(x), Y(y))));
      ctx.closePath();
      ctx.globalAlpha = 0.16; ctx.fillStyle = col; ctx.fill();
      ctx.globalAlpha = 1; ctx.strokeStyle = col; ctx.lineWidth = 2; ctx.stroke();
      if (ring.length) {
        ctx.fillStyle = col;
        ctx.fillText(z.name, X(ring[0][0]) + 4, Y(ring[0][1]) - 4);
      }
    }
  }
  if (m) {
    ctx.save();
    ctx.translate(X(m.x), Y(m.y));
    ctx.rotate(-m.yaw);
    ctx.fillStyle = '#f2c200';
    ctx.strokeStyle = '#000';
    ctx.fillRect(-m.body_length_m / 2 * s, -m.body_width_m / 2 * s, m.body_length_m * s,
      m.body_width_m * s);
    ctx.strokeRect(-m.body_length_m / 2 * s, -m.body_width_m / 2 * s, m.body_length_m * s,
      m.body_width_m * s);
    ctx.beginPath(); ctx.moveTo(0, 0); ctx.lineTo(m.body_length_m * s, 0);
    ctx.lineWidth = 3; ctx.stroke();
    ctx.restore();
    if (st.bucket) {
      ctx.strokeStyle = '#f2c200'; ctx.lineWidth = 4;
      ctx.beginPath(); ctx.moveTo(X(m.x), Y(m.y)); ctx.lineTo(X(st.bucket.x), Y(st.bucket.y));
      ctx.stroke();
    }
  }
  if (st.bucket) {
    ctx.fillStyle = '#c98a00'; ctx.strokeStyle = '#000'; ctx.lineWidth = 1;
    ctx.fillRect(X(st.bucket.x) - 0.4 * s, Y(st.bucket.y) - 0.4 * s, 0.8 * s, 0.8 * s);
    ctx.strokeRect(X(st.bucket.x) - 0.4 * s, Y(st.bucket.y) - 0.4 * s, 0.8 * s, 0.8 * s);
  }
  const drawn = new Set();
  const status = {};
  for (const t of st.tracks || []) status[t.id] = t;
  for (const a of (st.alerts && st.alerts.agents) || []) {
    if (a.x === null || a.y === null) continue;
    drawn.add(String(a.track_id));
    person(X(a.x), Y(a.y), LEVEL_COLOURS[a.level] || '#fff', agentLabel(a),
      a.status || (status[a.track_id] || {}).status || '', s);
  }
  for (const t of st.tracks || []) {
    if (drawn.has(String(t.id)) || t.class !== 'worker') continue;
    person(X(t.x), Y(t.y), '#bbb', t.name || ('track ' + t.id), t.status, s);
  }
}
function person(x, y, col, label, status, s) {
  ctx.beginPath(); ctx.arc(x, y, Math.max(5, 0.35 * s), 0, 2 * Math.PI);
  ctx.fillStyle = col; ctx.fill(); ctx.strokeStyle = '#000'; ctx.lineWidth = 1; ctx.stroke();
  ctx.fillStyle = '#fff';
  ctx.fillText(label, x + 0.5 * s, y - 0.3 * s);
  if (status) { ctx.fillStyle = '#bbb'; ctx.fillText(status, x + 0.5 * s, y + 0.6 * s); }
}

// --- stream ------------------------------------------------------------------------------
function onState(st) {
  window.cw.events += 1;
  // A new alert message (not a heartbeat) re-arms the watchdog; so does a server-side age
  // below the limit after a reconnect.
  if (st.alerts_seq !== window.cw.lastSeq && st.alerts_seq > 0) {
    window.cw.lastSeq = st.alerts_seq;
    window.cw.lastAlertMs = performance.now() - 1000 * (st.alerts_age_s || 0);
  }
  window.cw.state = st;
  renderLists(st);
  draw(st);
  renderBanner();
}
function connect() {
  const es = new EventSource('events');
  es.onmessage = (ev) => onState(JSON.parse(ev.data));
  es.onerror = () => { /* EventSource reconnects; the watchdog shows FAULT meanwhile */ };
}
connect();
renderBanner();
