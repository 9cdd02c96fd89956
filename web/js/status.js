// The status panel, the mode badge and the track-quality badge, from the status object and the newest
// video frame's metadata (docs/api.md). Any mode string the server sends is shown; modes this page
// has no style for get a neutral "other" style instead of being hidden.

const STYLED_MODES = ['idle', 'manual', 'auto', 'lost', 'estop', 'coast', 'hold', 'stale', 'range'];
// Display names by client id, from the REST status (the 20 Hz telemetry status carries only the id).
const NAMES = new Map();

const QUALITY_TEXT = { none: 'no target', tracking: 'tracking', doubtful: 'DOUBTFUL', lost: 'LOST' };

function fmt(v, digits, unit) {
  return typeof v === 'number' && Number.isFinite(v) ? `${v.toFixed(digits)} ${unit}` : '-';
}

function setText(id, text, cls) {
  const el = document.getElementById(id);
  if (el.textContent !== text) el.textContent = text;
  const c = cls || '';
  if (el.className !== c) el.className = c;
}

/** Remember the names in one status message as the server sent it (id and name from the same answer). */
export function noteNames(s) {
  if (s && s.lease_holder && s.lease_holder_name) NAMES.set(s.lease_holder, s.lease_holder_name);
}

/** The control holder's name as people read it (the log-in name), else its id. */
export function displayName(clientId) { return clientId ? NAMES.get(clientId) || clientId : null; }

/** The mode as the page shows it: the server's word (e-stop spelt out), and its CSS class. */
export function modeView(mode) {
  const m = typeof mode === 'string' && mode ? mode : 'idle';
  return { text: m === 'estop' ? 'e-stop' : m, cls: `mode-${STYLED_MODES.includes(m) ? m : 'other'}` };
}

export function renderStatus(s) {
  const { text, cls } = modeView(s.mode);
  setText('status-mode', text, `mode-text ${cls}`);
  setText('mode-badge', (s.mode === 'estop' ? 'E-STOP' : text.toUpperCase()) + (s.armed && s.mode !== 'estop' ? ' (armed)' : ''),
    `mode-badge ${cls}`);

  // the gate's reason for the thrust (a hold, a keep-in area, a stale frame...); empty while driving
  setText('status-reason', s.reason ? String(s.reason) : '-', s.reason && s.mode === 'hold' ? 'stale' : '');
  const track = s.track_state || 'none';
  setText('status-track', `${track}${s.target_selected ? '' : ' (no target)'}`,
    track === 'tracking' ? '' : track === 'none' ? '' : 'stale');
  const holderName = displayName(s.lease_holder);
  const holder = s.lease_holder ? `${holderName}${s.you_hold_lease ? ' (you)' : ''}` : 'nobody';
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

/**
 * What the page says about one frame's track: quality, reason, score and the box's label, all from
 * that frame's metadata, so the box label, the badge and the alarm can never show different numbers.
 */
export function trackView(meta) {
  const m = meta || {};
  const state = m.track_state || 'none';
  const quality = m.track_quality || (state === 'tracking' ? 'tracking' : 'none');
  const reason = m.track_quality_reason || '';
  const score = typeof m.score === 'number' && m.score >= 0 ? m.score : null;
  // Trackers without a confidence (MIL, KCF, CSRT) report -1: say so instead of "-1.00".
  const scoreText = score === null ? 'no score' : score.toFixed(2);
  const word = quality === 'tracking' || quality === 'none' ? state : quality.toUpperCase();
  const why = quality !== 'tracking' && reason ? `: ${reason}` : '';
  return { quality, reason, state, score, scoreText, label: `${word} ${scoreText}${why}` };
}

/** The track quality of the newest frame: the badge in the safety bar and the status row. */
export function renderQuality(meta) {
  const view = trackView(meta);
  const q = (meta && meta.track_quality) || 'none';
  const reason = view.reason;
  const badge = document.getElementById('quality-badge');
  const text = `track: ${QUALITY_TEXT[q] || q}`;
  if (badge.textContent !== text) badge.textContent = text;
  const cls = `quality-badge quality-${q in QUALITY_TEXT ? q : 'doubtful'}`;
  if (badge.className !== cls) badge.className = cls;
  const title = reason ? `track quality ${q}: ${reason}` : `track quality: ${q}`;
  if (badge.title !== title) badge.title = title;
  setText('status-quality', reason ? `${q}: ${reason}` : q,
    q === 'lost' ? 'bad' : q === 'doubtful' ? 'stale' : '');
  return { ...view, quality: q };
}
