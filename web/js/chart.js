// The chart: a north-up plan view of the water in the local frame (metres, x east, y north) drawn
// with the vendored Leaflet (L.CRS.Simple: one map unit is one metre). Own ship with its heading and
// trail, the target's estimate with its trail and the stand-off ring round it, the camera's field of
// view, obstacle tracks with their velocity, the planned detour, and the keep-in area the supervisor
// enforces (docs/safety.md), over a metre grid with a scale bar. No tiles: it works offline.
// Collapsed by default; Leaflet is loaded and the map built only when the panel is first opened,
// and nothing is drawn while it is closed (the trails are still kept), so a closed chart costs the
// video nothing (bench/bench_page_fps.py --chart). Mouse: drag pans, wheel zooms; keyboard (focus the
// chart): arrows pan, + and - zoom, F toggles follow-the-boat; those keys do not drive the boat.

const TRAIL_POINTS = 600;          // at TRAIL_EVERY_S: five minutes of track
const TRAIL_EVERY_S = 0.5;
const TRAIL_MIN_STEP_M = 0.05;
const DRAW_MS = 200;               // 5 Hz: a chart people glance at
const FOV_LENGTH_M = 30;
const HEADING_LENGTH_M = 6;
const KEYS_KEPT = new Set(['ArrowUp', 'ArrowDown', 'ArrowLeft', 'ArrowRight', '+', '-', '=', '_', 'f', 'F']);
const COLOURS = {
  usv: '#f0a020', target: '#3ecf5b', truth: '#9aa0a8', fov: '#f2c230', keepIn: '#4aa3ff',
  standoff: '#3ecf5b', grid: '#2e3238', moving: '#ff9f43', fixed: '#8a8f98', detour: '#e8e8e8',
};

function loadOnce(tag, attrs) {
  return new Promise((resolve, reject) => {
    const el = document.createElement(tag);
    Object.assign(el, attrs);
    el.onload = () => resolve();
    el.onerror = () => reject(new Error(`could not load ${attrs.src || attrs.href}`));
    document.head.appendChild(el);
  });
}

/** A step of 1, 2 or 5 times a power of ten giving about `target` lines across `span` metres. */
export function gridStep(spanM, target = 8) {
  const raw = Math.max(spanM / target, 1e-3);
  const p = 10 ** Math.floor(Math.log10(raw));
  for (const k of [1, 2, 5, 10]) if (k * p >= raw) return k * p;
  return 10 * p;
}

// body frame (x forward, y left) at the pose -> world (x east, y north)
function toWorld(pose, x, y) {
  const c = Math.cos(pose.psi_rad), s = Math.sin(pose.psi_rad);
  return [pose.x_m + c * x - s * y, pose.y_m + s * x + c * y];
}

const ll = (x, y) => [y, x];  // Leaflet's CRS.Simple: [lat, lng] = [y north, x east]

export class ChartPanel {
  constructor(details, slot, followBtn, caption, stats) {
    this.details = details;
    this.slot = slot;
    this.followBtn = followBtn;
    this.caption = caption;
    this.stats = stats;
    this.follow = true;
    this.trail = [];
    this.targetTrail = [];
    this.latest = null;
    this.status = {};
    this.map = null;
    this.dirty = false;
    this.timer = null;
    stats.chart = { loaded: false, open: false, draws: 0, follow: true, usv: null, target: null,
      trail: 0, targetTrail: 0, zoom: null, center: null };
    details.open = false;
    details.addEventListener('toggle', () => this.toggled());
    followBtn.addEventListener('click', () => this.setFollow(!this.follow));
  }

  push(msg) {
    this.latest = msg;
    const t = msg.t_s;
    if (msg.usv) this.keep(this.trail, t, msg.usv.x_m, msg.usv.y_m);
    const est = msg.target_estimate_m;
    if (est) this.keep(this.targetTrail, t, est[0], est[1]);
    this.stats.chart.trail = this.trail.length;
    this.stats.chart.targetTrail = this.targetTrail.length;
    this.dirty = true;
  }

  keep(trail, t, x, y) {
    const last = trail[trail.length - 1];
    if (last && t < last[0]) trail.length = 0;  // a restarted world: a new trail
    else if (last && (t - last[0] < TRAIL_EVERY_S || Math.hypot(x - last[1], y - last[2]) < TRAIL_MIN_STEP_M)) return;
    trail.push([t, x, y]);
    if (trail.length > TRAIL_POINTS) trail.splice(0, trail.length - TRAIL_POINTS);
  }

  setStatus(status) {
    if (status.keep_in !== this.status.keep_in || status.chart !== this.status.chart) this.dirty = true;
    this.status = status;
  }

  setFollow(on) {
    this.follow = on;
    this.stats.chart.follow = on;
    this.followBtn.classList.toggle('active', on);
    this.followBtn.setAttribute('aria-pressed', String(on));
    if (on) this.dirty = true;
  }

  async toggled() {
    this.stats.chart.open = this.details.open;
    if (!this.details.open) { clearInterval(this.timer); this.timer = null; return; }
    try {
      await this.build();
    } catch (err) {
      this.caption.textContent = `chart unavailable: ${err.message}`;
      return;
    }
    this.map.invalidateSize();
    this.dirty = true;
    this.draw();
    if (!this.timer) this.timer = setInterval(() => this.draw(), DRAW_MS);
  }

  async build() {
    if (this.map) return;
    if (!window.L) {
      await loadOnce('link', { rel: 'stylesheet', href: '/static/vendor/leaflet.css' });
      await loadOnce('script', { src: '/static/vendor/leaflet.js' });
    }
    const L = window.L;
    const map = L.map(this.slot, {
      crs: L.CRS.Simple, minZoom: -4, maxZoom: 5, zoomSnap: 0.25, zoomDelta: 0.5,
      keyboardPanDelta: 60, attributionControl: false, preferCanvas: false,
    });
    map.setView(ll(0, 0), 2);
    L.control.scale({ metric: true, imperial: false, maxWidth: 120 }).addTo(map);
    // CRS.Simple has no metres of its own: its scale control counts map units, which are metres here
    this.layers = {
      grid: L.layerGroup().addTo(map),
      keepIn: L.layerGroup().addTo(map),
      fov: L.polygon([], { color: COLOURS.fov, weight: 1, opacity: 0.5, fillOpacity: 0.08, className: 'chart-fov' }).addTo(map),
      trail: L.polyline([], { color: COLOURS.usv, weight: 2, opacity: 0.6, className: 'chart-trail' }).addTo(map),
      targetTrail: L.polyline([], { color: COLOURS.target, weight: 2, opacity: 0.6, dashArray: '4 4',
        className: 'chart-target-trail' }).addTo(map),
      standoff: L.circle(ll(0, 0), { radius: 1, color: COLOURS.standoff, weight: 1, dashArray: '3 5', fill: false,
        className: 'chart-standoff' }),
      tracks: L.layerGroup().addTo(map),
      detour: L.polyline([], { color: COLOURS.detour, weight: 1.5, dashArray: '6 4', className: 'chart-detour' }).addTo(map),
      heading: L.polyline([], { color: COLOURS.usv, weight: 3, className: 'chart-heading' }).addTo(map),
      usv: L.circleMarker(ll(0, 0), { radius: 6, color: '#000', weight: 1, fillColor: COLOURS.usv, fillOpacity: 1,
        className: 'chart-usv' }),
      truth: L.circleMarker(ll(0, 0), { radius: 4, color: COLOURS.truth, weight: 1.5, fill: false, className: 'chart-truth' }),
      target: L.circleMarker(ll(0, 0), { radius: 6, color: '#000', weight: 1, fillColor: COLOURS.target, fillOpacity: 1,
        className: 'chart-target' }),
    };
    map.on('dragstart', () => this.setFollow(false));  // the operator looks elsewhere: stop following
    map.on('moveend zoomend', () => { this.drawGrid(); this.note(); });
    const box = map.getContainer();
    box.setAttribute('aria-label', 'chart: north up, local metres; arrows pan, + and - zoom, F follows the boat');
    // Leaflet reads the keys on the document while the map has focus; teleop (js/teleop.js) on the
    // window, after it: stopping them at the document lets the chart pan without driving the boat.
    document.addEventListener('keydown', (ev) => {
      if (!KEYS_KEPT.has(ev.key) || !box.contains(document.activeElement)) return;  // Esc goes on: E-STOP
      ev.stopPropagation();
      if (ev.key === 'f' || ev.key === 'F') this.setFollow(!this.follow);
    });
    this.map = map;
    this.stats.chart.loaded = true;
    this.drawGrid();
  }

  note() {
    if (!this.map) return;
    const c = this.map.getCenter();
    this.stats.chart.zoom = this.map.getZoom();
    this.stats.chart.center = [c.lng, c.lat];
  }

  drawGrid() {
    if (!this.map) return;
    const L = window.L;
    const b = this.map.getBounds();
    const x0 = b.getWest(), x1 = b.getEast(), y0 = b.getSouth(), y1 = b.getNorth();
    const step = gridStep(Math.max(x1 - x0, y1 - y0));
    const g = this.layers.grid;
    g.clearLayers();
    const style = { color: COLOURS.grid, weight: 1, interactive: false, className: 'chart-grid' };
    for (let x = Math.ceil(x0 / step) * step; x <= x1; x += step) g.addLayer(L.polyline([ll(x, y0), ll(x, y1)], style));
    for (let y = Math.ceil(y0 / step) * step; y <= y1; y += step) g.addLayer(L.polyline([ll(x0, y), ll(x1, y)], style));
    this.stats.chart.gridStep_m = step;
  }

  drawKeepIn() {
    const L = window.L;
    const k = this.status.keep_in;
    const g = this.layers.keepIn;
    g.clearLayers();
    if (!k) return;
    const style = { color: COLOURS.keepIn, weight: 2, fillOpacity: 0.04, interactive: false, className: 'chart-keep-in' };
    if (k.rings_m && k.rings_m.length) g.addLayer(L.polygon(k.rings_m.map((r) => r.map(([x, y]) => ll(x, y))), style));
    if (k.max_distance_m && k.start_m) g.addLayer(L.circle(ll(...k.start_m), { ...style, radius: k.max_distance_m }));
  }

  draw() {
    if (!this.map || !this.details.open || !this.dirty) return;
    this.dirty = false;
    const L = window.L;
    const m = this.latest;
    const lay = this.layers;
    if (this.status.keep_in !== this.drawnKeepIn) { this.drawnKeepIn = this.status.keep_in; this.drawKeepIn(); }
    lay.trail.setLatLngs(this.trail.map(([, x, y]) => ll(x, y)));
    lay.targetTrail.setLatLngs(this.targetTrail.map(([, x, y]) => ll(x, y)));
    const usv = m && m.usv;
    const chart = this.status.chart || {};
    if (usv) {
      const here = ll(usv.x_m, usv.y_m);
      lay.usv.setLatLng(here).addTo(this.map);
      lay.heading.setLatLngs([here, ll(...toWorld(usv, HEADING_LENGTH_M, 0))]);
      const half = (chart.camera_hfov_rad || Math.PI / 3) / 2;
      const edge = (a) => ll(...toWorld(usv, FOV_LENGTH_M * Math.cos(a), FOV_LENGTH_M * Math.sin(a)));
      lay.fov.setLatLngs([here, edge(half), edge(half / 2), edge(0), edge(-half / 2), edge(-half)]);
      if (this.follow) this.map.panTo(here, { animate: false });
      this.stats.chart.usv = [usv.x_m, usv.y_m, usv.psi_rad];
    }
    const est = m && m.target_estimate_m;
    if (est) {
      lay.target.setLatLng(ll(...est)).addTo(this.map);
      if (chart.standoff_m) lay.standoff.setLatLng(ll(...est)).setRadius(chart.standoff_m).addTo(this.map);
      this.stats.chart.target = est;
    } else {
      lay.target.remove();
      lay.standoff.remove();
      this.stats.chart.target = null;
    }
    if (m && m.target) lay.truth.setLatLng(ll(m.target.x_m, m.target.y_m)).addTo(this.map);
    else lay.truth.remove();
    this.drawAvoidance(usv, m && m.avoidance);
    this.caption.textContent = this.words(usv, est);
    this.stats.chart.draws += 1;
    this.note();
  }

  drawAvoidance(usv, av) {
    const L = window.L;
    const g = this.layers.tracks;
    g.clearLayers();
    if (!usv || !av) { this.layers.detour.setLatLngs([]); return; }
    for (const t of av.tracks || []) {
      if (t.is_target) continue;
      const colour = t.moving ? COLOURS.moving : COLOURS.fixed;
      const [x, y] = toWorld(usv, t.x_m, t.y_m);
      g.addLayer(L.circle(ll(x, y), { radius: Math.max(t.radius_m, 0.3), color: colour, weight: 1.5, fillOpacity: 0.2,
        interactive: false, className: 'chart-track' }));
      if (t.moving) {  // its velocity: where it will be in 5 s
        const c = Math.cos(usv.psi_rad), s = Math.sin(usv.psi_rad);
        const vx = c * t.vx_m_s - s * t.vy_m_s, vy = s * t.vx_m_s + c * t.vy_m_s;
        g.addLayer(L.polyline([ll(x, y), ll(x + 5 * vx, y + 5 * vy)], { color: colour, weight: 2, interactive: false }));
      }
    }
    this.layers.detour.setLatLngs((av.detour_m || []).map(([x, y]) => ll(...toWorld(usv, x, y))));
  }

  words(usv, est) {
    if (!usv) return 'no position yet';
    let text = `boat ${usv.x_m.toFixed(1)} E, ${usv.y_m.toFixed(1)} N m`;
    if (est) text += `; target estimate ${Math.hypot(est[0] - usv.x_m, est[1] - usv.y_m).toFixed(1)} m away`;
    const reason = this.status.reason || '';
    if (reason.startsWith('keep-in:')) text += ` - ${reason}`;
    else if (this.status.keep_in) text += '; keep-in area shown in blue';
    return text;
  }
}
