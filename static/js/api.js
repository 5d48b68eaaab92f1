// Talking to the study server without ever losing an answer.
//
// Every answer (a page submission, a game move, a play of a demonstration) carries a
// client-generated `submission_id`; the server stores it with its answer (`once`), so sending
// the same request again (after a timeout, a dropped connection, a reload) stores it once.
// Network failures and 5xx answers are retried with exponential back-off while a banner says
// what is happening; 4xx answers are final and come back as ApiError with the server's message.
//
// Until the server has answered it, an answer is also kept in localStorage (with its
// submission id), so a reload, a closed tab or a crashed browser loses nothing: `resendKept`
// sends what is kept when the page comes back, before anything else is submitted. Requests
// without a submission id (the entry, reading a page) are not kept: they carry no answer.
import { ApiError, apiError, jsonInit } from "./lib/http.js";

export { ApiError };

const statusBox = () => document.getElementById("status");
const statusText = () => document.getElementById("status-text");
const retryButton = () => document.getElementById("status-retry");

let token = null;
let keptKey = null;

export function setToken(value, storageKey) {
  token = value;
  keptKey = `${storageKey}:pending`;
}

// -- answers kept across reloads ---------------------------------------------------------------
// A list in sending order: a page's answer can follow a game move that was kept before it.

// An answer's own id: `submission_id`, or `client_id` (an adaptive estimate's).
const answerId = (body) => (body && (body.submission_id || body.client_id)) || null;

function readKept() {
  if (!keptKey) return [];
  try {
    const list = JSON.parse(localStorage.getItem(keptKey) || "[]");
    return Array.isArray(list) ? list.filter((x) => x && x.path && answerId(x.body)) : [];
  } catch (err) {
    return [];
  }
}

function writeKept(list) {
  try {
    if (list.length) localStorage.setItem(keptKey, JSON.stringify(list));
    else localStorage.removeItem(keptKey);
  } catch (err) {
    // Storage full or switched off: the answer is still sent and retried while the tab is open.
  }
}

function keep(item) {
  writeKept([...readKept().filter((x) => answerId(x.body) !== answerId(item.body)), item]);
}

function forget(id) {
  writeKept(readKept().filter((x) => answerId(x.body) !== id));
}

// -- ids --------------------------------------------------------------------------------------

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

// -- the banner ---------------------------------------------------------------------------------

// A notice that this tab is stale stays until its button is pressed: nothing the tab still
// sends or retries may hide it.
let notice = false;

function showStatus(kind, text, canRetry) {
  const box = statusBox();
  if (!box || notice) return;
  box.className = `status ${kind}`;
  statusText().textContent = text;
  retryButton().hidden = !canRetry;
  box.hidden = false;
}

export function clearStatus() {
  const box = statusBox();
  if (box && !notice) box.hidden = true;
}

// Say `text` in the banner with a button `label` that takes the keyboard focus; pressing it
// hides the banner and runs `onGo`. Until then the banner shows nothing else.
export function showNotice(text, label, onGo) {
  const box = statusBox();
  const go = document.getElementById("status-go");
  if (!box || !go) return;
  notice = false;
  showStatus("error stale-notice", text, false);
  notice = true;
  go.textContent = label;
  go.hidden = false;
  go.onclick = () => {
    notice = false;
    go.hidden = true;
    box.hidden = true;
    onGo();
  };
  go.focus();
}

export function showError(text) {
  showStatus("error", text, false);
}

// -- sending ------------------------------------------------------------------------------------

// Waits `ms`, or less when woken: by the banner's retry button or by the browser coming back
// online, so an answer goes out as soon as it can.
const sleepers = new Set();
window.addEventListener("online", () => { for (const wake of sleepers) wake(); });

function sleep(ms) {
  return new Promise((resolve) => {
    const done = () => { clearTimeout(t); sleepers.delete(done); resolve(); };
    const t = setTimeout(done, ms);
    sleepers.add(done);
    const retry = retryButton();
    if (retry) retry.onclick = done;
  });
}

const RETRYABLE = new Set([408, 425, 429, 500, 502, 503, 504]);

async function attempt(method, path, body) {
  const init = jsonInit(method, body, token ? { Authorization: `Bearer ${token}` } : {});
  const controller = new AbortController();
  const timer = setTimeout(() => controller.abort(), 20000);
  try {
    return await fetch(path, { ...init, signal: controller.signal, cache: "no-store" });
  } finally {
    clearTimeout(timer);
  }
}

// Send a request until the server answers it (2xx or 4xx). `saving` shows a saving notice.
export async function request(method, path, body, { saving = false } = {}) {
  const id = method !== "GET" && keptKey && answerId(body);
  if (id) keep({ method, path, body });
  let tries = 0;
  let slowTimer = null;
  if (saving) slowTimer = setTimeout(() => showStatus("saving", "Saving your answer…", false), 600);
  try {
    for (;;) {
      let response = null;
      let problem = "";
      try {
        response = await attempt(method, path, body);
      } catch (err) {
        problem = navigator.onLine === false ? "You seem to be offline." : "The server could not be reached.";
      }
      if (response && (response.ok || !RETRYABLE.has(response.status))) {
        // Answered for good, stored or refused: sending it again would change nothing.
        if (id) forget(id);
        clearStatus();
        if (!response.ok) throw await apiError(response);
        return response.status === 204 ? null : await response.json();
      }
      if (response) problem = `The server is busy (${response.status}).`;
      // The retry banner says more than "saving" would.
      clearTimeout(slowTimer);
      tries += 1;
      const delay = Math.min(30000, 1000 * 2 ** Math.min(tries - 1, 5)) * (0.75 + Math.random() * 0.5);
      let left = Math.round(delay / 1000);
      const what = id
        ? "Your answer is kept in this browser, also if you reload or close the page, and will be sent"
        : "The page will try";
      const tick = () => showStatus("", `${problem} ${what} again in ${left} s (attempt ${tries}).`, true);
      tick();
      const countdown = setInterval(() => { left = Math.max(0, left - 1); tick(); }, 1000);
      await sleep(delay);
      clearInterval(countdown);
    }
  } finally {
    clearTimeout(slowTimer);
  }
}

// Send the answers kept from before the last reload (or from a closed tab), oldest first.
// Each goes out with its own submission id, so one the server did store before the
// connection dropped is not stored again. Resolves with the server's answer to the last of
// them (a page answer's carries the page the participant is on now), or null when nothing
// was kept or the last was refused.
export async function resendKept() {
  let last = null;
  for (const item of readKept()) {
    try {
      last = await request(item.method, item.path, item.body, { saving: true });
    } catch (err) {
      // A 4xx: the page had moved on or the answer was refused; loading the page shows where
      // the participant is.
      if (!(err instanceof ApiError)) throw err;
      last = null;
    }
  }
  return last;
}

export const get = (path) => request("GET", path);
export const post = (path, body, opts) => request("POST", path, body, opts);
