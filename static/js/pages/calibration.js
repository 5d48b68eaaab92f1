// Watch the robot's demonstrations one after another in viser's own player, each to the end.
//
// A play is logged when it starts; when the recording's full length has passed (timed from
// the moment the player page has loaded the pre-fetched recording) its end is logged, and the
// server checks that end against the logged start. Replays are allowed and logged the same way.
import { ApiError, newSubmissionId, post } from "../api.js";
import { h, paragraphs, actions, errorLine, busy } from "../ui.js";
import { send } from "./common.js";

const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

function onLoad(iframe) {
  return new Promise((resolve) => iframe.addEventListener("load", resolve, { once: true }));
}

// The player's own pause, scrub and speed controls would let the timer and the motion drift
// apart; the recording plays once through at normal speed instead.
function hidePlayerControls(iframe) {
  try {
    const doc = iframe.contentDocument;
    if (!doc) return;
    const style = doc.createElement("style");
    style.textContent = ".playback-controls, [class*='playbackBar'], [class*='PlaybackBar'] { display: none !important; }";
    doc.head.append(style);
  } catch (err) {
    // A cross-origin player cannot be styled; the server-side timing check still holds.
  }
}

export function calibration(page, ctx) {
  const c = page.content;
  const demos = c.demonstrations.map((d) => ({ ...d }));
  const n = demos.length;
  const frame = h("div", { class: "viewer-frame", id: "viewer-frame" });
  const list = h("ol", { class: "motions", id: "motions" });
  const error = errorLine();
  const go = h("button", { class: "primary", type: "button", id: "continue" }, "Continue");
  const hint = h("span", { class: "hint" });
  let playing = false;

  const firstUnwatched = () => demos.findIndex((d) => !d.watched);

  function renderList(current) {
    list.replaceChildren(...demos.map((d, i) => {
      const state = playing && i === current ? "playing…" : d.watched ? `watched ✓${d.plays > 1 ? ` (${d.plays}×)` : ""}` : "not watched yet";
      const unlocked = i === 0 || demos[i - 1].watched;
      const btn = h("button", { type: "button", class: "toggle", disabled: playing || !unlocked, "data-index": i }, d.watched ? "Replay" : "Play");
      btn.addEventListener("click", () => play(i));
      return h("li", { class: `motion${d.watched ? " watched" : ""}${i === current ? " current" : ""}` },
        h("span", { class: "name" }, `Motion ${i + 1}`), btn, h("span", { class: "state" }, state));
    }));
    const left = demos.filter((d) => !d.watched).length;
    go.disabled = playing || left > 0;
    hint.textContent = left ? `Watch ${left} more motion${left > 1 ? "s" : ""} to continue.` : "You have watched every motion. You may replay any of them, or continue.";
  }

  function overlay(text, buttonLabel, index) {
    const btn = h("button", { class: "primary", type: "button", id: "play-next" }, buttonLabel);
    btn.addEventListener("click", () => (index === null ? go.click() : play(index)));
    frame.replaceChildren(h("div", { class: "viewer-overlay" }, h("p", {}, text), btn));
  }

  function idle(afterIndex) {
    const next = firstUnwatched();
    if (next === -1) overlay(afterIndex === null ? "You have watched every motion." : `Motion ${afterIndex + 1} finished. You have watched every motion.`, "Continue", null);
    else if (afterIndex === null) overlay(`Press play to watch motion ${next + 1} of ${n}.`, `Play motion ${next + 1}`, next);
    else overlay(`Motion ${afterIndex + 1} finished.`, `Play motion ${next + 1}`, next);
  }

  async function endPlay(index, number) {
    for (let attempt = 0; ; attempt += 1) {
      try {
        return await post(`/api/participant/demonstrations/${index}/plays/${number}/end`, { submission_id: newSubmissionId() });
      } catch (err) {
        // The server's clock may see a little less time than ours: wait and tell it again.
        if (err instanceof ApiError && err.status === 409 && /not finished/.test(err.message) && attempt < 5) { await sleep(700); continue; }
        throw err;
      }
    }
  }

  async function play(index) {
    if (playing) return;
    playing = true;
    error.hide();
    renderList(index);
    const d = demos[index];
    try {
      frame.replaceChildren(h("div", { class: "viewer-overlay" }, h("p", {}, `Loading motion ${index + 1}…`)));
      await fetch(d.recording_url, { cache: "force-cache" });
      const start = await post(`/api/participant/demonstrations/${index}/plays`, { submission_id: newSubmissionId() });
      const url = `${c.viewer_url}?playbackPath=${encodeURIComponent(d.recording_url)}`;
      const iframe = h("iframe", { src: url, title: `Motion ${index + 1} of the robot`, id: "viewer" });
      const bar = h("div");
      const progress = h("div", { class: "play-progress", style: "position:absolute;left:0;right:0;bottom:0;margin:0;border-radius:0" }, bar);
      frame.replaceChildren(iframe, progress);
      await onLoad(iframe);
      hidePlayerControls(iframe);
      const t0 = performance.now();
      const total = d.duration_s * 1000;
      while (performance.now() - t0 < total + 250) {
        bar.style.width = `${Math.min(100, (100 * (performance.now() - t0)) / total)}%`;
        await sleep(100);
      }
      await endPlay(index, start.number);
      d.watched = true;
      d.plays += 1;
      playing = false;
      renderList(null);
      idle(index);
    } catch (err) {
      playing = false;
      if (await ctx.onWrongPage(err)) return;
      error.show(err instanceof ApiError ? err.message : `The motion could not be played (${err.message}). Please try again.`);
      renderList(null);
      idle(null);
    }
  }

  go.addEventListener("click", busy(go, () => send(ctx, {}, error)));
  renderList(null);
  idle(null);
  return h(
    "div",
    { class: "card" },
    h("h1", {}, `Watch ${page.robot.name}`),
    ...paragraphs(c.paragraphs),
    h("div", { class: "calibration" }, frame, h("div", {}, h("h2", { style: "margin-top:0" }, "Motions"), list)),
    error.el,
    actions(hint, go),
  );
}
