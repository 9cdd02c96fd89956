// WebRTC video (docs/dashboard.md, "Video"): H.264 from the server's own encoder for this viewer, the
// boxes and labels drawn from per-frame metadata that comes on a data channel, matched to the painted
// frame by its RTP timestamp. The signalling is one authenticated request (POST /api/webrtc/offer with
// the session cookie; the CSRF check sees this page's Origin). start() rejects, with a reason the page
// shows, when this browser has no WebRTC, the server offers none, the offer is refused, or ICE finds no
// path in time; the page then uses the JPEG socket. Later failures call onFail the same way.
//
// Matching: the server sends {"type": "frame", "pts": p, ...metadata} before each frame, whose RTP
// timestamp is p + origin (mod 2^32, origin random per stream). Each painted frame's rtpTimestamp
// (requestVideoFrameCallback) minus each buffered pts is a candidate origin; the true one gets a vote
// from every frame, others only by chance (pts are 90 kHz capture times, with the camera's jitter),
// so the first to VOTES_TO_LOCK votes is taken. A run of frames whose metadata is missing learns it anew.

import { api } from './api.js';

const ICE_GATHER_MS = 3000;
const CONNECT_TIMEOUT_MS = 10000;
const META_BUFFER = 150;
const VOTES_TO_LOCK = 4;
const RELEARN_AFTER_MISSES = 30;
const STATS_INTERVAL_MS = 1000;

function gathered(pc, timeoutMs) {
  if (pc.iceGatheringState === 'complete') return Promise.resolve();
  return new Promise((resolve) => {
    const done = () => { if (pc.iceGatheringState === 'complete') { clearTimeout(t); resolve(); } };
    const t = setTimeout(resolve, timeoutMs);  // send what there is: host candidates come first
    pc.addEventListener('icegatheringstatechange', done);
  });
}

export class RtcVideo {
  /**
   * @param view the VideoView that draws frames and overlays on the page's canvas
   * @param videoEl a muted <video> element that plays the stream (kept out of sight)
   */
  constructor(view, videoEl, stats, { onFail = () => {}, onState = () => {} } = {}) {
    this.view = view;
    this.videoEl = videoEl;
    this.stats = stats;
    this.onFail = onFail;
    this.onState = onState;
    this.pc = null;
    this.peerId = null;
    this.metas = new Map();   // pts -> metadata, newest last
    this.votes = new Map();
    this.origin = null;
    this.misses = 0;
    this.stopped = false;
    this.failed = false;
    stats.rtc = { frames: 0, matched: 0, unmatched: 0, bitrate_kbps: null, width: null, height: null,
      fps: null, rtt_ms: null, jitter_buffer_ms: null, latency_ms: null, max_bitrate_bps: null };
  }

  async start() {
    if (typeof RTCPeerConnection === 'undefined') throw new Error('this browser has no WebRTC');
    const cfg = await api('GET', '/api/webrtc');
    if (!cfg.enabled) throw new Error(cfg.reason || 'the server offers no WebRTC');
    this.config = cfg;
    this.onState('connecting');
    const pc = this.pc = new RTCPeerConnection({ iceServers: cfg.ice_servers });
    // Unordered but reliable: a lost message comes again within a round trip, ahead of its frame
    // (which waits in the jitter buffer), instead of leaving that frame without its boxes.
    const channel = pc.createDataChannel('meta', { ordered: false });
    channel.onmessage = (ev) => this.takeMeta(ev.data);
    pc.addTransceiver('video', { direction: 'recvonly' });
    pc.ontrack = (ev) => {
      if ('jitterBufferTarget' in ev.receiver) ev.receiver.jitterBufferTarget = 0;  // newest over smooth
      this.videoEl.srcObject = new MediaStream([ev.track]);
      this.videoEl.play().catch(() => {});
    };
    await pc.setLocalDescription(await pc.createOffer());
    await gathered(pc, ICE_GATHER_MS);
    const answer = await api('POST', '/api/webrtc/offer', { type: 'offer', sdp: pc.localDescription.sdp });
    this.peerId = answer.peer_id;
    this.stats.rtcPeerId = answer.peer_id;
    this.stats.rtc.max_bitrate_bps = answer.max_bitrate_bps;
    await pc.setRemoteDescription({ type: 'answer', sdp: answer.sdp });
    await new Promise((resolve, reject) => {
      const t = setTimeout(() => reject(new Error('WebRTC found no path to the server (ICE timed out)')),
        CONNECT_TIMEOUT_MS);
      const check = () => {
        const s = pc.connectionState;
        if (s === 'connected') { clearTimeout(t); resolve(); }
        if (s === 'failed' || s === 'closed') { clearTimeout(t); reject(new Error(`WebRTC connection ${s}`)); }
      };
      pc.addEventListener('connectionstatechange', check);
      check();
    });
    pc.addEventListener('connectionstatechange', () => {
      const s = pc.connectionState;
      if (s === 'failed' || s === 'closed') this.fail(`WebRTC connection ${s}`);
    });
    this.onState('up');
    this.videoEl.requestVideoFrameCallback((now, md) => this.painted(md));
    this.statsTimer = setInterval(() => this.readStats(), STATS_INTERVAL_MS);
  }

  takeMeta(text) {
    let m;
    try { m = JSON.parse(text); } catch { return; }
    if (m.type !== 'frame' || typeof m.pts !== 'number') return;
    this.metas.set(m.pts >>> 0, m);
    if (this.metas.size > META_BUFFER) this.metas.delete(this.metas.keys().next().value);
  }

  /** The metadata of the frame with this RTP timestamp, or null (origin not learnt yet, or lost). */
  match(rtpTimestamp) {
    if (this.origin !== null) {
      const m = this.metas.get((rtpTimestamp - this.origin) >>> 0);
      if (m) { this.misses = 0; return m; }
      this.misses += 1;
      if (this.misses < RELEARN_AFTER_MISSES) return null;
      this.origin = null;
    }
    for (const pts of this.metas.keys()) {
      const c = (rtpTimestamp - pts) >>> 0;
      const n = (this.votes.get(c) || 0) + 1;
      this.votes.set(c, n);
      if (n >= VOTES_TO_LOCK) { this.origin = c; this.votes.clear(); this.misses = 0; return this.metas.get(pts); }
    }
    if (this.votes.size > 20000) this.votes.clear();
    return null;
  }

  painted(md) {
    if (this.stopped) return;
    const r = this.stats.rtc;
    r.frames += 1;
    const meta = typeof md.rtpTimestamp === 'number' ? this.match(md.rtpTimestamp) : null;
    if (meta) {
      r.matched += 1;
      this.view.showFrame(this.videoEl, meta);  // drawn now: this is the frame the element shows
    } else {
      r.unmatched += 1;
    }
    this.videoEl.requestVideoFrameCallback((now, m) => this.painted(m));
  }

  async readStats() {
    if (!this.pc || this.stopped) return;
    const report = await this.pc.getStats();
    const r = this.stats.rtc;
    let rtt = null;
    report.forEach((s) => {
      if (s.type === 'inbound-rtp' && s.kind === 'video') {
        const prev = this.prevInbound;
        if (prev) {
          const dt = (s.timestamp - prev.timestamp) / 1000;
          if (dt > 0) r.bitrate_kbps = Math.round(((s.bytesReceived - prev.bytesReceived) * 8) / dt / 1000);
          const emitted = (s.jitterBufferEmittedCount || 0) - (prev.jitterBufferEmittedCount || 0);
          if (emitted > 0) r.jitter_buffer_ms = Math.round((1000 * ((s.jitterBufferDelay || 0) - (prev.jitterBufferDelay || 0))) / emitted);
        }
        this.prevInbound = s;
        r.width = s.frameWidth ?? null;
        r.height = s.frameHeight ?? null;
        r.fps = s.framesPerSecond ?? null;
      }
      if (s.type === 'candidate-pair' && s.nominated && s.state === 'succeeded' && typeof s.currentRoundTripTime === 'number') {
        rtt = Math.round(s.currentRoundTripTime * 1000);
      }
    });
    r.rtt_ms = rtt;
    const lat = this.stats.latencies_ms.slice(-30).sort((a, b) => a - b);
    r.latency_ms = lat.length ? Math.round(lat[Math.floor(lat.length / 2)]) : null;
    if (this.onStats) this.onStats(r);
  }

  /** Cap this viewer's encoder (bit/s); the server answers with what it applied. */
  async setBitrate(bps) {
    if (!this.peerId) return null;
    const peer = await api('PUT', `/api/webrtc/${encodeURIComponent(this.peerId)}/bitrate`, { max_bitrate_bps: bps });
    this.stats.rtc.max_bitrate_bps = peer.max_bitrate_bps;
    return peer;
  }

  fail(reason) {
    if (this.failed || this.stopped) return;
    this.failed = true;
    this.stop();
    this.onFail(reason);
  }

  stop() {
    this.stopped = true;
    clearInterval(this.statsTimer);
    if (this.pc) this.pc.close();
    this.onState('down');
    if (this.peerId && !this.failed) api('DELETE', `/api/webrtc/${encodeURIComponent(this.peerId)}`).catch(() => {});
  }
}

/** Show which transport the picture comes over (the bar under the video), and why when it is JPEG. */
export function showTransport(el, transport, reason = '') {
  el.dataset.transport = transport;
  el.textContent = transport === 'webrtc' ? 'video: WebRTC (H.264)' : 'video: JPEG over WebSocket';
  el.title = reason ? `WebRTC not used: ${reason}` : '';
  if (transport === 'jpeg' && reason) el.textContent += ` (WebRTC: ${reason})`;
}

/**
 * WebRTC first, the JPEG socket when it fails (now or later). Returns {stop()} for the page's socket list.
 * @param startJpeg (reason) => void: opens the JPEG socket
 */
export function startVideo(view, videoEl, stats, { startJpeg, onState }) {
  const $ = (id) => document.getElementById(id);
  const transportEl = $('video-transport');
  const select = $('video-bitrate');
  const label = $('video-bitrate-label');
  const statsEl = $('video-rtc-stats');
  let jpeg = false;
  const fallBack = (reason) => {
    if (jpeg) return;
    jpeg = true;
    label.hidden = true;
    statsEl.textContent = '';
    stats.videoTransport = 'jpeg';
    stats.videoFallbackReason = reason;
    showTransport(transportEl, 'jpeg', reason);
    startJpeg(reason);
  };
  const rtc = new RtcVideo(view, videoEl, stats, { onFail: fallBack, onState });
  rtc.onStats = (r) => {
    const parts = [];
    if (r.width && r.height) parts.push(`${r.width}x${r.height}`);
    if (r.bitrate_kbps !== null) parts.push(`${r.bitrate_kbps} kbit/s`);
    if (r.fps !== null && r.fps !== undefined) parts.push(`${r.fps} fps`);
    if (r.latency_ms !== null) parts.push(`latency ${r.latency_ms} ms`);
    if (r.rtt_ms !== null) parts.push(`RTT ${r.rtt_ms} ms`);
    statsEl.textContent = parts.join(' · ');
  };
  rtc.start().then(() => {
    stats.videoTransport = 'webrtc';
    showTransport(transportEl, 'webrtc');
    const cfg = rtc.config;
    select.replaceChildren(...cfg.bitrate_choices_bps.map((b) => {
      const o = document.createElement('option');
      o.value = String(b);
      o.textContent = b >= 1e6 ? `${b / 1e6} Mbit/s` : `${b / 1e3} kbit/s`;
      o.selected = b === cfg.bitrate_bps;
      return o;
    }));
    label.hidden = false;
    select.onchange = () => rtc.setBitrate(Number(select.value)).catch((err) => {
      statsEl.textContent = `bit rate not changed: ${err.message}`;
    });
  }).catch((err) => rtc.fail(err.message || String(err)));
  return { stop: () => rtc.stop(), rtc };
}
