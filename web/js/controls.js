// Operator controls: tracker/controller selects, arm/disarm/e-stop/reset/lease buttons, the simulated
// environment. Every change goes to the REST API; failures show the server's detail in the message line.

import { api, tryApi, showMessage } from './api.js';
import { displayName } from './status.js';

const $ = (id) => document.getElementById(id);

export async function fillSelections() {
  const [trackers, controllers] = await Promise.all([api('GET', '/api/trackers'), api('GET', '/api/controllers')]);
  const ts = $('tracker-select');
  ts.replaceChildren(...trackers.map((t) => {
    const o = new Option(t.name, t.name);
    o.disabled = !t.ready;
    o.title = t.ready ? (t.description || '') : (t.reason || 'not ready');
    return o;
  }));
  const cs = $('controller-select');
  cs.replaceChildren(...controllers.map((c) => {
    const o = new Option(c.name, c.name);
    o.title = c.description || '';
    return o;
  }));
}

/** Keep the selects showing what the server runs, unless the operator is using them. */
export function syncSelections(status) {
  for (const [id, value] of [['tracker-select', status.tracker], ['controller-select', status.controller]]) {
    const el = $(id);
    if (value && document.activeElement !== el && el.value !== value) el.value = value;
  }
}

export function bindControls(ctx) {
  for (const kind of ['tracker', 'controller']) {
    $(`${kind}-select`).addEventListener('change', async (ev) => {
      const r = await tryApi('PUT', '/api/selection', { [kind]: ev.target.value }, `${kind}: ${ev.target.value}`);
      if (r === undefined) ev.target.value = ctx.status()[kind] || '';  // refused: show what runs
      ctx.refreshStatus();
    });
  }
  $('arm-btn').addEventListener('click', async () => {
    await tryApi('POST', '/api/arm', undefined, 'armed: autonomy follows the target');
    ctx.refreshStatus();
  });
  $('disarm-btn').addEventListener('click', async () => {
    await tryApi('POST', '/api/disarm', undefined, 'disarmed');
    ctx.refreshStatus();
  });
  $('estop-btn').addEventListener('click', async () => {
    ctx.control.send({ type: 'estop' });  // the fast path; REST below confirms it and reports errors
    await tryApi('POST', '/api/estop', undefined, 'E-STOP latched: thrust is zero until reset');
    ctx.refreshStatus();
  });
  $('reset-btn').addEventListener('click', async () => {
    if (!window.confirm('Reset the E-STOP latch? The boat stays disarmed until you arm it again.')) return;
    await tryApi('POST', '/api/reset', { confirm: true }, 'E-STOP reset');
    ctx.refreshStatus();
  });
  $('clear-target-btn').addEventListener('click', async () => {
    await tryApi('DELETE', '/api/target', undefined, 'target cleared');
    ctx.refreshStatus();
  });
  $('lease-btn').addEventListener('click', async () => {
    if (ctx.status().you_hold_lease) {
      await tryApi('DELETE', '/api/lease', undefined, 'control released');
    } else {
      try {
        await api('POST', '/api/lease', {});
        showMessage('you hold control', 'info');
      } catch (err) {
        if (err.status === 409 && window.confirm(`${err.message}\nTake over control?`)) {
          await tryApi('POST', '/api/lease', { take_over: true }, 'you took over control');
        } else {
          showMessage(`${err.message} (${err.status || 'network'})`);
        }
      }
    }
    ctx.refreshStatus();
  });
}

/**
 * Why each command is not allowed now (null: allowed), from the role and the server's status.
 * The server checks the same rules again (409 with its reason); this only keeps the page honest.
 * Role "replay" (usvdash replay FILE): nothing is allowed.
 */
export const REPLAY_REASON = 'replay: a recording plays as it was; it takes no commands';

export function commandReasons(role, s) {
  const st = s || {};
  if (role === 'replay') {
    return { 'arm-btn': REPLAY_REASON, 'disarm-btn': REPLAY_REASON, 'reset-btn': REPLAY_REASON,
      'clear-target-btn': REPLAY_REASON, 'lease-btn': REPLAY_REASON, 'estop-btn': REPLAY_REASON,
      select: REPLAY_REASON, sim: REPLAY_REASON };
  }
  if (role !== 'operator') {
    const viewer = 'viewer: watching only (log in with an operator token to act)';
    return { 'arm-btn': viewer, 'disarm-btn': viewer, 'reset-btn': viewer, 'clear-target-btn': viewer,
      'lease-btn': viewer, 'estop-btn': viewer, select: viewer, sim: viewer };
  }
  const track = st.track_state || 'none';
  let arm = null;
  if (st.estop) arm = 'E-STOP is latched: reset it first';
  else if (st.armed) arm = 'already armed';
  else if (!st.you_hold_lease) arm = 'take control first';
  else if (!st.target_selected) arm = 'pick a target on the video first';
  else if (track !== 'tracking') arm = `the tracker has no lock (track: ${track})`;
  // docs/safety.md "Who may do what": while another operator holds control, only they may disarm
  // or reset the E-STOP (the server answers 403); everyone keeps the E-STOP.
  const other = st.lease_holder && !st.you_hold_lease ? 'another operator has control: use E-STOP' : null;
  return {
    'arm-btn': arm,
    'disarm-btn': st.armed ? other : 'not armed',
    'reset-btn': st.estop ? other : 'E-STOP is not latched',
    'clear-target-btn': st.target_selected ? null : 'no target picked',
    'lease-btn': null,
    'estop-btn': null,
    select: null,
    sim: null,
  };
}

const TITLES = {
  'arm-btn': 'arm autonomy: the boat follows the target',
  'disarm-btn': 'disarm: autonomy off, thrust zero',
  'reset-btn': 'reset the E-STOP latch (the boat stays disarmed)',
  'clear-target-btn': 'forget the target (disarms)',
  'estop-btn': 'latch zero thrust now (key: Esc)',
};

function enable(el, reason, okTitle) {
  const disabled = reason !== null;
  if (el.disabled !== disabled) el.disabled = disabled;
  const title = disabled ? reason : (okTitle || '');
  if (el.title !== title) el.title = title;
}

/** Enable each control only when its action is allowed; its title says why not (or what it does). */
export function applyRole(role, status) {
  const why = commandReasons(role, status);
  for (const id of ['arm-btn', 'disarm-btn', 'reset-btn', 'clear-target-btn', 'estop-btn']) {
    enable($(id), why[id], TITLES[id]);
  }
  const holds = Boolean(status && status.you_hold_lease);
  const holder = displayName(status && status.lease_holder);
  enable($('lease-btn'), why['lease-btn'],
    holds ? 'give control back (disarms)' : holder ? `take control over from ${holder}` : 'take control of the boat');
  for (const id of ['tracker-select', 'controller-select']) enable($(id), why.select, '');
  for (const el of document.querySelectorAll('#sim-panel select, #sim-panel input, #sim-panel button')) {
    if (el.dataset.title === undefined) el.dataset.title = el.title;  // the markup's own tooltip
    enable(el, why.sim, el.dataset.title);
  }
  const lease = $('lease-btn');
  const label = holds ? 'Release control' : 'Take control';
  if (lease.textContent !== label) lease.textContent = label;
  lease.classList.toggle('active', holds);
  const op = role === 'operator';
  $('video').classList.toggle('no-pick', !op);
  const hint = role === 'replay' ? 'replay: the recording as it was (commands are off)'
    : !op ? 'viewer: watching only'
    : status && status.armed ? 'armed: the boat follows the picked target'
      : 'drag a box around the target, or focus the video and press Enter';
  const hintEl = $('video-hint');
  if (hintEl.textContent !== hint) hintEl.textContent = hint;
}

// ------------------------------------------------------------------ simulated environment
const SLIDERS = [
  ['wind-x', (v) => `${v.toFixed(1)} m/s`], ['wind-y', (v) => `${v.toFixed(1)} m/s`],
  ['gust-sigma', (v) => `${v.toFixed(1)} m/s`], ['visibility-m', (v) => fmtMetres(10 ** v)],
  ['severity', (v) => v.toFixed(1)],
];

// The visibility slider is log10(metres): 5 m of dust and 20 km of clear air on one control.
function fmtMetres(m) { return m >= 1000 ? `${(m / 1000).toFixed(1)} km` : `${m.toFixed(0)} m`; }

function showSlider(id) { $(`${id}-out`).textContent = SLIDERS.find((s) => s[0] === id)[1](Number($(id).value)); }

export async function fillEnvironment() {
  applyEnvironment(await api('GET', '/api/sim/environment'));
}

/** Show the environment the server reports (after a change too: a visibility kind sets its range). */
function applyEnvironment(env) {
  if (!env || typeof env !== 'object') return;
  if (env.sea_state) $('sea-state').value = env.sea_state;
  const wind = Array.isArray(env.wind_m_s) ? env.wind_m_s : env.wind_vector_m_s;
  if (Array.isArray(wind)) { $('wind-x').value = wind[0]; $('wind-y').value = wind[1]; }
  if (typeof env.gust_sigma_m_s === 'number') $('gust-sigma').value = env.gust_sigma_m_s;
  if (env.visibility) $('visibility').value = env.visibility;
  if (typeof env.visibility_m === 'number' && env.visibility_m > 0) $('visibility-m').value = Math.log10(env.visibility_m);
  if (typeof env.severity === 'number') $('severity').value = env.severity;
  SLIDERS.forEach(([id]) => showSlider(id));
  if (typeof env.visibility_m !== 'number') $('visibility-m-out').textContent = 'default';
}

export function bindEnvironment() {
  let timer = null;
  const pending = {};
  const put = (patch) => {
    Object.assign(pending, patch);
    clearTimeout(timer);
    timer = setTimeout(async () => {
      const body = { ...pending };
      for (const k of Object.keys(pending)) delete pending[k];
      const r = await tryApi('PUT', '/api/sim/environment', body);
      if (r === undefined) fillEnvironment().catch(() => {});
      else applyEnvironment(r);
    }, 150);
  };
  $('sea-state').addEventListener('change', (ev) => put({ sea_state: ev.target.value }));
  $('visibility').addEventListener('change', (ev) => put({ visibility: ev.target.value }));
  const wind = () => put({ wind_m_s: [Number($('wind-x').value), Number($('wind-y').value)] });
  for (const [id] of SLIDERS) $(id).addEventListener('input', () => showSlider(id));
  $('wind-x').addEventListener('change', wind);
  $('wind-y').addEventListener('change', wind);
  $('gust-sigma').addEventListener('change', (ev) => put({ gust_sigma_m_s: Number(ev.target.value) }));
  $('visibility-m').addEventListener('change', (ev) => {
    put({ visibility_m: Math.round(10 ** Number(ev.target.value)) });
  });
  $('severity').addEventListener('change', (ev) => put({ severity: Number(ev.target.value) }));
  $('sim-reset-btn').addEventListener('click', async () => {
    if (!window.confirm('Restart the scenario? The boat is disarmed and the target forgotten.')) return;
    if ((await tryApi('POST', '/api/sim/reset', {})) !== undefined) showMessage('scenario restarted', 'info');
  });
}
