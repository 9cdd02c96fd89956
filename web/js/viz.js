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
    this.slot.appendChild(frame);
    // As soon as the frame's document has a head (not only at 'load', which waits for every
    // resource), and again if viser's page replaces it; for the first 30 s.
    let tries = 0;
    clearInterval(this.styleTimer);
    this.styleTimer = setInterval(() => {
      tries += 1;
      if (tries > 150 || !frame.isConnected) { clearInterval(this.styleTimer); return; }
      try {
        const doc = frame.contentDocument;
        if (!doc || !doc.head || doc.location.href === 'about:blank' || doc.getElementById('usvdash-hide-viser-ui')) return;
        const style = doc.createElement('style');
        style.id = 'usvdash-hide-viser-ui';
        style.textContent = HIDE_VISER_UI;
        doc.head.appendChild(style);
      } catch { clearInterval(this.styleTimer); /* not same-origin: leave viser as it is */ }
    }, 200);
    this.stats.vizLoaded = true;
  }

  unload() {
    clearInterval(this.styleTimer);
    this.slot.replaceChildren();
    this.stats.vizLoaded = false;
  }
}
