// The operator alarm: autonomy armed on a lost or doubtful track. Visible (a banner in the safety bar,
// role="alert") and audible (a short beep every second through Web Audio, which the browser allows
// after the log-in click). It stops as soon as the track is good again or the boat is disarmed.

const BEEP_PERIOD_MS = 1000;

export class Alarm {
  constructor(el, stats) {
    this.el = el;
    this.stats = stats;
    this.level = null;      // null | 'doubtful' | 'lost'
    this.timer = null;
    this.audio = null;
  }

  /** Re-evaluate from the latest status ({armed}) and track quality ({quality, reason}). */
  update(status, q) {
    const armed = Boolean(status && status.armed);
    const level = armed && (q.quality === 'lost' || q.quality === 'doubtful') ? q.quality : null;
    // The score is the frame's own (js/status.js trackView), the number on the box's label.
    const score = typeof q.score === 'number' ? `, score ${q.scoreText}` : '';
    const text = level ? `ALARM: armed on a ${level} track${score}${q.reason ? ` (${q.reason})` : ''}` : '';
    if (this.el.textContent !== text) { this.el.textContent = text; this.el.title = text; }
    if (level === this.level) return;
    this.level = level;
    this.stats.alarm = level;
    this.el.hidden = level === null;
    this.el.className = `alarm ${level || ''}`.trim();
    clearInterval(this.timer);
    this.timer = null;
    if (level) {
      this.beep();
      this.timer = setInterval(() => this.beep(), BEEP_PERIOD_MS);
    }
  }

  beep() {
    this.stats.alarmBeeps += 1;
    try {
      const Ctx = window.AudioContext || window.webkitAudioContext;
      if (!Ctx) return;
      this.audio = this.audio || new Ctx();
      if (this.audio.state === 'suspended') this.audio.resume();
      const osc = this.audio.createOscillator();
      const gain = this.audio.createGain();
      osc.frequency.value = this.level === 'lost' ? 880 : 660;
      gain.gain.value = 0.15;
      osc.connect(gain).connect(this.audio.destination);
      const t = this.audio.currentTime;
      osc.start(t);
      osc.stop(t + 0.25);
    } catch { /* no audio device: the banner still shows */ }
  }
}
