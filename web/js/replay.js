// Replay timeline (usvdash replay FILE): play/pause, speed and a slider to seek on the recording's
// timeline. Loaded by every page; it does nothing unless GET /api/replay answers (a live server says
// 404). After a seek the plots are refilled with the recorded telemetry of the minute before the new
// time, so video and plots jump there together. Exposes its state as window.__usvdashReplay (tests).

import { api, ApiError } from './api.js';

const POLL_MS = 250;
const PLOT_WINDOW_S = 60;
const SPEEDS = [0.25, 0.5, 1, 2, 4, 8];

const replay = (window.__usvdashReplay = { active: false, state: null, seeks: 0, error: null });

/**
 * Whether this server plays a recording (GET /api/replay answers) or runs live (404). The page asks
 * once after log-in, before it opens its sockets: a replay gets no control socket, no teleop and
 * no enabled command (js/controls.js, role "replay"). Any other failure counts as live.
 */
export async function replayMode() {
  try {
    await api('GET', '/api/replay');
    return true;
  } catch {
    return false;
  }
}

function fmt(t) {
  const m = Math.floor(t / 60), s = t - 60 * m;
  return `${m}:${s.toFixed(1).padStart(4, '0')}`;
}

function build(state) {
  const bar = document.createElement('section');
  bar.className = 'panel replay-bar';
  bar.id = 'replay-bar';
  bar.setAttribute('aria-label', 'replay timeline');
  bar.innerHTML = `
    <span class="replay-badge" title="a recording played as it was: commands are refused">REPLAY</span>
    <button type="button" id="replay-play" class="small">Pause</button>
    <select id="replay-speed" aria-label="playback speed">
      ${SPEEDS.map((s) => `<option value="${s}">${s}x</option>`).join('')}
    </select>
    <input type="range" id="replay-seek" min="0" step="0.01" aria-label="seek">
    <output id="replay-time">0:00.0</output>
    <span class="replay-name" id="replay-name"></span>`;
  const col = document.querySelector('.video-col');
  col.insertBefore(bar, col.firstChild);
  const seek = bar.querySelector('#replay-seek');
  seek.max = String(state.duration_s);
  bar.querySelector('#replay-name').textContent = `${state.name}${state.complete ? '' : ' (cut short)'}`;
  bar.querySelector('#replay-speed').value = String(state.speed);
  const sim = document.getElementById('sim-panel');
  if (sim) sim.hidden = true;  // no world to change in a recording

  let dragging = false;
  seek.addEventListener('input', () => { dragging = true; show({ ...replay.state, t_s: Number(seek.value) }); });
  seek.addEventListener('change', async () => {
    dragging = false;
    await control({ seek_s: Number(seek.value) });
    replay.seeks += 1;
    refillPlots(Number(seek.value));
  });
  bar.querySelector('#replay-play').addEventListener('click', () => control({ playing: !replay.state.playing }));
  bar.querySelector('#replay-speed').addEventListener('change', (e) => control({ speed: Number(e.target.value) }));
  replay.isDragging = () => dragging;
}

function show(state) {
  const seek = document.getElementById('replay-seek');
  if (seek && !(replay.isDragging && replay.isDragging())) seek.value = String(state.t_s);
  const out = document.getElementById('replay-time');
  if (out) out.textContent = `${fmt(state.t_s)} / ${fmt(state.duration_s)}`;
  const play = document.getElementById('replay-play');
  if (play) play.textContent = state.playing ? 'Pause' : 'Play';
}

async function control(body) {
  try {
    replay.state = await api('PUT', '/api/replay', body);
    replay.error = null;
    show(replay.state);
  } catch (err) {
    replay.error = err.message;
  }
}

async function refillPlots(t) {
  const plots = window.__usvdash && window.__usvdash.plots;
  if (!plots) return;
  try {
    const rows = await api('GET', `/api/replay/telemetry?t0_s=${Math.max(0, t - PLOT_WINDOW_S)}&t1_s=${t}`);
    plots.clear();
    for (const row of rows) plots.push(row);
    replay.plotT = rows.length ? rows[rows.length - 1].t_s : null;
  } catch (err) {
    replay.error = err.message;
  }
}

async function poll() {
  try {
    replay.state = await api('GET', '/api/replay');
    if (!replay.active) { replay.active = true; build(replay.state); }
    show(replay.state);
  } catch (err) {
    if (err instanceof ApiError && err.status === 404) return;  // a live server: no timeline, no polling
    replay.error = err.message;  // not logged in yet, or the link dropped: try again
  }
  setTimeout(poll, POLL_MS);
}

poll();
