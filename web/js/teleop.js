// Manual driving with deadman semantics (ROS teleop / QGC style): while a key or a gamepad stick is
// held, send {"type":"manual","surge","yaw"} at 20 Hz on /ws/control; otherwise a heartbeat at 20 Hz.
// Letting go sends one zero command (stop now) and then only heartbeats; the server's 0.5 s expiry
// of manual commands is the backstop when the page cannot send at all. Each message carries t_ms
// (performance.now()): a message that waited in a buffer, e.g. while the server was frozen,
// counts as old on arrival, not as a fresh sign of life.
// Positive yaw turns left (docs/api.md), so A / left arrow / stick left give yaw = +1.

const PERIOD_MS = 50;
const DEADZONE = 0.15;
const KEYS = {
  KeyW: [1, 0], ArrowUp: [1, 0], KeyS: [-1, 0], ArrowDown: [-1, 0],
  KeyA: [0, 1], ArrowLeft: [0, 1], KeyD: [0, -1], ArrowRight: [0, -1],
};

function clamp1(v) { return Math.max(-1, Math.min(1, v)); }

function typingInto(el) {
  return el && (el.tagName === 'INPUT' || el.tagName === 'SELECT' || el.tagName === 'TEXTAREA');
}

/** The gamepad command {surge, yaw} from the first pad's left stick, or null inside the dead zone. */
export function gamepadCommand(pads) {
  for (const pad of pads || []) {
    if (!pad || !pad.connected || pad.axes.length < 2) continue;
    const surge = -pad.axes[1], yaw = -pad.axes[0];
    if (Math.abs(surge) > DEADZONE || Math.abs(yaw) > DEADZONE) {
      return { surge: clamp1(Math.abs(surge) > DEADZONE ? surge : 0), yaw: clamp1(Math.abs(yaw) > DEADZONE ? yaw : 0) };
    }
  }
  return null;
}

export class Teleop {
  constructor(control, stats, { enabled, onDrive, onPad = () => {} }) {
    this.control = control;
    this.stats = stats;
    this.enabled = enabled;
    this.onDrive = onDrive;
    this.held = new Set();
    this.driving = false;
    window.addEventListener('keydown', (ev) => {
      if (!(ev.code in KEYS) || typingInto(ev.target) || !this.enabled()) return;
      ev.preventDefault();
      this.held.add(ev.code);
    });
    window.addEventListener('keyup', (ev) => { this.held.delete(ev.code); });
    window.addEventListener('blur', () => this.held.clear());
    document.addEventListener('visibilitychange', () => { if (document.hidden) this.held.clear(); });
    window.addEventListener('gamepadconnected', (ev) => onPad(`gamepad connected: ${ev.gamepad.id} (left stick drives)`));
    window.addEventListener('gamepaddisconnected', () => onPad('gamepad disconnected'));
    this.timer = setInterval(() => this.tick(), PERIOD_MS);
  }

  command() {
    if (!this.enabled()) return null;
    if (this.held.size) {
      let surge = 0, yaw = 0;
      for (const code of this.held) { surge += KEYS[code][0]; yaw += KEYS[code][1]; }
      return { surge: clamp1(surge), yaw: clamp1(yaw) };
    }
    const pads = navigator.getGamepads ? navigator.getGamepads() : [];
    return gamepadCommand(pads);
  }

  tick() {
    const cmd = this.command();
    let sent;
    if (cmd) {
      sent = this.control.send({ type: 'manual', surge: cmd.surge, yaw: cmd.yaw, t_ms: performance.now() });
      if (sent) this.stats.manualSent += 1;
    } else if (this.driving) {
      // Released: one zero command stops the thrusters now instead of after the server's 0.5 s
      // expiry of the last manual command; from the next tick on, heartbeats only.
      sent = this.control.send({ type: 'manual', surge: 0, yaw: 0, t_ms: performance.now() });
      if (sent) { this.stats.stopsSent += 1; this.stats.manualAtLastStop = this.stats.manualSent; }
    } else {
      sent = this.control.send({ type: 'heartbeat', t_ms: performance.now() });
      if (sent) this.stats.heartbeatsSent += 1;
    }
    this.driving = Boolean(cmd);
    this.onDrive(cmd);
  }
}
