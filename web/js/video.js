// Live video: decode `uint32 LE n` + n bytes of JSON metadata + JPEG (docs/api.md, /ws/video), keep only
// the newest decoded frame, draw it on requestAnimationFrame with overlays made from that frame's own
// metadata (so box and image always match), and let an operator drag a box to pick the target
// (QGroundControl semantics: normalized 0..1 corners, green while dragging; boxes under 0.1 % ignored,
// not QGC's 1 %, because a boat at 15-30 m covers only 0.1-0.4 % of the frame), or pick it by keyboard
// (focus the video, Enter: a box at the centre; arrows move it, Shift faster; + and - size it; Enter
// picks; Backspace or Delete cancels).
// The box's colour is the frame's track quality (usvdash.pipeline.track_quality): cyan when the track
// is good, amber when doubtful (low confidence, implausible box), red and dashed when lost.

import { trackView } from './status.js';

const QUALITY_COLOURS = {
  tracking: '#35d6ff',
  doubtful: '#f0a020',
  lost: '#ff3b30',
  none: '#9aa0a8',
};
const KEY_STEP_FRAC = 0.01;       // arrow: 1 % of the frame per press (Shift: 5 %)
const KEY_SIZE_STEP = 1.15;       // + / -: 15 % larger or smaller
const KEY_DEFAULT_SIZE = { w: 0.12, h: 0.08 };
const DRAG_COLOUR = '#3ecf5b';
const CLICK_FRAC = 0.01;  // a press and release this close together is a click: track the point
const MIN_AREA_FRAC = 0.001;  // as the server (api/schemas.py): small boats at range are < 1 %
const LATENCY_CAP = 2000;

export function decodeFrame(buf) {
  const view = new DataView(buf);
  const n = view.getUint32(0, true);
  const meta = JSON.parse(new TextDecoder().decode(new Uint8Array(buf, 4, n)));
  const jpeg = new Uint8Array(buf, 4 + n);
  return { meta, jpeg };
}

/** The frame's ``seq`` without decoding the rest (for the ack that drives the server's adaptation). */
export function frameSeq(buf) {
  const n = new DataView(buf).getUint32(0, true);
  return JSON.parse(new TextDecoder().decode(new Uint8Array(buf, 4, n))).seq;
}

/** Normalized corners of a drag, or null when the box is under 0.1 % of the frame (a click, not a pick). */
export function dragToBox(a, b) {
  const clamp = (v) => Math.min(1, Math.max(0, v));
  const x0 = clamp(Math.min(a.x, b.x)), x1 = clamp(Math.max(a.x, b.x));
  const y0 = clamp(Math.min(a.y, b.y)), y1 = clamp(Math.max(a.y, b.y));
  if ((x1 - x0) * (y1 - y0) < MIN_AREA_FRAC) return null;
  return { x0, y0, x1, y1 };
}

export class VideoView {
  constructor(canvas, stats, { canPick, onPick, onTooSmall, onPoint, onMeta = () => {} }) {
    this.canvas = canvas;
    this.ctx = canvas.getContext('2d');
    this.stats = stats;
    this.canPick = canPick;
    this.onPick = onPick;
    this.onPoint = onPoint;
    this.onTooSmall = onTooSmall;
    this.onMeta = onMeta;     // called with each shown frame's metadata
    this.shown = null;        // {bitmap, meta} on screen
    this.pending = null;      // newest decoded, not yet drawn
    this.nextRaw = null;      // newest undecoded message while a decode runs
    this.decoding = false;
    this.newestSeq = -1;
    this.drag = null;         // {a, b} normalized while dragging
    this.picked = null;       // {box, until_ms}: the green box until the tracker answers
    this.keyBox = null;       // {cx, cy, w, h} normalized while picking by keyboard
    this.dirty = true;
    this.bindPointer();
    this.bindKeys();
    new ResizeObserver(() => this.fit()).observe(canvas.parentElement);
    const loop = () => { this.draw(); requestAnimationFrame(loop); };
    requestAnimationFrame(loop);
  }

  /** Called per /ws/video message; never queues more than one undecoded frame. */
  push(buf) {
    if (this.decoding) { this.nextRaw = buf; return; }
    this.decode(buf);
  }

  async decode(buf) {
    this.decoding = true;
    try {
      const { meta, jpeg } = decodeFrame(buf);
      if (meta.seq > this.newestSeq) {
        const bitmap = await createImageBitmap(new Blob([jpeg], { type: 'image/jpeg' }));
        if (meta.seq > this.newestSeq) {
          this.newestSeq = meta.seq;
          if (this.pending) this.pending.bitmap.close();
          this.pending = { bitmap, meta };
        } else {
          bitmap.close();
        }
      }
    } catch (err) {
      this.stats.decodeErrors = (this.stats.decodeErrors || 0) + 1;
    } finally {
      this.decoding = false;
      if (this.nextRaw) { const next = this.nextRaw; this.nextRaw = null; this.decode(next); }
    }
  }

  /** A frame from WebRTC: ``source`` (the <video> element) now shows the frame ``meta`` describes. */
  showFrame(source, meta) {
    if (this.pending && this.pending.bitmap.close) this.pending.bitmap.close();
    this.pending = { bitmap: source, meta };
    this.draw();
  }

  draw() {
    if (this.pending) {
      if (this.shown && this.shown.bitmap.close && this.shown.bitmap !== this.pending.bitmap) this.shown.bitmap.close();
      this.shown = this.pending;
      this.pending = null;
      const m = this.shown.meta;
      const s = this.stats;
      s.framesShown += 1;
      s.lastSeq = m.seq;
      s.lastMeta = m;
      this.onMeta(m);
      s.latencies_ms.push((Date.now() / 1000 - m.t_wall_s) * 1000);
      if (s.latencies_ms.length > LATENCY_CAP) s.latencies_ms.splice(0, s.latencies_ms.length - LATENCY_CAP);
      this.dirty = true;
    }
    if (!this.dirty || !this.shown) return;
    this.dirty = false;
    const { bitmap, meta } = this.shown;
    const W = meta.width || bitmap.width, H = meta.height || bitmap.height;
    if (this.canvas.width !== W || this.canvas.height !== H) {
      this.canvas.width = W; this.canvas.height = H; this.fit();
    }
    const ctx = this.ctx;
    ctx.drawImage(bitmap, 0, 0, W, H);
    this.drawOverlays(ctx, meta, W, H);
  }

  /** Largest size with the frame's aspect ratio that fits the video box (no letterbox maths later). */
  fit() {
    const box = this.canvas.parentElement;
    const k = Math.min(box.clientWidth / this.canvas.width, box.clientHeight / this.canvas.height);
    if (!(k > 0)) return;
    this.canvas.style.width = `${Math.floor(this.canvas.width * k)}px`;
    this.canvas.style.height = `${Math.floor(this.canvas.height * k)}px`;
    this.dirty = true;
  }

  drawOverlays(ctx, meta, W, H) {
    // Sizes in frame pixels, scaled so the overlay looks the same on screen at any frame size.
    const lw = Math.max(0.8, (1.3 * this.canvas.width) / Math.max(1, this.canvas.clientWidth));
    const cx = W / 2, cy = H / 2;
    ctx.lineWidth = lw;
    // Image-centre crosshair.
    ctx.strokeStyle = 'rgba(255,255,255,0.75)';
    ctx.beginPath();
    ctx.moveTo(cx - 14 * lw, cy); ctx.lineTo(cx - 4 * lw, cy);
    ctx.moveTo(cx + 4 * lw, cy); ctx.lineTo(cx + 14 * lw, cy);
    ctx.moveTo(cx, cy - 14 * lw); ctx.lineTo(cx, cy - 4 * lw);
    ctx.moveTo(cx, cy + 4 * lw); ctx.lineTo(cx, cy + 14 * lw);
    ctx.stroke();

    const state = meta.track_state || 'none';
    const quality = meta.track_quality || (state === 'tracking' ? 'tracking' : 'none');
    const font = `${Math.round(11 * lw)}px system-ui, sans-serif`;
    ctx.font = font;
    if (meta.box) {
      const [x, y, w, h] = meta.box;
      const colour = QUALITY_COLOURS[quality] || QUALITY_COLOURS.doubtful;
      ctx.strokeStyle = colour;
      ctx.lineWidth = 2 * lw;
      if (quality === 'lost' || state === 'coast' || state === 'range') ctx.setLineDash([6 * lw, 4 * lw]);
      ctx.strokeRect(x, y, w, h);
      ctx.setLineDash([]);
      // Pixel-error vector: image centre -> box centre (the error the guidance turns into a bearing).
      const bx = x + w / 2, by = y + h / 2;
      ctx.strokeStyle = colour;
      ctx.lineWidth = lw;
      ctx.beginPath(); ctx.moveTo(cx, cy); ctx.lineTo(bx, by); ctx.stroke();
      ctx.beginPath(); ctx.arc(bx, by, 3 * lw, 0, 2 * Math.PI); ctx.fillStyle = colour; ctx.fill();
      // The label's words and number come from the same view the badge and the alarm use.
      const { label } = trackView(meta);
      this.stats.boxLabel = label;
      // Kept inside the frame: a box leaving the image (lost) must not push its label off the edge.
      const labelW = ctx.measureText(label).width + 6 * lw;
      const lx = Math.min(Math.max(0, x), Math.max(0, W - labelW));
      const ly = Math.min(Math.max(0, y - 16 * lw), H - 15 * lw);
      this.tag(ctx, label, lx, ly, colour, lw);
    }
    const lines = [];
    if (typeof meta.range_m === 'number') lines.push(`range ${meta.range_m.toFixed(1)} m`);
    if (meta.pixel_error_px) lines.push(`err ${meta.pixel_error_px[0].toFixed(0)}, ${meta.pixel_error_px[1].toFixed(0)} px`);
    if (!meta.box) lines.push(state === 'none' ? 'no target' : `${state}`);
    // Top right, clear of a box label drawn near the top-left corner.
    lines.forEach((t, i) => {
      const x = W - ctx.measureText(t).width - 12 * lw;
      this.tag(ctx, t, Math.max(6 * lw, x), 6 * lw + i * 17 * lw, '#ffffff', lw);
    });

    const drawBox = this.drag ? dragToBoxLoose(this.drag.a, this.drag.b)
      : this.keyBox ? keyToBox(this.keyBox)
        : (this.picked && performance.now() < this.picked.until_ms ? this.picked.box : null);
    if (drawBox) {
      ctx.strokeStyle = DRAG_COLOUR;
      ctx.lineWidth = 2 * lw;
      ctx.strokeRect(drawBox.x0 * W, drawBox.y0 * H, (drawBox.x1 - drawBox.x0) * W, (drawBox.y1 - drawBox.y0) * H);
    }
  }

  tag(ctx, text, x, y, colour, lw) {
    const pad = 3 * lw;
    const w = ctx.measureText(text).width + 2 * pad;
    ctx.fillStyle = 'rgba(0,0,0,0.55)';
    ctx.fillRect(x, y, w, 15 * lw);
    ctx.fillStyle = colour;
    ctx.textBaseline = 'top';
    ctx.fillText(text, x + pad, y + 1.5 * lw);
  }

  normalized(ev) {
    const r = this.canvas.getBoundingClientRect();
    return { x: (ev.clientX - r.left) / r.width, y: (ev.clientY - r.top) / r.height };
  }

  bindPointer() {
    const c = this.canvas;
    c.addEventListener('pointerdown', (ev) => {
      if (ev.button !== 0 || !this.canPick()) return;
      c.setPointerCapture(ev.pointerId);
      const p = this.normalized(ev);
      this.drag = { a: p, b: p };
      this.dirty = true;
    });
    c.addEventListener('pointermove', (ev) => {
      if (!this.drag) return;
      this.drag.b = this.normalized(ev);
      this.dirty = true;
    });
    const end = (ev) => {
      if (!this.drag) return;
      this.drag.b = this.normalized(ev);
      const { a, b } = this.drag;
      const box = dragToBox(a, b);
      this.drag = null;
      this.dirty = true;
      const click = Math.abs(b.x - a.x) < CLICK_FRAC && Math.abs(b.y - a.y) < CLICK_FRAC;
      if (box === null && click && this.onPoint) { this.onPoint({ x: b.x, y: b.y }); return; }
      if (box === null) { this.onTooSmall(); return; }
      this.picked = { box, until_ms: performance.now() + 1000 };
      this.onPick(box);
    };
    c.addEventListener('pointerup', end);
    c.addEventListener('pointercancel', () => { this.drag = null; this.dirty = true; });
  }

  /** Keyboard picking on the focused canvas; while a box is up, its keys do not drive the boat. */
  bindKeys() {
    const c = this.canvas;
    c.addEventListener('keydown', (ev) => {
      if (!this.canPick()) return;
      const k = this.keyBox;
      if (ev.key === 'Enter') {
        ev.preventDefault();
        if (!k) { this.keyBox = { cx: 0.5, cy: 0.5, ...KEY_DEFAULT_SIZE }; this.dirty = true; return; }
        const box = keyToBox(k);
        this.keyBox = null;
        this.dirty = true;
        const clamped = dragToBox({ x: box.x0, y: box.y0 }, { x: box.x1, y: box.y1 });
        if (clamped === null) { this.onTooSmall(); return; }
        this.picked = { box: clamped, until_ms: performance.now() + 1000 };
        this.onPick(clamped);
        return;
      }
      if (!k) return;
      const step = ev.shiftKey ? 5 * KEY_STEP_FRAC : KEY_STEP_FRAC;
      const moves = { ArrowLeft: [-step, 0], ArrowRight: [step, 0], ArrowUp: [0, -step], ArrowDown: [0, step] };
      if (ev.key in moves) {
        k.cx = Math.min(1, Math.max(0, k.cx + moves[ev.key][0]));
        k.cy = Math.min(1, Math.max(0, k.cy + moves[ev.key][1]));
      } else if (ev.key === '+' || ev.key === '=') {
        k.w = Math.min(1, k.w * KEY_SIZE_STEP); k.h = Math.min(1, k.h * KEY_SIZE_STEP);
      } else if (ev.key === '-' || ev.key === '_') {
        k.w = Math.max(0.01, k.w / KEY_SIZE_STEP); k.h = Math.max(0.01, k.h / KEY_SIZE_STEP);
      } else if (ev.key === 'Backspace' || ev.key === 'Delete') {
        this.keyBox = null;
      } else {
        return;
      }
      ev.preventDefault();
      ev.stopPropagation();  // not a teleop key while the pick box is up
      this.dirty = true;
    });
    c.addEventListener('blur', () => { if (this.keyBox) { this.keyBox = null; this.dirty = true; } });
  }

  /** Whether a keyboard pick box is on screen (teleop ignores the arrow keys meanwhile). */
  get pickingByKeyboard() { return this.keyBox !== null; }
}

/** Normalized corners of a keyboard pick box {cx, cy, w, h}, clipped to the frame. */
export function keyToBox(k) {
  const clamp = (v) => Math.min(1, Math.max(0, v));
  return { x0: clamp(k.cx - k.w / 2), y0: clamp(k.cy - k.h / 2), x1: clamp(k.cx + k.w / 2), y1: clamp(k.cy + k.h / 2) };
}

function dragToBoxLoose(a, b) {
  return { x0: Math.min(a.x, b.x), y0: Math.min(a.y, b.y), x1: Math.max(a.x, b.x), y1: Math.max(a.y, b.y) };
}
