// The 3D scene (viser, through the dashboard's authenticated proxy), collapsed by default: its
// iframe is created only when the operator opens the panel and removed when it is closed again, so
// a closed panel costs the video nothing (docs/dashboard.md, bench/bench_page_fps.py).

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
    this.stats.vizLoaded = true;
  }

  unload() {
    this.slot.replaceChildren();
    this.stats.vizLoaded = false;
  }
}
