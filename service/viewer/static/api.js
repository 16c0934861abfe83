// Calls to the rfvol service, with its API key and its RFC 9457 problem bodies turned into readable errors.

const KEY_STORAGE = "rfvol-api-key";

export class ServiceProblem extends Error {
  constructor(status, body) {
    const title = body && body.title ? body.title : `HTTP ${status}`;
    const detail = body && body.detail ? body.detail : "";
    super(detail ? `${title}: ${detail}` : title);
    this.status = status;
    this.body = body || {};
  }
}

// The key lives for this tab (sessionStorage) unless the user ticks "remember" (localStorage).
export function apiKey() {
  return sessionStorage.getItem(KEY_STORAGE) || localStorage.getItem(KEY_STORAGE) || "";
}

export function keyRemembered() {
  return localStorage.getItem(KEY_STORAGE) !== null;
}

export function setApiKey(value, remember) {
  sessionStorage.removeItem(KEY_STORAGE);
  localStorage.removeItem(KEY_STORAGE);
  if (value) (remember ? localStorage : sessionStorage).setItem(KEY_STORAGE, value);
}

async function request(method, path, body) {
  const headers = {};
  const key = apiKey();
  if (key) headers["X-API-Key"] = key;
  if (body !== undefined) headers["Content-Type"] = "application/json";
  let response;
  try {
    response = await fetch(path, { method, headers, body: body === undefined ? undefined : JSON.stringify(body) });
  } catch (error) {
    throw new ServiceProblem(0, { title: "The service cannot be reached", detail: String(error) });
  }
  if (!response.ok) {
    let problem = null;
    try { problem = await response.json(); } catch (_) { problem = null; }
    if (response.status === 401 && problem) problem.detail = `${problem.detail || ""} — enter the API key above`.trim();
    throw new ServiceProblem(response.status, problem);
  }
  return response;
}

export async function getJson(path) {
  return (await request("GET", path)).json();
}

export async function postJson(path, body) {
  return (await request("POST", path, body)).json();
}

export async function getBlob(path) {
  const response = await request("GET", path);
  return { blob: await response.blob(), headers: response.headers };
}
