// The 3-D view: obstacles, bounds, medial zone, sites and path, drawn with three.js and turned with OrbitControls.

import * as THREE from "three";
import { OrbitControls } from "three/addons/controls/OrbitControls.js";
import { PALETTE } from "./palette.js";

const BACKGROUND = PALETTE.background;
// the zone's voxels and the slice plane are the viewer's own (snapshots draw neither)
const COLOURS = {
  path: PALETTE.path, voxelPath: PALETTE.voxel_path, start: PALETTE.start, goal: PALETTE.goal, via: PALETTE.via, bounds: PALETTE.bounds,
  zone: 0x2148a8, plane: 0xf2c14e, alternative: 0x8e6bbf,
};

function disposeGroup(group) {
  for (const child of [...group.children]) {
    group.remove(child);
    child.traverse((node) => {
      if (node.geometry) node.geometry.dispose();
      if (node.material) node.material.dispose();
    });
  }
}

export class SceneView {
  constructor(container, tooltip) {
    this.container = container;
    this.tooltip = tooltip;
    // preserveDrawingBuffer: the canvas can be read back (a browser's "save image", the tests' pixel check)
    this.renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
    this.renderer.setPixelRatio(window.devicePixelRatio || 1);
    this.renderer.setClearColor(BACKGROUND, 1);
    container.appendChild(this.renderer.domElement);
    this.scene = new THREE.Scene();
    this.camera = new THREE.PerspectiveCamera(45, 1, 0.01, 1000);
    this.camera.up.set(0, 0, 1);
    this.controls = new OrbitControls(this.camera, this.renderer.domElement);
    this.controls.addEventListener("change", () => this.render());
    this.scene.add(new THREE.AmbientLight(0xffffff, 0.55));
    this.light = new THREE.DirectionalLight(0xffffff, 1.6);
    this.scene.add(this.light, this.light.target);
    this.groups = {};
    for (const name of ["obstacles", "bounds", "zone", "sites", "path", "voxelPath", "alternatives", "plane"]) {
      this.groups[name] = new THREE.Group();
      this.scene.add(this.groups[name]);
    }
    this.diagonal = 1;
    this.raycaster = new THREE.Raycaster();
    this.renderer.domElement.addEventListener("pointermove", (event) => this.hover(event));
    this.renderer.domElement.addEventListener("pointerleave", () => { this.tooltip.hidden = true; });
    new ResizeObserver(() => this.resize()).observe(container);
    this.resize();
  }

  resize() {
    const { clientWidth: w, clientHeight: h } = this.container;
    if (!w || !h) return;
    this.renderer.setSize(w, h);
    this.camera.aspect = w / h;
    this.camera.updateProjectionMatrix();
    this.render();
  }

  render() {
    this.light.position.copy(this.camera.position);
    this.light.target.position.copy(this.controls.target);
    this.renderer.render(this.scene, this.camera);
  }

  // geometry: the body of GET /scenes/{id}/geometry
  setGeometry(geometry, { keepCamera = false } = {}) {
    const [lo, hi] = geometry.bounds;
    const size = new THREE.Vector3(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]);
    const centre = new THREE.Vector3((lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, (lo[2] + hi[2]) / 2);
    this.diagonal = size.length() || 1;
    disposeGroup(this.groups.obstacles);
    for (const obstacle of geometry.obstacles) {
      const shape = new THREE.BufferGeometry();
      shape.setAttribute("position", new THREE.Float32BufferAttribute(obstacle.vertices, 3));
      shape.setIndex(obstacle.faces);
      shape.computeVertexNormals();
      const material = new THREE.MeshStandardMaterial({ color: obstacle.colour, side: THREE.DoubleSide, flatShading: true, roughness: 0.85, metalness: 0 });
      const mesh = new THREE.Mesh(shape, material);
      mesh.userData = { id: obstacle.id, weight: obstacle.weight, triangles: obstacle.triangles };
      this.groups.obstacles.add(mesh);
    }
    disposeGroup(this.groups.bounds);
    // walls: a solid box the whole ball stays inside; centre (OMPL's convention): a dashed box that confines only the centre
    const material = geometry.bounds_mode === "centre"
      ? new THREE.LineDashedMaterial({ color: COLOURS.bounds, dashSize: this.diagonal / 80, gapSize: this.diagonal / 80 })
      : new THREE.LineBasicMaterial({ color: COLOURS.bounds });
    const box = new THREE.LineSegments(new THREE.EdgesGeometry(new THREE.BoxGeometry(size.x, size.y, size.z)), material);
    box.computeLineDistances();
    box.userData = { boundsMode: geometry.bounds_mode };
    box.position.copy(centre);
    this.groups.bounds.add(box);
    this.camera.near = this.diagonal / 1000;
    this.camera.far = this.diagonal * 20;
    if (!keepCamera) {
      this.controls.target.copy(centre);
      this.camera.position.copy(centre).add(new THREE.Vector3(0.9, -1.3, 0.8).multiplyScalar(this.diagonal * 0.75));
    }
    this.camera.updateProjectionMatrix();
    this.controls.update();
    this.render();
  }

  // zone: the body of GET /scenes/{id}/zone (flat C-order indices into the grid)
  setZone(zone) {
    disposeGroup(this.groups.zone);
    if (!zone || !zone.indices.length) { this.render(); return; }
    const { origin, pitch, shape } = zone.grid;
    const [, ny, nz] = shape;
    const positions = new Float32Array(zone.indices.length * 3);
    zone.indices.forEach((flat, n) => {
      const k = flat % nz, j = Math.floor(flat / nz) % ny, i = Math.floor(flat / (ny * nz));
      positions[3 * n] = origin[0] + i * pitch;
      positions[3 * n + 1] = origin[1] + j * pitch;
      positions[3 * n + 2] = origin[2] + k * pitch;
    });
    const cloud = new THREE.BufferGeometry();
    cloud.setAttribute("position", new THREE.Float32BufferAttribute(positions, 3));
    const material = new THREE.PointsMaterial({ color: COLOURS.zone, size: pitch * 0.8, sizeAttenuation: true, transparent: true, opacity: 0.18, depthWrite: false });
    this.groups.zone.add(new THREE.Points(cloud, material));
    this.render();
  }

  setSites(start, goal, via, radius) {
    disposeGroup(this.groups.sites);
    const r = Math.max(radius || 0, this.diagonal * 0.008);
    const add = (point, colour) => {
      if (!point) return;
      const ball = new THREE.Mesh(new THREE.SphereGeometry(r, 20, 14), new THREE.MeshStandardMaterial({ color: colour, roughness: 0.6 }));
      ball.position.set(...point);
      this.groups.sites.add(ball);
    };
    add(start, COLOURS.start);
    add(goal, COLOURS.goal);
    for (const point of via || []) add(point, COLOURS.via);
    this.render();
  }

  // path: (k, 3) smoothed path; voxelPath: the raw search path; radius: the robot's, drawn as a translucent sweep
  setPath(path, voxelPath, radius) {
    disposeGroup(this.groups.path);
    disposeGroup(this.groups.voxelPath);
    if (path && path.length >= 2) {
      const curve = new THREE.CurvePath();
      for (let i = 0; i + 1 < path.length; i++) curve.add(new THREE.LineCurve3(new THREE.Vector3(...path[i]), new THREE.Vector3(...path[i + 1])));
      const segments = Math.min(4000, path.length * 8);
      const line = new THREE.Mesh(new THREE.TubeGeometry(curve, segments, this.diagonal * 0.003, 8, false), new THREE.MeshBasicMaterial({ color: COLOURS.path }));
      this.groups.path.add(line);
      if (radius > 0) {
        const sweep = new THREE.MeshStandardMaterial({ color: COLOURS.path, transparent: true, opacity: 0.2, depthWrite: false });
        this.groups.path.add(new THREE.Mesh(new THREE.TubeGeometry(curve, segments, radius, 16, false), sweep));
      }
    }
    if (voxelPath && voxelPath.length >= 2) {
      const points = new THREE.BufferGeometry().setFromPoints(voxelPath.map((p) => new THREE.Vector3(...p)));
      this.groups.voxelPath.add(new THREE.Line(points, new THREE.LineBasicMaterial({ color: COLOURS.voxelPath })));
    }
    this.render();
  }

  // The alternatives not picked: thinner tubes of their own colour.
  setAlternatives(paths) {
    disposeGroup(this.groups.alternatives);
    for (const path of paths) {
      if (path.length < 2) continue;
      const curve = new THREE.CurvePath();
      for (let i = 0; i + 1 < path.length; i++) curve.add(new THREE.LineCurve3(new THREE.Vector3(...path[i]), new THREE.Vector3(...path[i + 1])));
      const tube = new THREE.TubeGeometry(curve, Math.min(4000, path.length * 8), this.diagonal * 0.0018, 6, false);
      this.groups.alternatives.add(new THREE.Mesh(tube, new THREE.MeshBasicMaterial({ color: COLOURS.alternative })));
    }
    this.render();
  }

  // A translucent rectangle where the slice panel cuts the grid.
  setPlane(axis, coordinate, grid) {
    disposeGroup(this.groups.plane);
    if (!grid) return;
    const a = ["x", "y", "z"].indexOf(axis);
    const lo = grid.origin, hi = grid.origin.map((o, d) => o + (grid.shape[d] - 1) * grid.pitch);
    const [u, v] = [0, 1, 2].filter((d) => d !== a);
    const corners = [[lo[u], lo[v]], [hi[u], lo[v]], [hi[u], hi[v]], [lo[u], hi[v]]].map(([cu, cv]) => {
      const p = [0, 0, 0];
      p[a] = coordinate; p[u] = cu; p[v] = cv;
      return new THREE.Vector3(...p);
    });
    const shape = new THREE.BufferGeometry().setFromPoints([corners[0], corners[1], corners[2], corners[0], corners[2], corners[3]]);
    const material = new THREE.MeshBasicMaterial({ color: COLOURS.plane, transparent: true, opacity: 0.25, side: THREE.DoubleSide, depthWrite: false });
    this.groups.plane.add(new THREE.Mesh(shape, material));
    this.render();
  }

  // The direction the camera looks from, as /snapshot.png's azimuth and elevation in degrees.
  viewAngles() {
    const d = this.camera.position.clone().sub(this.controls.target);
    const degrees = 180 / Math.PI;
    return { azimuth: Math.atan2(d.y, d.x) * degrees, elevation: Math.asin(Math.max(-1, Math.min(1, d.z / (d.length() || 1)))) * degrees };
  }

  show(name, visible) {
    this.groups[name].visible = visible;
    this.render();
  }

  hover(event) {
    const rect = this.renderer.domElement.getBoundingClientRect();
    const pointer = new THREE.Vector2(((event.clientX - rect.left) / rect.width) * 2 - 1, -((event.clientY - rect.top) / rect.height) * 2 + 1);
    this.raycaster.setFromCamera(pointer, this.camera);
    const hit = this.raycaster.intersectObjects(this.groups.obstacles.children, false)[0];
    if (!hit) { this.tooltip.hidden = true; return; }
    const { id, weight, triangles } = hit.object.userData;
    this.tooltip.textContent = `${id}: λ = ${Number(weight.toPrecision(3))}, ${triangles} triangles`;
    this.tooltip.style.left = `${event.clientX - rect.left + 12}px`;
    this.tooltip.style.top = `${event.clientY - rect.top + 12}px`;
    this.tooltip.hidden = false;
  }
}
