// The viewer page: pick a scene, draw it, plan from the controls, show the answer or the service's error.

import { apiKey, getBlob, getJson, keyRemembered, postJson, setApiKey } from "./api.js";
import { SceneView } from "./scene3d.js";
import { SlicePanel } from "./slice.js";

const $ = (id) => document.getElementById(id);
const state = { sceneId: null, scene: null, geometry: null, plan: null, weights: {} };

function say(text, kind = "info") {
  const box = $("message");
  box.textContent = text;
  box.className = text ? kind : "";
}

function sayError(error) {
  say(error.message || String(error), "error");
}

function parsePoint(text, name) {
  const numbers = text.trim().split(/[\s,;]+/).filter(Boolean).map(Number);
  if (numbers.length !== 3 || numbers.some((n) => !Number.isFinite(n))) throw new Error(`${name} needs three numbers "x y z", got "${text}"`);
  return numbers;
}

function formatPoint(point) {
  return point ? point.join(" ") : "";
}

let view;
try {
  view = new SceneView($("view3d"), $("tooltip"));
} catch (error) {
  say(`This browser cannot draw WebGL (${error.message}); GET /scenes/{id}/snapshot.png gives a picture instead.`, "error");
}
const slices = new SlicePanel(
  { quantity: $("slice-quantity"), axis: $("slice-axis"), index: $("slice-index"), indexValue: $("slice-index-value"), image: $("slice-image"), overlay: $("slice-overlay"), info: $("slice-info") },
  (axis, coordinate, grid) => view && view.setPlane(axis, coordinate, grid),
  sayError,
);

// A plan with alternatives shows the one picked in the list (the first at first) and draws the others thin.
function showPlan(plan, picked = 0) {
  state.plan = plan;
  const others = plan && plan.alternatives && plan.alternatives.length ? plan.alternatives : [];
  const shown = others.length ? { ...plan, ...others[Math.min(picked, others.length - 1)] } : plan;
  const total = plan && plan.timings ? plan.timings.total ?? 0 : 0;
  $("result-length").textContent = shown ? shown.length.toFixed(4) : "–";
  $("result-length").dataset.value = shown ? String(shown.length) : "";
  $("result-clearance").textContent = shown ? shown.min_clearance.toFixed(4) : "–";
  $("result-time").textContent = plan ? `${(total * 1000).toFixed(0)} ms` : "–";
  $("result-plan").textContent = plan ? `${plan.id} (version ${plan.version})` : "–";
  $("result-plan").dataset.id = plan ? plan.id : "";
  listAlternatives(others, picked);
  if (!view) return;
  view.setPath(shown ? shown.path : null, shown && $("show-voxel-path").checked ? shown.voxel_path : null, shown ? shown.radius : 0);
  view.setAlternatives(others.filter((_, k) => k !== picked).map((a) => a.path));
  slices.setPath(shown ? shown.path : []);
}

function listAlternatives(alternatives, picked) {
  const list = $("alternatives-list");
  list.replaceChildren();
  alternatives.forEach((alternative, k) => {
    const item = document.createElement("li");
    const between = alternative.passes.map((pair) => pair.join("|")).join(", ");
    item.textContent = `${alternative.length.toFixed(3)} at ${alternative.min_clearance.toFixed(3)}: ${between}`;
    item.dataset.length = String(alternative.length);
    item.className = k === picked ? "picked" : "";
    item.addEventListener("click", () => showPlan(state.plan, k));
    list.appendChild(item);
  });
}

function showSites() {
  if (!view) return;
  const read = (id) => { try { return parsePoint($(id).value, id); } catch (_) { return null; } };
  const via = $("via").value.split("\n").filter((l) => l.trim()).map((l) => { try { return parsePoint(l, "via"); } catch (_) { return null; } }).filter(Boolean);
  view.setSites(read("start"), read("goal"), via, Number($("radius").value) || 0);
}

function fillControls(query) {
  if (!query) return;
  $("start").value = formatPoint(query.start);
  $("goal").value = formatPoint(query.goal);
  $("via").value = (query.via || []).map(formatPoint).join("\n");
  $("radius").value = String(query.radius ?? 0);
  if (query.mode) $("mode").value = query.mode;
  $("alpha").value = query.alpha ?? "";
  $("alternatives").value = String(query.alternatives ?? 1);
  for (const [id, value] of Object.entries(query.weights || {})) setWeight(id, Number(value));
  showSites();
}

// λ per obstacle: the number is kept as given (a stored plan may use any λ); the slider moves it on a log scale.
function setWeight(id, value) {
  const slider = document.querySelector(`#weights input[data-obstacle="${CSS.escape(id)}"]`);
  if (!slider) return;
  slider.value = String(Math.log10(value));
  showWeight(id, value);
}

function showWeight(id, value) {
  const obstacle = state.geometry.obstacles.find((o) => o.id === id);
  if (obstacle && Math.abs(value - obstacle.weight) <= 1e-12 * obstacle.weight) delete state.weights[id];
  else state.weights[id] = value;
  const output = document.querySelector(`#weights output[data-obstacle="${CSS.escape(id)}"]`);
  if (output) output.textContent = String(Number(value.toPrecision(4)));
}

function buildWeightsAndLegend(geometry, kept) {
  const weights = $("weights"), legend = $("legend");
  weights.replaceChildren();
  legend.replaceChildren();
  weights.className = geometry.obstacles.length ? "" : "muted";
  if (!geometry.obstacles.length) weights.textContent = "no obstacles";
  state.weights = {};
  const bounds = document.createElement("li");
  bounds.className = "bounds";
  bounds.textContent = geometry.bounds_mode === "centre"
    ? "bounds — centre: they confine the robot's centre only (dashed)"
    : "bounds — walls: the whole ball stays inside them";
  legend.append(bounds);
  for (const obstacle of geometry.obstacles) {
    const row = document.createElement("label");
    row.className = "weight-row";
    const name = document.createElement("span");
    const value = document.createElement("output");
    const slider = document.createElement("input");
    Object.assign(slider, { type: "range", min: "-1", max: "1", step: "0.01", value: String(Math.log10(obstacle.weight)) });
    slider.dataset.obstacle = value.dataset.obstacle = obstacle.id;
    slider.addEventListener("input", () => showWeight(obstacle.id, Number((10 ** Number(slider.value)).toPrecision(3))));
    name.textContent = obstacle.id;
    row.append(name, value, slider);
    weights.append(row);
    showWeight(obstacle.id, kept && obstacle.id in kept ? kept[obstacle.id] : obstacle.weight);
    if (kept && obstacle.id in kept) slider.value = String(Math.log10(kept[obstacle.id]));
    const item = document.createElement("li");
    const swatch = document.createElement("span");
    swatch.className = "swatch";
    swatch.style.background = obstacle.colour;
    item.append(swatch, `${obstacle.id} — λ ${Number(obstacle.weight.toPrecision(3))}, ${obstacle.triangles} triangles`);
    legend.append(item);
  }
}

async function latestPlan(sceneId, version) {
  const plans = await getJson(`/scenes/${encodeURIComponent(sceneId)}/plans?limit=20`);
  const newest = plans.find((p) => p.version === version);
  if (!newest) return null;
  const plan = await getJson(`/scenes/${encodeURIComponent(sceneId)}/plans/${encodeURIComponent(newest.id)}`);
  return { ...plan, request: newest.request };  // the list carries the request the plan answered
}

const sleep = (ms) => new Promise((resolve) => setTimeout(resolve, ms));
let loading = 0;  // each load takes a ticket; a load that is no longer the newest stops drawing

class Superseded extends Error {}

function current(ticket) {
  if (ticket !== loading) throw new Superseded();
}

// The zone, once the scene's fields are in memory: a 409 says it is building (or being rebuilt after
// eviction or a restart; asking starts that), so ask again until it is ready or has failed.
async function zoneWhenReady(sceneId, ticket) {
  for (;;) {
    try {
      return await getJson(`/scenes/${encodeURIComponent(sceneId)}/zone`);
    } catch (error) {
      const body = error.body || {};
      if (error.status !== 409 || body.kind !== "scene_not_ready" || body.scene_status !== "building") throw error;
      current(ticket);
      say(`The scene is building: ${(100 * (body.progress || 0)).toFixed(0)}%`);
      await sleep(1000);
      current(ticket);
    }
  }
}

// Load (or reload) the chosen scene: geometry, zone, slice and path. After a change through the API the
// version differs, so the path shown is planned again on the new version with the current controls.
async function loadScene({ refresh = false } = {}) {
  const sceneId = state.sceneId;
  if (!sceneId) return;
  const ticket = ++loading;
  try {
    const previousVersion = state.scene ? state.scene.version : null;
    say(refresh ? "Refreshing…" : "Loading…");
    const geometry = await getJson(`/scenes/${encodeURIComponent(sceneId)}/geometry`);
    current(ticket);
    state.geometry = geometry;
    buildWeightsAndLegend(geometry, refresh ? { ...state.weights } : null);
    if (view) view.setGeometry(geometry, { keepCamera: refresh });
    const zone = await zoneWhenReady(sceneId, ticket);
    const scene = await getJson(`/scenes/${encodeURIComponent(sceneId)}`);
    current(ticket);
    state.scene = scene;
    $("scene-info").textContent = `${scene.name || scene.id} · version ${scene.version} · ${scene.shape.join("×")} voxels, pitch ${scene.pitch.toPrecision(4)} · bounds ${geometry.bounds_mode} · ${scene.status}`;
    if (view) view.setZone(zone);
    slices.setScene(sceneId, geometry.grid);
    await slices.load().catch(sayError);
    const plan = await latestPlan(sceneId, scene.version);
    current(ticket);
    if (!refresh || (!plan && !$("start").value)) fillControls(plan ? plan.request : geometry.query);
    showSites();
    const drawn = `${zone.voxels} zone voxels${zone.stride > 1 ? ` (every ${zone.stride}th drawn)` : ""}.`;
    if (plan) {
      showPlan(plan);
      say(`Showing plan ${plan.id}. ${drawn}`);
    } else if (refresh && previousVersion !== scene.version && $("start").value && $("goal").value) {
      await planFromControls();
    } else {
      showPlan(null);
      say(`${drawn} ${$("start").value && $("goal").value ? "Plan to see a path." : "Enter a start and a goal, then Plan."}`);
    }
  } catch (error) {
    if (!(error instanceof Superseded)) throw error;
  }
}

function requestFromControls() {
  const body = {
    start: parsePoint($("start").value, "start"),
    goal: parsePoint($("goal").value, "goal"),
    via: $("via").value.split("\n").filter((l) => l.trim()).map((l) => parsePoint(l, "via")),
    radius: Number($("radius").value || 0),
    mode: $("mode").value,
  };
  if ($("alpha").value !== "") body.alpha = Number($("alpha").value);
  if (Object.keys(state.weights).length) body.weights = { ...state.weights };
  const alternatives = Number($("alternatives").value || 1);
  if (alternatives !== 1) body.alternatives = alternatives;
  return body;
}

async function planFromControls() {
  if (!state.sceneId) { say("Choose a scene first.", "error"); return; }
  let body;
  try { body = requestFromControls(); } catch (error) { sayError(error); return; }
  showSites();
  say("Planning…");
  $("plan-button").disabled = true;
  const started = performance.now();
  try {
    const plan = await postJson(`/scenes/${encodeURIComponent(state.sceneId)}/plans`, body);
    showPlan(plan);
    say(`Planned in ${(performance.now() - started).toFixed(0)} ms (round trip).`);
  } catch (error) {
    showPlan(null);
    sayError(error);
  } finally {
    $("plan-button").disabled = false;
  }
}

async function snapshot() {
  if (!state.sceneId || !state.scene) { say("Choose a scene and wait until it is drawn.", "error"); return; }
  const query = new URLSearchParams({ voxel_path: String($("show-voxel-path").checked), plan: state.plan ? state.plan.id : "none" });
  if (view) {
    const { azimuth, elevation } = view.viewAngles();
    query.set("azimuth", azimuth.toFixed(2));
    query.set("elevation", elevation.toFixed(2));
  }
  const { blob } = await getBlob(`/scenes/${encodeURIComponent(state.sceneId)}/snapshot.png?${query}`);
  const link = document.createElement("a");
  link.href = URL.createObjectURL(blob);
  link.download = `${state.sceneId}-v${state.scene.version}.png`;
  link.click();
  setTimeout(() => URL.revokeObjectURL(link.href), 10000);
}

async function listScenes() {
  const select = $("scene-select");
  const scenes = await getJson("/scenes");
  select.replaceChildren(select.options[0]);
  for (const scene of scenes) {
    const option = document.createElement("option");
    option.value = scene.id;
    option.textContent = `${scene.name || scene.id} (${scene.status})`;
    select.append(option);
  }
  if (state.sceneId) select.value = state.sceneId;
}

function guard(work) {
  return (...args) => work(...args).catch(sayError);
}

$("api-key").value = apiKey();
$("remember-key").checked = keyRemembered();
const storeKey = () => setApiKey($("api-key").value, $("remember-key").checked);
$("api-key").addEventListener("change", guard(async () => { storeKey(); await listScenes(); await loadScene(); }));
$("remember-key").addEventListener("change", storeKey);
$("scene-select").addEventListener("change", guard(async () => {
  state.sceneId = $("scene-select").value || null;
  state.scene = null;
  const url = new URL(window.location);
  url.searchParams.set("scene", state.sceneId || "");
  history.replaceState(null, "", url);
  await loadScene();
}));
$("plan-button").addEventListener("click", guard(planFromControls));
$("refresh-button").addEventListener("click", guard(() => loadScene({ refresh: true })));
$("snapshot-button").addEventListener("click", guard(snapshot));
for (const id of ["start", "goal", "via", "radius"]) $(id).addEventListener("change", showSites);
$("show-zone").addEventListener("change", () => view && view.show("zone", $("show-zone").checked));
$("show-plane").addEventListener("change", () => view && view.show("plane", $("show-plane").checked));
$("show-voxel-path").addEventListener("change", () => showPlan(state.plan));

state.sceneId = new URLSearchParams(window.location.search).get("scene") || null;
guard(async () => { await listScenes(); await loadScene(); })().finally(() => { document.body.dataset.ready = "true"; });
