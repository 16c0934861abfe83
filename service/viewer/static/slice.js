// The slice panel: one layer of the field, clearance or zone (GET /scenes/{id}/slices) with the path's crossings marked.

import { getBlob } from "./api.js";
import { PALETTE } from "./palette.js";

const AXES = ["x", "y", "z"];
const PANEL_PIXELS = 300;

// Where the polyline `path` (array of [x, y, z]) crosses the plane `axis = coordinate`.
export function crossings(path, axis, coordinate) {
  const a = AXES.indexOf(axis);
  const points = [];
  for (let i = 0; i + 1 < path.length; i++) {
    const p = path[i], q = path[i + 1];
    const dp = p[a] - coordinate, dq = q[a] - coordinate;
    if (dp === 0 && dq === 0) { points.push(p); continue; }  // along the plane: its start marks it
    if (dp * dq > 0 || (dq === 0 && i + 2 < path.length)) continue;  // a vertex on the plane counts once
    const t = dp / (dp - dq);
    points.push([0, 1, 2].map((d) => p[d] + t * (q[d] - p[d])));
  }
  return points;
}

export class SlicePanel {
  constructor(elements, onPlaneChange, onError) {
    this.el = elements;
    this.onPlaneChange = onPlaneChange;
    this.grid = null;
    this.sceneId = null;
    this.path = [];
    this.pending = 0;
    this.onError = onError;
    const reload = () => this.load().catch(this.onError);
    this.el.quantity.addEventListener("change", reload);
    this.el.axis.addEventListener("change", () => { this.resetIndex(); reload(); });
    this.el.index.addEventListener("input", () => { this.el.indexValue.textContent = this.el.index.value; this.planeChanged(); });
    this.el.index.addEventListener("change", reload);
  }

  axis() { return this.el.axis.value; }

  coordinate() {
    const a = AXES.indexOf(this.axis());
    return this.grid.origin[a] + Number(this.el.index.value) * this.grid.pitch;
  }

  setScene(sceneId, grid) {
    const sameGrid = this.grid && JSON.stringify(this.grid) === JSON.stringify(grid);
    this.sceneId = sceneId;
    this.grid = grid;
    if (!sameGrid) this.resetIndex();
  }

  resetIndex() {
    const n = this.grid.shape[AXES.indexOf(this.axis())];
    this.el.index.max = String(n - 1);
    this.el.index.value = String(Math.floor(n / 2));
    this.el.indexValue.textContent = this.el.index.value;
    this.planeChanged();
  }

  planeChanged() {
    if (this.onPlaneChange) this.onPlaneChange(this.axis(), this.coordinate(), this.grid);
  }

  setPath(path) {
    this.path = path || [];
    this.drawCrossings();
  }

  async load() {
    if (!this.sceneId) return;
    const a = AXES.indexOf(this.axis());
    const inPlane = [0, 1, 2].filter((d) => d !== a);
    const [nu, nv] = inPlane.map((d) => this.grid.shape[d]);
    const scale = Math.max(1, Math.min(16, Math.floor(PANEL_PIXELS / Math.max(nu, nv))));
    const query = new URLSearchParams({ axis: this.axis(), index: this.el.index.value, quantity: this.el.quantity.value, scale: String(scale) });
    const ticket = ++this.pending;
    const { blob } = await getBlob(`/scenes/${encodeURIComponent(this.sceneId)}/slices?${query}`);
    if (ticket !== this.pending) return;  // a newer layer was asked for meanwhile
    if (this.el.image.src) URL.revokeObjectURL(this.el.image.src);
    this.scale = scale;
    this.inPlane = inPlane;
    this.size = [nu, nv];
    await new Promise((resolve) => {
      // settles on the next load or error of the picture, whichever load asked for it
      this.el.image.addEventListener("load", resolve, { once: true });
      this.el.image.addEventListener("error", resolve, { once: true });
      this.el.image.src = URL.createObjectURL(blob);
    });
    if (ticket === this.pending) this.drawCrossings();
  }

  // Mark where the path crosses the layer: picture column u to the right, v upwards, voxel centres at half pixels.
  drawCrossings() {
    const canvas = this.el.overlay, image = this.el.image;
    if (!this.inPlane || !image.naturalWidth) return;
    canvas.width = image.naturalWidth;
    canvas.height = image.naturalHeight;
    canvas.style.width = `${image.clientWidth}px`;
    canvas.style.height = `${image.clientHeight}px`;
    const context = canvas.getContext("2d");
    context.clearRect(0, 0, canvas.width, canvas.height);
    const points = crossings(this.path, this.axis(), this.coordinate());
    const [u, v] = this.inPlane, [, nv] = this.size, h = this.grid.pitch, s = this.scale;
    context.strokeStyle = PALETTE.path;
    context.lineWidth = Math.max(2, canvas.width / 150);
    for (const p of points) {
      const x = ((p[u] - this.grid.origin[u]) / h + 0.5) * s;
      const y = (nv - 0.5 - (p[v] - this.grid.origin[v]) / h) * s;
      context.beginPath();
      context.arc(x, y, Math.max(4, canvas.width / 40), 0, 2 * Math.PI);
      context.stroke();
    }
    const where = points.map((p) => `(${p.map((c) => c.toFixed(2)).join(", ")})`).join(" ");
    this.el.info.textContent = `${this.el.quantity.value} at ${this.axis()} = ${this.coordinate().toFixed(3)} (index ${this.el.index.value}); `
      + (points.length ? `the path crosses it at ${where}` : "the path does not cross it");
    this.el.info.dataset.crossings = String(points.length);
  }
}
