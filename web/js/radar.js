// The surroundings panel: a top-down view around the USV (bow up) from the telemetry's `avoidance`
// part (payloads.d.ts AvoidanceView): the LiDAR returns, the obstacle tracks with their velocity, the
// clearance ring, the camera's field of view, the heading guidance asked for beside the one
// avoidance chose, the planned way round an obstacle to the target, and the COLREG rule in force. All positions are in the body frame (x forward,
// y left), so the drawing needs no pose and works on a boat without a position fix.

const RANGE_M = 30;            // the LiDAR's reach: the outer ring
const RING_STEP_M = 10;
const CAMERA_HALF_FOV_RAD = Math.PI / 6;
const COLOURS = {
  ring: '#2e3238', text: '#9aa0a8', scan: '#5fd3f3', usv: '#f0a020', clearance: '#ff5c5c',
  desired: '#e8e8e8', chosen: '#f2c230', target: '#3ecf5b', moving: '#ff9f43', fixed: '#8a8f98',
  fov: 'rgba(242, 194, 48, 0.08)',
};

const RULE_TEXT = {
  'head-on': 'head-on: alter to starboard',
  'crossing-give-way': 'crossing: give way (vessel to starboard)',
  'crossing-stand-on': 'crossing: stand on (vessel to port)',
  overtaking: 'overtaking: keep clear',
  overtaken: 'being overtaken: stand on',
};

/** The words the page shows for an avoidance state (the status row and the panel's caption). */
export function avoidanceText(a) {
  if (!a) return 'no scan';
  if (a.blocked) return 'BLOCKED: no safe heading, stopping';
  const rule = a.rule ? RULE_TEXT[a.rule] || a.rule : null;
  if (a.detour_m && a.detour_m.length) return `going round an obstacle to the target${rule ? ` - ${rule}` : ''}`;
  if (a.active) return `avoiding${rule ? ` - ${rule}` : ''}`;
  return rule ? `clear - ${rule}` : 'clear';
}

export class RadarView {
  constructor(canvas, caption, stats, panel = null) {
    this.canvas = canvas;
    this.caption = caption;
    this.stats = stats;
    this.panel = panel;  // hidden until the first scan: a boat without LiDAR shows no dead panel
    this.latest = null;
    this.dirty = false;
    setInterval(() => this.draw(), 100);  // 10 Hz is plenty for a chart people glance at
  }

  push(msg) {
    this.latest = msg.avoidance || null;
    // Once shown it stays: a scan that stops is then read as "no scan" there, not as a vanished panel.
    if (this.latest && this.panel && this.panel.hidden) this.panel.hidden = false;
    this.dirty = true;
  }

  // body (x forward, y left) -> canvas pixels, bow up
  toCanvas(x, y) {
    const { width, height } = this.canvas;
    const s = (Math.min(width, height) / 2 - 6) / RANGE_M;
    return [width / 2 - y * s, height / 2 - x * s, s];
  }

  ray(ctx, angle, length, colour, dash) {
    const [x0, y0] = this.toCanvas(0, 0);
    const [x1, y1] = this.toCanvas(length * Math.cos(angle), length * Math.sin(angle));
    ctx.strokeStyle = colour;
    ctx.lineWidth = 2;
    ctx.setLineDash(dash || []);
    ctx.beginPath(); ctx.moveTo(x0, y0); ctx.lineTo(x1, y1); ctx.stroke();
    ctx.setLineDash([]);
  }

  draw() {
    if (!this.dirty) return;
    this.dirty = false;
    const a = this.latest;
    const ctx = this.canvas.getContext('2d');
    const { width, height } = this.canvas;
    ctx.clearRect(0, 0, width, height);
    const [cx, cy, s] = this.toCanvas(0, 0);
    // range rings and the camera's field of view
    ctx.strokeStyle = COLOURS.ring; ctx.lineWidth = 1;
    for (let r = RING_STEP_M; r <= RANGE_M; r += RING_STEP_M) {
      ctx.beginPath(); ctx.arc(cx, cy, r * s, 0, 2 * Math.PI); ctx.stroke();
      ctx.fillStyle = COLOURS.text; ctx.font = '10px sans-serif';
      ctx.fillText(`${r} m`, cx + 3, cy - r * s + 11);
    }
    ctx.fillStyle = COLOURS.fov;
    ctx.beginPath(); ctx.moveTo(cx, cy);
    ctx.arc(cx, cy, RANGE_M * s, -Math.PI / 2 - CAMERA_HALF_FOV_RAD, -Math.PI / 2 + CAMERA_HALF_FOV_RAD);
    ctx.closePath(); ctx.fill();
    // the USV
    ctx.fillStyle = COLOURS.usv;
    ctx.beginPath(); ctx.moveTo(cx, cy - 8); ctx.lineTo(cx - 5, cy + 6); ctx.lineTo(cx + 5, cy + 6);
    ctx.closePath(); ctx.fill();
    this.caption.textContent = avoidanceText(a);
    this.caption.className = a && a.blocked ? 'radar-caption bad' : a && a.active ? 'radar-caption stale' : 'radar-caption';
    if (!a) return;
    if (typeof a.clearance_m === 'number') {
      ctx.strokeStyle = COLOURS.clearance; ctx.setLineDash([4, 3]); ctx.lineWidth = 1;
      ctx.beginPath(); ctx.arc(cx, cy, a.clearance_m * s, 0, 2 * Math.PI); ctx.stroke();
      ctx.setLineDash([]);
    }
    const scan = a.scan;
    if (scan && Array.isArray(scan.ranges_cm)) {
      ctx.fillStyle = COLOURS.scan;
      scan.ranges_cm.forEach((cm, i) => {
        if (!cm) return;  // 0: no return on this beam
        const ang = scan.angle_min_rad + i * scan.angle_step_rad;
        const r = cm / 100;
        const [px, py] = this.toCanvas(r * Math.cos(ang), r * Math.sin(ang));
        ctx.fillRect(px - 1.5, py - 1.5, 3, 3);
      });
    }
    for (const t of a.tracks || []) {
      const colour = t.is_target ? COLOURS.target : t.moving ? COLOURS.moving : COLOURS.fixed;
      const [px, py] = this.toCanvas(t.x_m, t.y_m);
      ctx.strokeStyle = colour; ctx.lineWidth = 2;
      ctx.beginPath(); ctx.arc(px, py, Math.max(3, t.radius_m * s), 0, 2 * Math.PI); ctx.stroke();
      if (t.moving) {  // where it will be in 5 s
        const [qx, qy] = this.toCanvas(t.x_m + 5 * t.vx_m_s, t.y_m + 5 * t.vy_m_s);
        ctx.beginPath(); ctx.moveTo(px, py); ctx.lineTo(qx, qy); ctx.stroke();
      }
      if (t.rule) {
        ctx.fillStyle = colour; ctx.font = '10px sans-serif';
        ctx.fillText(t.rule, px + 6, py - 6);
      }
    }
    if (a.detour_m && a.detour_m.length > 1) {  // the planned way round, dashed in the chosen heading's colour
      ctx.strokeStyle = COLOURS.chosen; ctx.lineWidth = 2; ctx.setLineDash([3, 3]);
      ctx.beginPath();
      a.detour_m.forEach(([x, y], i) => {
        const [px, py] = this.toCanvas(x, y);
        if (i === 0) ctx.moveTo(px, py); else ctx.lineTo(px, py);
      });
      ctx.stroke(); ctx.setLineDash([]);
    }
    if (typeof a.desired_rel_rad === 'number') this.ray(ctx, a.desired_rel_rad, RANGE_M * 0.6, COLOURS.desired, [6, 4]);
    if (typeof a.chosen_rel_rad === 'number') this.ray(ctx, a.chosen_rel_rad, RANGE_M * 0.5, COLOURS.chosen);
    this.stats.radarDraws = (this.stats.radarDraws || 0) + 1;
    this.stats.radarLast = { tracks: (a.tracks || []).length, rule: a.rule, active: a.active, blocked: a.blocked,
      returns: scan ? scan.ranges_cm.filter((c) => c > 0).length : 0, detour: (a.detour_m || []).length };
  }
}
