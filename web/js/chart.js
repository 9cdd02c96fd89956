// The chart: a north-up plan view of the water drawn with the vendored Leaflet. In the simulator it
// is the local frame (metres, x east, y north; L.CRS.Simple: one map unit is one metre); with a
// MAVLink boat it is latitude/longitude (Leaflet's EPSG:3857): the boat where GLOBAL_POSITION_INT
// puts it, local shapes placed round the EKF origin (js/chart_frame.js), the autopilot's own fence
// in red, and a base map only when api.chart_tiles is set (the CSP allows that one origin only).
// Own ship with its heading and trail, the target's estimate with its trail, its uncertainty
// (the target filter's two-sigma ellipse) and the stand-off ring round it, the camera's field of
// view, obstacle tracks with their velocity, the planned detour, and the keep-in area the supervisor
// enforces (docs/safety.md), over a metre grid with a scale bar. No tiles: it works offline.
// Collapsed by default; Leaflet is loaded and the map built only when the panel is first opened,
// and nothing is drawn while it is closed (the trails are still kept), so a closed chart costs the
// video nothing (bench/bench_page_fps.py --chart). Mouse: drag pans, wheel zooms; keyboard (focus the
// chart): arrows pan, + and - zoom, F toggles follow-the-boat; those keys do not drive the boat.

import { ChartFrame } from './chart_frame.js';

const TRAIL_POINTS = 600;          // at TRAIL_EVERY_S: five minutes of track
const TRAIL_EVERY_S = 0.5;
const TRAIL_MIN_STEP_M = 0.05;
const DRAW_MS = 200;               // 5 Hz: a chart people glance at
const FOV_LENGTH_M = 30;
const HEADING_LENGTH_M = 6;
const KEYS_KEPT = new Set(['ArrowUp', 'ArrowDown', 'ArrowLeft', 'ArrowRight', '+', '-', '=', '_', 'f', 'F']);
const SIGMAS = 2;                  // the uncertainty ellipse: two sigma (about 86 % in 2D)
const COLOURS = {
  usv: '#f0a020', target: '#3ecf5b', truth: '#9aa0a8', fov: '#f2c230', keepIn: '#4aa3ff',
  standoff: '#3ecf5b', grid: '#2e3238', moving: '#ff9f43', fixed: '#8a8f98', detour: '#e8e8e8',
  fence: '#ff5a5a',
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

// body frame (x forward, y left) at heading psi -> world offset (east, north) in metres
function bodyOffset(psi, x, y) {
  const c = Math.cos(psi), s = Math.sin(psi);
  return [c * x - s * y, s * x + c * y];
}

// a one-sigma ellipse (EllipseView) round the local point (x, y), as local points
export function ellipsePoints(x, y, e, k = SIGMAS, n = 36) {
  const c = Math.cos(e.axis_rad), s = Math.sin(e.axis_rad);
  const pts = [];
  for (let i = 0; i < n; i += 1) {
    const a = (2 * Math.PI * i) / n;
    const u = k * e.along_m * Math.cos(a), v = k * e.across_m * Math.sin(a);
    pts.push([x + c * u - s * v, y + s * u + c * v]);
  }
  return pts;
}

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
    this.frame = new ChartFrame('local', null);
    this.dirty = false;
    this.timer = null;
    stats.chart = { loaded: false, open: false, draws: 0, follow: true, usv: null, target: null,
      trail: 0, targetTrail: 0, zoom: null, center: null, crs: null, usvLatLon: null, fence: 0,
      uncertainty: null, tiles: null };
    details.open = false;
    details.addEventListener('toggle', () => this.toggled());
    followBtn.addEventListener('click', () => this.setFollow(!this.follow));
  }

  push(msg) {
    this.latest = msg;
    const t = msg.t_s;
    const geo = msg.usv_latlon_deg;  // a MAVLink boat: the trail is where GLOBAL_POSITION_INT was
    if (geo) this.keep(this.trail, t, geo[1] * 1e5, geo[0] * 1e5, geo);  // ~1 m per unit for the step test
    else if (msg.usv) this.keep(this.trail, t, msg.usv.x_m, msg.usv.y_m);
    const est = msg.target_estimate_m;
    if (est) this.keep(this.targetTrail, t, est[0], est[1]);
    this.stats.chart.trail = this.trail.length;
    this.stats.chart.targetTrail = this.targetTrail.length;
    this.dirty = true;
  }

  keep(trail, t, x, y, latlon = null) {
    const last = trail[trail.length - 1];
    if (last && t < last[0]) trail.length = 0;  // a restarted world: a new trail
    else if (last && (t - last[0] < TRAIL_EVERY_S || Math.hypot(x - last[1], y - last[2]) < TRAIL_MIN_STEP_M)) return;
    trail.push([t, x, y, latlon]);
    if (trail.length > TRAIL_POINTS) trail.splice(0, trail.length - TRAIL_POINTS);
  }

  setStatus(status) {
    if (status.keep_in !== this.status.keep_in || status.chart !== this.status.chart) this.dirty = true;
    this.status = status;
    const chart = status.chart || {};
    this.frame.datum = chart.datum_latlon_deg || null;
    if (this.map && (chart.crs || 'local') !== this.builtCrs) this.rebuild();
  }

  /** The frame changed (a status from another kind of world): the map again, in the new CRS. */
  async rebuild() {
    this.map.remove();
    this.map = null;
    this.drawnKeepIn = undefined;
    this.drawnFence = undefined;
    if (this.details.open) await this.toggled();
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
    const chart = this.status.chart || {};
    this.builtCrs = chart.crs || 'local';
    this.frame = new ChartFrame(this.builtCrs, chart.datum_latlon_deg);
    const geo = this.frame.geo;
    const tiles = geo && chart.tiles_url ? chart.tiles_url : null;
    const map = L.map(this.slot, {
      crs: geo ? L.CRS.EPSG3857 : L.CRS.Simple, minZoom: geo ? 3 : -4, maxZoom: geo ? 22 : 5,
      zoomSnap: 0.25, zoomDelta: 0.5, keyboardPanDelta: 60, attributionControl: Boolean(tiles),
      preferCanvas: false,
    });
    const start = this.frame.ll(0, 0) || (this.latest && this.latest.usv_latlon_deg) || [0, 0];
    map.setView(start, geo ? 18 : 2);
    if (tiles) {  // never fetched unless configured; the page's CSP allows this one origin only
      L.tileLayer(tiles, { maxZoom: 22, maxNativeZoom: 19, attribution: chart.tiles_attribution || '',
        className: 'chart-tiles' }).addTo(map);
    }
    this.stats.chart.tiles = tiles;
    this.stats.chart.crs = this.builtCrs;
    L.control.scale({ metric: true, imperial: false, maxWidth: 120 }).addTo(map);
    // CRS.Simple has no metres of its own: its scale control counts map units, which are metres here
    this.layers = {
      fence: L.layerGroup().addTo(map),
      uncertainty: L.polygon([], { color: COLOURS.target, weight: 1, opacity: 0.7, fillOpacity: 0.12,
        interactive: false, className: 'chart-uncertainty' }),
      grid: L.layerGroup().addTo(map),
      keepIn: L.layerGroup().addTo(map),
      fov: L.polygon([], { color: COLOURS.fov, weight: 1, opacity: 0.5, fillOpacity: 0.08, className: 'chart-fov' }).addTo(map),
      trail: L.polyline([], { color: COLOURS.usv, weight: 2, opacity: 0.6, className: 'chart-trail' }).addTo(map),
      targetTrail: L.polyline([], { color: COLOURS.target, weight: 2, opacity: 0.6, dashArray: '4 4',
        className: 'chart-target-trail' }).addTo(map),
      standoff: L.circle(start, { radius: 1, color: COLOURS.standoff, weight: 1, dashArray: '3 5', fill: false,
        className: 'chart-standoff' }),
      tracks: L.layerGroup().addTo(map),
      detour: L.polyline([], { color: COLOURS.detour, weight: 1.5, dashArray: '6 4', className: 'chart-detour' }).addTo(map),
      heading: L.polyline([], { color: COLOURS.usv, weight: 3, className: 'chart-heading' }).addTo(map),
      usv: L.circleMarker(start, { radius: 6, color: '#000', weight: 1, fillColor: COLOURS.usv, fillOpacity: 1,
        className: 'chart-usv' }),
      truth: L.circleMarker(start, { radius: 4, color: COLOURS.truth, weight: 1.5, fill: false, className: 'chart-truth' }),
      target: L.circleMarker(start, { radius: 6, color: '#000', weight: 1, fillColor: COLOURS.target, fillOpacity: 1,
        className: 'chart-target' }),
    };
    map.on('dragstart', () => this.setFollow(false));  // the operator looks elsewhere: stop following
    map.on('moveend zoomend', () => { this.drawGrid(); this.note(); });
    const box = map.getContainer();
    box.setAttribute('aria-label', `chart: north up, ${geo ? 'latitude and longitude' : 'local metres'};`
      + ' arrows pan, + and - zoom, F follows the boat');
    // Leaflet reads the keys on the document while the map has focus; teleop (js/teleop.js) on the
    // window, after it: stopping them at the document lets the chart pan without driving the boat.
    if (!this.keysBound) {  // once: a rebuilt map (another CRS) keeps the same container
      this.keysBound = true;
      document.addEventListener('keydown', (ev) => {
        if (!KEYS_KEPT.has(ev.key) || !box.contains(document.activeElement)) return;  // Esc goes on: E-STOP
        ev.stopPropagation();
        if (ev.key === 'f' || ev.key === 'F') this.setFollow(!this.follow);
      });
    }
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
    const f = this.frame;
    const b = this.map.getBounds();
    const sw = f.local(b.getSouth(), b.getWest()), ne = f.local(b.getNorth(), b.getEast());
    const g = this.layers.grid;
    g.clearLayers();
    if (!sw || !ne) return;  // latitude/longitude without a datum yet: no metre grid to draw
    const [x0, y0] = sw, [x1, y1] = ne;
    const step = gridStep(Math.max(x1 - x0, y1 - y0));
    const style = { color: COLOURS.grid, weight: 1, interactive: false, className: 'chart-grid' };
    for (let x = Math.ceil(x0 / step) * step; x <= x1; x += step) g.addLayer(L.polyline([f.ll(x, y0), f.ll(x, y1)], style));
    for (let y = Math.ceil(y0 / step) * step; y <= y1; y += step) g.addLayer(L.polyline([f.ll(x0, y), f.ll(x1, y)], style));
    this.stats.chart.gridStep_m = step;
  }

  drawKeepIn() {
    const L = window.L;
    const f = this.frame;
    const k = this.status.keep_in;
    const g = this.layers.keepIn;
    g.clearLayers();
    if (!k || (f.geo && !f.datum)) return;
    const style = { color: COLOURS.keepIn, weight: 2, fillOpacity: 0.04, interactive: false, className: 'chart-keep-in' };
    if (k.rings_m && k.rings_m.length) g.addLayer(L.polygon(k.rings_m.map((r) => r.map(([x, y]) => f.ll(x, y))), style));
    if (k.max_distance_m && k.start_m) g.addLayer(L.circle(f.ll(...k.start_m), { ...style, radius: k.max_distance_m }));
  }

  /** The autopilot's own fence (latitude/longitude; the autopilot enforces it, usvdash shows it). */
  drawFence() {
    const L = window.L;
    const fence = (this.status.chart || {}).fence;
    const g = this.layers.fence;
    g.clearLayers();
    this.stats.chart.fence = 0;
    if (!this.frame.geo || !fence || !fence.enabled) return;
    const style = (inside) => ({ color: COLOURS.fence, weight: 2, dashArray: inside ? '8 4' : '2 4',
      fillOpacity: inside ? 0 : 0.15, interactive: false, className: 'chart-fence' });
    for (const ring of fence.inclusions_deg) g.addLayer(L.polygon(ring, style(true)));
    for (const ring of fence.exclusions_deg) g.addLayer(L.polygon(ring, style(false)));
    for (const c of fence.circles) g.addLayer(L.circle([c.lat_deg, c.lon_deg], { ...style(c.inclusion), radius: c.radius_m }));
    this.stats.chart.fence = g.getLayers().length;
  }

  draw() {
    if (!this.map || !this.details.open || !this.dirty) return;
    this.dirty = false;
    const m = this.latest;
    const lay = this.layers;
    const f = this.frame;
    const chart = this.status.chart || {};
    const datumMoved = String(f.datum) !== String(this.drawnDatum);
    if (datumMoved) { this.drawnDatum = f.datum; this.drawGrid(); }
    if (this.status.keep_in !== this.drawnKeepIn || datumMoved) { this.drawnKeepIn = this.status.keep_in; this.drawKeepIn(); }
    if (chart.fence !== this.drawnFence) { this.drawnFence = chart.fence; this.drawFence(); }
    const place = (x, y, latlon) => (latlon && f.geo ? latlon : f.ll(x, y));
    lay.trail.setLatLngs(this.trail.map(([, x, y, latlon]) => place(x, y, latlon)).filter(Boolean));
    lay.targetTrail.setLatLngs(this.targetTrail.map(([, x, y]) => f.ll(x, y)).filter(Boolean));
    const usv = m && m.usv;
    // the boat: GLOBAL_POSITION_INT on a MAVLink boat; its local position in the simulator
    const here = m ? (f.geo && m.usv_latlon_deg) || (usv && f.ll(usv.x_m, usv.y_m)) : null;
    if (here) {
      lay.usv.setLatLng(here).addTo(this.map);
      if (this.follow) this.map.panTo(here, { animate: false });
      this.stats.chart.usvLatLon = f.geo ? [lay.usv.getLatLng().lat, lay.usv.getLatLng().lng] : null;
    } else {
      lay.usv.remove();
    }
    if (here && usv) {
      const at = (bx, by) => f.offset(here, ...bodyOffset(usv.psi_rad, bx, by));
      lay.heading.setLatLngs([here, at(HEADING_LENGTH_M, 0)]);
      const half = (chart.camera_hfov_rad || Math.PI / 3) / 2;
      const edge = (a) => at(FOV_LENGTH_M * Math.cos(a), FOV_LENGTH_M * Math.sin(a));
      lay.fov.setLatLngs([here, edge(half), edge(half / 2), edge(0), edge(-half / 2), edge(-half)]);
      this.stats.chart.usv = [usv.x_m, usv.y_m, usv.psi_rad];
    } else {
      lay.heading.setLatLngs([]);
      lay.fov.setLatLngs([]);
    }
    const est = m && m.target_estimate_m;
    const estLl = est && f.ll(...est);
    if (estLl) {
      lay.target.setLatLng(estLl).addTo(this.map);
      if (chart.standoff_m) lay.standoff.setLatLng(estLl).setRadius(chart.standoff_m).addTo(this.map);
      const e = m.target_uncertainty;
      if (e) lay.uncertainty.setLatLngs(ellipsePoints(est[0], est[1], e).map(([x, y]) => f.ll(x, y))).addTo(this.map);
      else lay.uncertainty.remove();
      this.stats.chart.uncertainty = e ? [SIGMAS * e.along_m, SIGMAS * e.across_m, e.axis_rad] : null;
      this.stats.chart.target = est;
    } else {
      lay.target.remove();
      lay.standoff.remove();
      lay.uncertainty.remove();
      this.stats.chart.target = null;
      this.stats.chart.uncertainty = null;
    }
    const truth = m && m.target && f.ll(m.target.x_m, m.target.y_m);
    if (truth) lay.truth.setLatLng(truth).addTo(this.map);
    else lay.truth.remove();
    this.drawAvoidance(usv, here, m && m.avoidance);
    this.caption.textContent = this.words(usv, here, est);
    this.stats.chart.draws += 1;
    this.note();
  }

  drawAvoidance(usv, here, av) {
    const L = window.L;
    const g = this.layers.tracks;
    g.clearLayers();
    if (!usv || !here || !av) { this.layers.detour.setLatLngs([]); return; }
    const at = (bx, by) => this.frame.offset(here, ...bodyOffset(usv.psi_rad, bx, by));
    for (const t of av.tracks || []) {
      if (t.is_target) continue;
      const colour = t.moving ? COLOURS.moving : COLOURS.fixed;
      const centre = at(t.x_m, t.y_m);
      g.addLayer(L.circle(centre, { radius: Math.max(t.radius_m, 0.3), color: colour, weight: 1.5, fillOpacity: 0.2,
        interactive: false, className: 'chart-track' }));
      if (t.moving) {  // its velocity (body axes): where it will be in 5 s
        g.addLayer(L.polyline([centre, at(t.x_m + 5 * t.vx_m_s, t.y_m + 5 * t.vy_m_s)],
          { color: colour, weight: 2, interactive: false }));
      }
    }
    this.layers.detour.setLatLngs((av.detour_m || []).map(([x, y]) => at(x, y)));
  }

  words(usv, here, est) {
    if (!here) return 'no position yet';
    let text = this.frame.geo
      ? `boat ${here[0].toFixed(6)}, ${here[1].toFixed(6)}`
      : `boat ${usv.x_m.toFixed(1)} E, ${usv.y_m.toFixed(1)} N m`;
    if (est && usv) text += `; target estimate ${Math.hypot(est[0] - usv.x_m, est[1] - usv.y_m).toFixed(1)} m away`;
    const reason = this.status.reason || '';
    if (reason.startsWith('keep-in:')) text += ` - ${reason}`;
    else if (this.status.keep_in) text += '; keep-in area shown in blue';
    if (this.stats.chart.fence) text += '; autopilot fence in red';
    return text;
  }
}
