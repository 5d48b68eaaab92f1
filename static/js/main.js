// The study page: enter from the link, then always show the page the server says we are on.

import { ApiError, get, newSubmissionId, newToken, post, resendKept, setToken, showError, showNotice } from "./api.js";
import { draftFor, dropDraftsBut, setDraftOwner } from "./lib/drafts.js";
import { textCard } from "./ui.js";
import { focusHeading, h } from "./lib/dom.js";
import { returnBlock } from "./platform.js";
import { pageKind } from "./page_kinds.js";

const app = document.getElementById("app");
let info = null;
let visibleMs = 0;
let visibleSince = null;
let currentKey = null;
let tokenKey = null;
let shownKey = null; // the page this participant's newest tab shows: another tab moved on when it changes
let stale = false;

function resetVisibleTime() {
  visibleMs = 0;
  visibleSince = document.visibilityState === "visible" ? performance.now() : null;
}

function visibleTime() {
  return Math.round(visibleMs + (visibleSince === null ? 0 : performance.now() - visibleSince));
}

document.addEventListener("visibilitychange", () => {
  if (document.visibilityState === "visible") visibleSince = performance.now();
  else if (visibleSince !== null) { visibleMs += performance.now() - visibleSince; visibleSince = null; }
});

function setHeader(page) {
  document.getElementById("progress-bar").style.width = page ? `${Math.round((100 * page.step) / page.steps)}%` : "0";
  const progress = document.getElementById("progress");
  // An end that is not a completion has no progress to show.
  progress.hidden = !page || ["declined", "refused_browser", "timed_out"].includes(page.kind);
  if (page) {
    progress.setAttribute("aria-valuemax", String(page.steps));
    progress.setAttribute("aria-valuenow", String(page.step));
    progress.setAttribute("aria-valuetext", `Page ${page.step} of ${page.steps}`);
  }
  const badge = document.getElementById("robot-badge");
  if (page && page.robot) {
    badge.textContent = `Robot ${page.robot.position} of ${page.robot.count}: ${page.robot.name}`;
    badge.hidden = false;
  } else {
    badge.hidden = true;
  }
}

// Each new page takes the keyboard focus to its heading: a screen reader reads it from the
// top, and Tab goes on to the page's first control.
function show(...nodes) {
  app.replaceChildren(...nodes);
  window.scrollTo(0, 0);
  focusHeading(app);
}

// A page the server does not serve (no session, or an entry it refused); `kind` names it for
// body[data-page] as the served pages are named.
function messagePage(title, texts, end = null, kind = "message", reason = null) {
  setHeader(null);
  document.body.dataset.page = kind;
  const card = textCard(title, texts);
  // The server's reason, for a message to the researchers.
  if (reason) card.append(h("p", { class: "muted small", id: "reason" }, `Reason: ${reason}.`));
  card.append(...returnBlock(end));
  show(card);
}

// A new session on the next load: the server restarts a participant the browser check refused
// (app/study/arrival.py); anyone else gets their own page again or "already taken".
function startAgain() {
  if (tokenKey) {
    // The old token goes with the new entry: it shows the server this is the same browser.
    const old = localStorage.getItem(tokenKey);
    if (old) localStorage.setItem(`${tokenKey}:previous`, old);
    localStorage.removeItem(tokenKey);
  }
  window.location.reload();
}

// Submit the current page; resolves with the server's answer (or throws ApiError for 4xx).
// An answer that moved on carries the next page: it is shown without asking the server again.
async function submit(page, data) {
  const body = { submission_id: newSubmissionId(), data, visible_ms: visibleTime() };
  const answer = await post(`/api/participant/pages/${encodeURIComponent(page.key)}`, body, { saving: true });
  // The server has the answer (a comprehension check's wrong one too): the draft is done.
  draftFor(page.key).clear();
  if (answer.advanced) await (answer.page ? render(answer.page) : load());
  return answer;
}

// Read the page the server says we are on and show it (the first load, a reload, the back
// button, or after an answer that did not come with its page).
async function load() {
  let page;
  try {
    page = await get("/api/participant/page");
  } catch (err) {
    if (err instanceof ApiError && err.status === 401) {
      messagePage("Your session has ended", ["Please open the study link from the recruitment platform again. If you continued the study on another device, please carry on there."]);
      return;
    }
    throw err;
  }
  render(page);
}

const STALE = "This page was already answered in another tab or window of this study, and the study has gone on there. What you marked or typed on this page in this tab was not sent.";

// This tab shows a page the participant has left (in another tab): say so, keep the page in
// view but out of use, and go on to the current page when the participant says so.
function showStale(text = STALE) {
  if (stale) return;
  stale = true;
  app.inert = true;
  app.classList.add("stale");
  showNotice(text, "Go to the current page", () => {
    stale = false;
    app.inert = false;
    app.classList.remove("stale");
    load().catch(fail);
  });
}

// Another tab of this participant shows another page now: when the server agrees that this
// tab's page is over, this tab is stale.
window.addEventListener("storage", (event) => {
  if (!shownKey || event.key !== shownKey || !event.newValue || event.newValue === currentKey || stale) return;
  get("/api/participant/page").then((page) => { if (page.key !== currentKey) showStale(); }).catch(() => {});
});

function render(page) {
  const kind = pageKind(page.kind);
  app.classList.toggle("wide", kind.wide);
  setHeader(page);
  if (page.key !== currentKey) {
    resetVisibleTime();
    // One history entry per page, so the back button stays here and shows the current page.
    if (currentKey === null) history.replaceState({ key: page.key }, "");
    else history.pushState({ key: page.key }, "");
    currentKey = page.key;
  }
  dropDraftsBut(page.key);
  try {
    if (shownKey) localStorage.setItem(shownKey, page.key);
  } catch (err) {
    // Without storage another tab is told only when it sends something.
  }
  document.body.dataset.page = page.kind;
  const ctx = {
    info,
    submit: (data) => submit(page, data),
    reload: load,
    show,
    startAgain,
    draft: (part = null) => draftFor(page.key, part),
    stale: showStale,
    onWrongPage: async (err) => {
      if (err instanceof ApiError && err.status === 409 && err.currentPage && err.currentPage !== page.key) {
        showStale();
        return true;
      }
      return false;
    },
  };
  show(kind.render(page, ctx));
}

window.addEventListener("popstate", () => { load().catch(fail); });

function fail(err) {
  showError(`Something went wrong: ${err.message || err}. Please reload the page; your answers so far are saved.`);
}

async function boot() {
  const params = Object.fromEntries(new URLSearchParams(window.location.search));
  info = await get("/api/study");
  document.title = info.title;
  document.getElementById("study-title").textContent = info.title;
  if (params.assignmentId === "ASSIGNMENT_ID_NOT_AVAILABLE") {
    messagePage(info.title, info.preview);
    return;
  }
  // One token per study and platform id in this browser: the same browser always comes back as
  // the same participant. Another browser or device has its own; the server decides whether
  // that one may start again (refused by the browser check) or continue (a device change).
  const who = params.PROLIFIC_PID || params.workerId || "anonymous";
  const storageKey = `calibrate:${info.id}:${who}`;
  tokenKey = `${storageKey}:token`;
  let token = localStorage.getItem(tokenKey);
  if (!token) {
    token = newToken();
    // Kept before the first request: a retried entry must carry the same token.
    localStorage.setItem(tokenKey, token);
  }
  // From here on, an answer kept from before a reload or from a closed tab is in storage
  // until the server has answered it; nothing below writes over it.
  setToken(token, storageKey);
  setDraftOwner(storageKey, token);
  shownKey = `${storageKey}:shown`;
  const previous = localStorage.getItem(`${tokenKey}:previous`);
  try {
    await post("/api/participants", previous ? { token, params, previous_token: previous } : { token, params });
    localStorage.removeItem(`${tokenKey}:previous`);
  } catch (err) {
    if (err instanceof ApiError && err.status === 409) { messagePage("Thank you for your interest", info.already_taken, err.end, "already_taken", err.message); return; }
    if (err instanceof ApiError && err.status === 403 && err.end) { messagePage("This study is closed", info.closed, err.end, "closed"); return; }
    if (err instanceof ApiError && err.status === 403) { messagePage("This link cannot start the study", [err.message]); return; }
    throw err;
  }
  // The kept answers go out before the page is read, so the page shown is the one after them
  // (the page the last of them came back with, or else the page read now).
  const after = await resendKept();
  if (after && after.page) render(after.page);
  else await load();
}

boot().catch(fail);
