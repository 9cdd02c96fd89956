// The status panel and the mode badge, from the status object (docs/api.md).

const MODES = ['idle', 'manual', 'auto', 'lost', 'estop'];

function fmt(v, digits, unit) {
  return typeof v === 'number' && Number.isFinite(v) ? `${v.toFixed(digits)} ${unit}` : '-';
}

function setText(id, text, cls) {
  const el = document.getElementById(id);
  if (el.textContent !== text) el.textContent = text;
  el.className = cls || '';
}

export function renderStatus(s) {
  const mode = MODES.includes(s.mode) ? s.mode : 'idle';
  const modeEl = document.getElementById('status-mode');
  modeEl.textContent = mode === 'estop' ? 'e-stop' : mode;
  modeEl.className = `mode-text mode-${mode}`;
  const badge = document.getElementById('mode-badge');
  badge.textContent = (mode === 'estop' ? 'E-STOP' : mode.toUpperCase()) + (s.armed && mode !== 'estop' ? ' (armed)' : '');
  badge.className = `mode-badge mode-${mode}`;

  const track = s.track_state || 'none';
  setText('status-track', `${track}${s.target_selected ? '' : ' (no target)'}`,
    track === 'tracking' ? '' : track === 'none' ? '' : 'stale');
  const holder = s.lease_holder ? `${s.lease_holder}${s.you_hold_lease ? ' (you)' : ''}` : 'nobody';
  setText('status-lease', holder);
  const age = s.link_age_s;
  setText('status-link', fmt(age, 2, 's'), typeof age === 'number' && age > 0.5 ? 'stale' : '');
  setText('status-loop', fmt(s.loop_hz, 1, 'Hz'));
  setText('status-camera', fmt(s.camera_hz, 1, 'Hz'));
  setText('status-tracker-ms', `${s.tracker || '-'} ${fmt(s.tracker_ms, 1, 'ms')}`);
  const th = s.thrust || {};
  setText('status-thrust', `L ${fmt(th.left_n, 1, 'N')}  R ${fmt(th.right_n, 1, 'N')}`);
  setText('status-fault', s.fault ? String(s.fault) : 'none', s.fault ? 'bad' : '');
}
