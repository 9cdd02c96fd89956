// Live plots with uPlot (vendored, global `uPlot`): the last 60 s of telemetry, redrawn at ~15 Hz
// (>= 10 Hz) from a ring of plain arrays. uPlot redraws 2500 points in well under a millisecond.

const WINDOW_S = 60;
const REDRAW_MS = 66;
const AXIS = { stroke: '#9aa0a8', grid: { stroke: '#2e3238', width: 1 }, ticks: { stroke: '#2e3238', width: 1 } };

const CHARTS = [
  { el: 'plot-pixel', title: 'Pixel error', unit: 'px', empty: [-50, 50], minSpan: 20,
    series: [{ key: 'pixel_error_x_px', label: 'pixel error (px)', stroke: '#f2c230' }] },
  { el: 'plot-heading', title: 'Heading error', unit: 'deg', empty: [-10, 10], minSpan: 4,
    series: [{ key: 'heading_error_rad', label: 'heading error (deg)', stroke: '#4aa3ff', scale: 180 / Math.PI }] },
  // Always 0 to 10 m at least: the 8 m stand-off is read against several ticks, not one.
  { el: 'plot-range', title: 'Range and range error', unit: 'm', empty: [0, 30], include: [0, 10], minSpan: 10,
    series: [{ key: 'range_m', label: 'range (m)', stroke: '#3ecf5b' },
             { key: 'range_error_m', label: 'range error (m)', stroke: '#f0a020', dash: [5, 3] }] },
  { el: 'plot-thrust', title: 'Thrust', unit: 'N', empty: [-25, 50], minSpan: 10,
    series: [{ key: 'thrust_left_n', label: 'left thrust (N)', stroke: '#ff6b6b' },
             { key: 'thrust_right_n', label: 'right thrust (N)', stroke: '#b18cff', dash: [5, 3] }] },
];

// Tick labels with as many decimals as the tick spacing needs (0.1 s right after a restart, 10 s later).
function timeTicks(u, v) {
  const step = v.length > 1 ? Math.abs(v[1] - v[0]) : 1;
  const digits = step > 0 ? Math.min(3, Math.max(0, -Math.floor(Math.log10(step)))) : 0;
  return v.map((x) => (x == null ? '' : `${x.toFixed(digits)} s`));
}

// Without data uPlot has no range to draw axes on: give it the window and a typical span. With data:
// the data, grown to take in `include` and to at least `minSpan` (a steady value would otherwise get
// a sliver of a range with one tick), plus 5 % either side.
export function rangeOr(fallback, { include = null, minSpan = 0 } = {}) {
  return (u, min, max) => {
    if (min == null || max == null || !Number.isFinite(min) || !Number.isFinite(max)) return fallback;
    let lo = include ? Math.min(min, include[0]) : min;
    let hi = include ? Math.max(max, include[1]) : max;
    const grow = Math.max(0, Math.max(minSpan, 2) - (hi - lo)) / 2;
    lo -= grow; hi += grow;
    const pad = 0.05 * (hi - lo);
    return [lo - pad, hi + pad];
  };
}

function num(v) { return typeof v === 'number' && Number.isFinite(v) ? v : null; }

export class Plots {
  constructor(stats) {
    this.stats = stats;
    this.t = [];
    this.cols = {};
    this.dirty = false;
    this.charts = CHARTS.map((spec) => this.make(spec));
    setInterval(() => this.redraw(), REDRAW_MS);
    const ro = new ResizeObserver(() => this.resize());
    ro.observe(document.getElementById('plots'));
  }

  make(spec) {
    const el = document.getElementById(spec.el);
    spec.series.forEach((s) => { this.cols[s.key] = []; });
    const opts = {
      title: spec.title,
      width: Math.max(200, el.clientWidth - 8),
      height: 150,
      scales: { x: { time: false, range: (u, min, max) => (min == null || max == null || !Number.isFinite(min)
                  || !Number.isFinite(max) ? [0, WINDOW_S] : min === max ? [min - 1, max + 1] : [min, max]) },
                y: { range: rangeOr(spec.empty, spec) } },
      axes: [{ ...AXIS, values: timeTicks },
             { ...AXIS, size: 46, label: spec.unit, labelSize: 14, space: 22 }],
      series: [{ label: 'time (s)' },
               ...spec.series.map((s) => ({ label: s.label, stroke: s.stroke, width: 1.5, dash: s.dash,
                 value: (u, v) => (v == null ? '-' : v.toFixed(2)) }))],
      legend: { live: false },
      cursor: { drag: { x: false, y: false } },
    };
    return { spec, el, emptyEl: el.querySelector('.plot-empty'),
      plot: new uPlot(opts, [[], ...spec.series.map(() => [])], el) };
  }

  /** One /ws/telemetry message. */
  push(msg) {
    const t = num(msg.t_s);
    if (t === null) return;
    if (this.t.length && t < this.t[this.t.length - 1]) this.clear();  // the server restarted
    this.t.push(t);
    for (const { spec } of this.charts) {
      for (const s of spec.series) {
        const v = num(msg[s.key]);
        this.cols[s.key].push(v === null ? null : v * (s.scale || 1));
      }
    }
    let drop = 0;
    while (drop < this.t.length && t - this.t[drop] > WINDOW_S) drop += 1;
    if (drop) {
      this.t.splice(0, drop);
      for (const k of Object.keys(this.cols)) this.cols[k].splice(0, drop);
    }
    this.dirty = true;
  }

  clear() {
    this.t = [];
    for (const k of Object.keys(this.cols)) this.cols[k] = [];
  }

  redraw() {
    if (!this.dirty) return;
    this.dirty = false;
    for (const { spec, plot, emptyEl } of this.charts) {
      plot.setData([this.t, ...spec.series.map((s) => this.cols[s.key])]);
      // "no target yet" until some series has a number in the window; "no value now" when the
      // newest sample has none (the track was lost or cleared) instead of a plot that just stops.
      const cols = spec.series.map((s) => this.cols[s.key]);
      const ever = cols.some((c) => c.some((v) => v !== null));
      const now = cols.some((c) => c.length && c[c.length - 1] !== null);
      const text = !ever ? emptyEl?.dataset.empty : now ? '' : 'no value now: no target or track lost';
      if (emptyEl) {
        if (emptyEl.dataset.empty === undefined) emptyEl.dataset.empty = emptyEl.textContent;
        const t = !ever ? emptyEl.dataset.empty : text;
        if (emptyEl.textContent !== t && t) emptyEl.textContent = t;
        if (emptyEl.hidden !== !t) emptyEl.hidden = !t;
      }
    }
    this.stats.plotUpdates += 1;
  }

  resize() {
    for (const { el, plot } of this.charts) {
      const w = Math.max(200, el.clientWidth - 8);
      if (Math.abs(plot.width - w) > 2) plot.setSize({ width: w, height: 150 });
    }
  }
}
