// usvdash operator page: log-in, then the dashboard (video, plots, status, commands, teleop, sim
// environment, 3D scene). Plain ES modules and vendored uPlot; no build step (docs/dashboard.md).
// The safety bar (mode, track quality, alarm, E-STOP) is fixed on screen; Esc presses E-STOP.

import { api, ApiError, showMessage } from './js/api.js';
import { ReconnectingSocket } from './js/socket.js';
import { VideoView, frameSeq } from './js/video.js';
import { startVideo } from './js/webrtc.js';
import { Plots } from './js/plots.js';
import { Teleop } from './js/teleop.js';
import { noteNames, renderQuality, renderStatus } from './js/status.js';
import { Alarm } from './js/alarm.js';
import { VizPanel } from './js/viz.js';
import { RadarView, avoidanceText } from './js/radar.js';
import { ChartPanel } from './js/chart.js';
import { applyRole, bindControls, bindEnvironment, fillEnvironment, fillSelections, syncSelections } from './js/controls.js';
import { replayMode } from './js/replay.js';

const $ = (id) => document.getElementById(id);

// What the browser tests and bench/bench_latency.py read.
const stats = (window.__usvdash = {
  framesShown: 0, lastSeq: -1, latencies_ms: [], lastMeta: null, status: null, role: null,
  telemetryCount: 0, plotUpdates: 0, heartbeatsSent: 0, manualSent: 0, stopsSent: 0,
  alarm: null, alarmBeeps: 0, vizLoaded: false,
});

let role = null;
let replaying = false;  // usvdash replay FILE: the page only watches (js/replay.js)
let status = {};
let sockets = [];
let statusTimer = null;
let started = false;
let alarm = null;
let quality = { quality: 'none', reason: '' };
let chart = null;

function setLink(name, state) {
  const el = $(`link-${name}`);
  el.dataset.state = state;
  el.querySelector('.link-state').textContent = state;  // the word, not only the dot's colour
  el.title = `${name} link: ${state}`;
}

function onStatus(s) {
  // Both sources (telemetry at 20 Hz, REST at 1 Hz and after each command) are per client:
  // the server fills role and you_hold_lease for the caller.
  noteNames(s);
  status = { ...status, ...s };
  stats.status = status;
  renderStatus(status);
  syncSelections(status);
  applyRole(replaying ? 'replay' : role, status);
  if (alarm) alarm.update(status, quality);
  if (chart) chart.setStatus(status);
}

async function refreshStatus() {
  try {
    onStatus(await api('GET', '/api/status'));
  } catch (err) {
    if (err instanceof ApiError && err.status === 401) logout(false, 'session expired: log in again');
  }
}

function showLogin(text) {
  $('dashboard').hidden = true;
  $('login').hidden = false;
  $('role').hidden = true;
  $('logout-btn').hidden = true;
  $('links').hidden = true;  // no link is up before log-in: three red lamps would only alarm
  $('safety-bar').hidden = true;
  $('token-input').focus();
  if (text) showMessage(text);
}

async function logout(callServer, text) {
  sockets.forEach((s) => s.stop());
  sockets = [];
  clearInterval(statusTimer);
  if (callServer) { try { await api('POST', '/api/logout'); } catch { /* already gone */ } }
  if (text) sessionStorage.setItem('usvdash-msg', text);
  location.reload();
}

async function startDashboard(r) {
  role = r;
  stats.role = r;
  $('login').hidden = true;
  $('dashboard').hidden = false;
  const roleEl = $('role');
  roleEl.textContent = r;
  roleEl.className = `role ${r}`;
  roleEl.hidden = false;
  $('logout-btn').hidden = false;
  $('links').hidden = false;
  $('safety-bar').hidden = false;
  applyRole(replaying ? 'replay' : role, status);
  if (started) return;
  started = true;
  replaying = await replayMode();
  if (replaying) {
    roleEl.textContent = `${r}: replay`;
    $('estop-btn').hidden = true;  // nothing to stop in a recording
    $('commands-panel').hidden = true;  // nor to command (the buttons are disabled too)
    $('drive-panel').hidden = true;
    applyRole('replay', status);
  }

  const authLost = (code) => {
    if (code === 4401) logout(false, 'session expired: log in again');
  };
  const operator = () => role === 'operator' && !replaying;
  let control = { send: () => false, open: false };

  const video = new VideoView($('video'), stats, {
    canPick: operator,
    onPick: async (box) => {
      try {
        await api('POST', '/api/target', box);
        showMessage('target picked: the tracker takes over', 'info');
      } catch (err) {
        showMessage(`${err.message} (${err.status || 'network'})`);
      }
      refreshStatus();
    },
    onPoint: async (point) => {  // a click: the server proposes a box around the pixel
      try {
        await api('POST', '/api/target/point', point);
        showMessage('target picked at the click: the tracker takes over', 'info');
      } catch (err) {
        showMessage(`${err.message} (${err.status || 'network'})`);
      }
      refreshStatus();
    },
    onTooSmall: () => showMessage('box under 0.1% of the frame ignored: drag a larger box', 'info'),
    onMeta: (m) => {
      quality = renderQuality(m);  // also the box's label (js/status.js trackView): one source
      stats.track = quality;
      alarm.update(status, quality);
    },
  });
  alarm = new Alarm($('alarm'), stats);
  const plots = new Plots(stats);
  stats.plots = plots;  // the replay timeline refills the plots after a seek (js/replay.js)
  const radar = new RadarView($('radar'), $('radar-caption'), stats, $('radar-panel'));
  chart = new ChartPanel($('chart-panel'), $('chart'), $('chart-follow'), $('chart-caption'), stats);

  // WebRTC first (js/webrtc.js), the JPEG socket when WebRTC fails. ?ack=1: the server adapts this
  // viewer's JPEG video to its link from the acks (docs/api.md).
  const startJpeg = () => {
    const videoSocket = new ReconnectingSocket('/ws/video?ack=1', {
      binary: true,
      onMessage: (d) => {
        if (!(d instanceof ArrayBuffer)) return;
        video.push(d);
        videoSocket.send({ type: 'ack', seq: frameSeq(d) });
      },
      onState: (s) => setLink('video', s), onAuthLost: authLost,
    });
    sockets.push(videoSocket);
  };
  sockets.push(startVideo(video, $('rtc-video'), stats, { startJpeg, onState: (s) => setLink('video', s) }));
  sockets.push(new ReconnectingSocket('/ws/telemetry', {
    onMessage: (d) => {
      let msg;
      try { msg = JSON.parse(d); } catch { return; }
      if (msg.type !== 'telemetry') return;
      stats.telemetryCount += 1;
      stats.lastTelemetryT = msg.t_s;
      plots.push(msg);
      radar.push(msg);
      chart.push(msg);
      const avoid = document.getElementById('status-avoidance');
      const words = avoidanceText(msg.avoidance);
      if (avoid.textContent !== words) avoid.textContent = words;
      if (msg.status) onStatus(msg.status);
    },
    onState: (s) => setLink('telemetry', s), onAuthLost: authLost,
  }));
  if (operator()) {
    control = new ReconnectingSocket('/ws/control', {
      onMessage: (d) => {
        try {
          const msg = JSON.parse(d);
          if (msg.type === 'error') showMessage(msg.detail);
        } catch { /* not JSON: ignore */ }
      },
      onState: (s) => setLink('control', s), onAuthLost: authLost,
    });
    sockets.push(control);
    new Teleop(control, stats, {
      enabled: operator,
      onPad: (text) => showMessage(text, 'info'),
      onDrive: (cmd) => {
        const el = $('teleop-state');
        el.classList.toggle('driving', Boolean(cmd));
        el.textContent = cmd ? `Driving: surge ${cmd.surge.toFixed(2)}, yaw ${cmd.yaw.toFixed(2)} (release to stop)`
          : 'Drive: hold W/A/S/D or arrows, or a gamepad stick (deadman).';
      },
    });
  } else {
    $('link-control').hidden = true;
  }
  bindControls({ control, refreshStatus, status: () => status });
  bindEnvironment();
  fillSelections().then(() => syncSelections(status)).catch((e) => showMessage(`trackers/controllers: ${e.message}`));
  if (!replaying) fillEnvironment().catch((e) => showMessage(`sim environment: ${e.message}`));
  api('GET', '/api/viz').then((v) => {
    if (v && v.enabled && v.path) new VizPanel($('viz-panel'), $('viz-slot'), $('viz-open'), v.path, stats);
  }).catch(() => { /* no 3D scene */ });
  // Esc presses E-STOP from anywhere on the page (also inside inputs): the safe direction.
  window.addEventListener('keydown', (ev) => {
    if (ev.key === 'Escape' && operator() && !$('estop-btn').disabled) {
      ev.preventDefault();
      $('estop-btn').click();
    }
  });
  refreshStatus();
  statusTimer = setInterval(refreshStatus, 1000);
}

async function boot() {
  $('login-form').addEventListener('submit', async (ev) => {
    ev.preventDefault();
    try {
      const name = $('name-input').value.trim();
      const r = await api('POST', '/api/login', { token: $('token-input').value, ...(name ? { name } : {}) });
      $('token-input').value = '';
      showMessage(`logged in as ${r.role}`, 'info');
      startDashboard(r.role);
    } catch (err) {
      showMessage(`log-in failed: ${err.message}`);
    }
  });
  $('logout-btn').addEventListener('click', () => logout(true));
  const saved = sessionStorage.getItem('usvdash-msg');
  if (saved) { sessionStorage.removeItem('usvdash-msg'); }
  try {
    const s = await api('GET', '/api/status');  // an existing session cookie skips the form
    status = s;
    startDashboard(s.role);
  } catch {
    showLogin(saved);
  }
}

boot();
