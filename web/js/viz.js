// The 3D scene (viser, through the dashboard's authenticated proxy), collapsed by default: its
// iframe is created only when the operator opens the panel and removed when it is closed again, so
// a closed panel costs the video nothing (docs/dashboard.md, bench/bench_page_fps.py). Inside the
// dashboard the scene is for watching: viser's own control panel and its toasts (e.g. "software WebGL")
// are hidden by a style sheet put into the (same-origin, proxied) frame; "open full size" has them all.

const HIDE_VISER_UI = `
  .mantine-Paper-root, .mantine-Notifications-root { display: none !important; }
`;

export class VizPanel {
  constructor(details, slot, openLink, path, stats) {
    this.details = details;
    this.slot = slot;
    this.path = path;
    this.stats = stats;
    openLink.href = path;
    details.hidden = false;
    details.open = false;
    details.addEventListener('toggle', () => (details.open ? this.load() : this.unload()));
  }

  load() {
    if (this.slot.firstChild) return;
    const frame = document.createElement('iframe');
    frame.id = 'viz-frame';
    frame.title = '3D scene (viser)';
    frame.src = this.path;
    frame.addEventListener('load', () => {
      try {
        const style = frame.contentDocument.createElement('style');
        style.id = 'usvdash-hide-viser-ui';
        style.textContent = HIDE_VISER_UI;
        frame.contentDocument.head.appendChild(style);
      } catch { /* not same-origin: leave viser as it is */ }
    });
    this.slot.appendChild(frame);
    this.stats.vizLoaded = true;
  }

  unload() {
    this.slot.replaceChildren();
    this.stats.vizLoaded = false;
  }
}
