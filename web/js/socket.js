// A WebSocket that comes back: exponential back-off (0.5 s doubling to 8 s, with jitter) after a drop,
// and a state callback for the link indicators. Close codes 4401/4403 mean the session or role is gone,
// which a retry cannot fix, so they go to onAuthLost instead. (Our server refuses such a handshake
// before accept(), which browsers report as 1006; the page's 1 Hz status poll catches that case.)

export class ReconnectingSocket {
  constructor(path, { binary = false, onMessage, onState, onAuthLost, onOpen } = {}) {
    this.path = path;
    this.binary = binary;
    this.onMessage = onMessage || (() => {});
    this.onState = onState || (() => {});
    this.onAuthLost = onAuthLost || (() => {});
    this.onOpen = onOpen || (() => {});
    this.delay_s = 0.5;
    this.ws = null;
    this.stopped = false;
    this.timer = null;
    this.connect();
  }

  url() {
    const proto = location.protocol === 'https:' ? 'wss:' : 'ws:';
    return `${proto}//${location.host}${this.path}`;
  }

  connect() {
    if (this.stopped) return;
    this.onState('connecting');
    const ws = new WebSocket(this.url());
    if (this.binary) ws.binaryType = 'arraybuffer';
    ws.onopen = () => { this.delay_s = 0.5; this.onState('up'); this.onOpen(); };
    ws.onmessage = (ev) => this.onMessage(ev.data);
    ws.onclose = (ev) => {
      if (this.ws !== ws) return;
      this.ws = null;
      this.onState('down');
      if (ev.code === 4401 || ev.code === 4403) { this.onAuthLost(ev.code); return; }
      this.schedule();
    };
    ws.onerror = () => {};  // onclose follows and handles the retry
    this.ws = ws;
  }

  schedule() {
    if (this.stopped) return;
    const wait_ms = this.delay_s * 1000 * (0.8 + 0.4 * Math.random());
    this.delay_s = Math.min(this.delay_s * 2, 8);
    this.timer = setTimeout(() => this.connect(), wait_ms);
  }

  get open() { return this.ws !== null && this.ws.readyState === WebSocket.OPEN; }

  send(obj) {
    if (!this.open) return false;
    this.ws.send(JSON.stringify(obj));
    return true;
  }

  stop() {
    this.stopped = true;
    clearTimeout(this.timer);
    if (this.ws) { const ws = this.ws; this.ws = null; ws.close(1000); }
    this.onState('down');
  }
}
