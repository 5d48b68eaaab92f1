// Talking to the study server without ever losing an answer.
//
// Every submission carries a client-generated id; the server stores it with its answer, so
// sending the same request again (after a timeout, a dropped connection, a reload) is safe.
// Network failures and 5xx answers are retried with exponential back-off while a banner says
// what is happening; 4xx answers are final and come back as ApiError with the server's message.
// A submission in flight is also kept in localStorage until it is answered, and re-sent after
// a reload, so closing the tab mid-request loses nothing either.

const statusBox = () => document.getElementById("status");
const statusText = () => document.getElementById("status-text");
const retryButton = () => document.getElementById("status-retry");

let token = null;
let pendingKey = null;

export class ApiError extends Error {
  constructor(status, detail, currentPage) {
    super(detail || `request failed (${status})`);
    this.status = status;
    this.currentPage = currentPage || null;
  }
}

export function setToken(value, storageKey) {
  token = value;
  pendingKey = `${storageKey}:pending`;
}

function randomHex(bytes) {
  const a = new Uint8Array(bytes);
  crypto.getRandomValues(a);
  return Array.from(a, (b) => b.toString(16).padStart(2, "0")).join("");
}

export function newSubmissionId() {
  // randomUUID needs a secure context; the hex fallback is as unique.
  return typeof crypto.randomUUID === "function" ? crypto.randomUUID() : randomHex(16);
}

export function newToken() {
  const a = new Uint8Array(32);
  crypto.getRandomValues(a);
  return btoa(String.fromCharCode(...a)).replace(/\+/g, "-").replace(/\//g, "_").replace(/=+$/, "");
}

function showStatus(kind, text, canRetry) {
  const box = statusBox();
  if (!box) return;
  box.className = `status ${kind}`;
  statusText().textContent = text;
  retryButton().hidden = !canRetry;
  box.hidden = false;
}

export function clearStatus() {
  const box = statusBox();
  if (box) box.hidden = true;
}

export function showError(text) {
  showStatus("error", text, false);
}

function sleep(ms, wake) {
  return new Promise((resolve) => {
    const t = setTimeout(resolve, ms);
    wake.now = () => { clearTimeout(t); resolve(); };
  });
}

const RETRYABLE = new Set([408, 425, 429, 500, 502, 503, 504]);

async function once(method, path, body) {
  const headers = { Accept: "application/json" };
  if (body !== undefined) headers["Content-Type"] = "application/json";
  if (token) headers.Authorization = `Bearer ${token}`;
  const controller = new AbortController();
  const timer = setTimeout(() => controller.abort(), 20000);
  try {
    return await fetch(path, {
      method,
      headers,
      body: body === undefined ? undefined : JSON.stringify(body),
      signal: controller.signal,
      cache: "no-store",
    });
  } finally {
    clearTimeout(timer);
  }
}

// Send a request until the server answers it (2xx or 4xx). `saving` shows a saving notice.
export async function request(method, path, body, { saving = false } = {}) {
  const persist = method !== "GET" && pendingKey;
  if (persist) localStorage.setItem(pendingKey, JSON.stringify({ method, path, body }));
  let attempt = 0;
  let slowTimer = null;
  if (saving) slowTimer = setTimeout(() => showStatus("saving", "Saving your answer…", false), 600);
  try {
    for (;;) {
      let response = null;
      let problem = "";
      try {
        response = await once(method, path, body);
      } catch (err) {
        problem = navigator.onLine === false ? "You seem to be offline." : "The server could not be reached.";
      }
      if (response && response.ok) {
        if (persist) localStorage.removeItem(pendingKey);
        clearStatus();
        return response.status === 204 ? null : await response.json();
      }
      if (response && !RETRYABLE.has(response.status)) {
        if (persist) localStorage.removeItem(pendingKey);
        clearStatus();
        let detail = "";
        let current = null;
        try {
          const data = await response.json();
          detail = typeof data.detail === "string" ? data.detail : JSON.stringify(data.detail);
          current = data.current_page || null;
        } catch (err) {
          detail = `the server answered ${response.status}`;
        }
        throw new ApiError(response.status, detail, current);
      }
      if (response) problem = `The server is busy (${response.status}).`;
      attempt += 1;
      const delay = Math.min(30000, 1000 * 2 ** Math.min(attempt - 1, 5)) * (0.75 + Math.random() * 0.5);
      const wake = {};
      retryButton().onclick = () => wake.now && wake.now();
      let left = Math.round(delay / 1000);
      const tick = () => showStatus(
        "",
        `${problem} Your answer is kept in this tab and will be sent again in ${left} s (attempt ${attempt}). Please do not close this tab.`,
        true,
      );
      tick();
      const countdown = setInterval(() => { left = Math.max(0, left - 1); tick(); }, 1000);
      await sleep(delay, wake);
      clearInterval(countdown);
    }
  } finally {
    if (slowTimer) clearTimeout(slowTimer);
  }
}

// A submission that did not get its answer before the last reload.
export async function resendPending() {
  if (!pendingKey) return;
  const raw = localStorage.getItem(pendingKey);
  if (!raw) return;
  let item = null;
  try { item = JSON.parse(raw); } catch (err) { localStorage.removeItem(pendingKey); return; }
  try {
    await request(item.method, item.path, item.body, { saving: true });
  } catch (err) {
    // A 4xx: the page moved on or the answer was already stored; the page reload decides.
  }
}

export const get = (path) => request("GET", path);
export const post = (path, body, opts) => request("POST", path, body, opts);
