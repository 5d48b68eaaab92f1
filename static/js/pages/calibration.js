// Watch the robot's demonstrations one after another in the study's player, each to the end.
//
// A play is logged only once its scene is loaded and its first frame fully on screen; the
// player then plays the motion once and stops on its last frame, its end is logged, and the
// server checks that end against the logged start. A replay is a new play, logged the same way.
import { ApiError, newSubmissionId, post } from "../api.js";
import { loadPlayer } from "/static/viewer/player.js";
import { h, paragraphs, actions, errorLine, busy, liveRegion } from "../lib/dom.js";
import { send } from "../ui.js";

const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

export const wide = true;

export function render(page, ctx) {
  const c = page.content;
  const demos = c.demonstrations.map((d) => ({ ...d }));
  const n = demos.length;
  // Focus rests on the frame while a motion plays (its button is gone), then moves to the next
  // button, so it never drops to the page body.
  const frame = h("div", { class: "viewer-frame", id: "viewer-frame", tabindex: -1, role: "region", "aria-label": "Robot motion player" });
  const live = liveRegion();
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
        h("div", {}, h("div", { class: "name" }, `Motion ${i + 1}`), h("div", { class: "state" }, state)), btn);
    }));
    const left = demos.filter((d) => !d.watched).length;
    go.disabled = playing || left > 0;
    hint.textContent = left ? `Watch ${left} more motion${left > 1 ? "s" : ""} to continue.` : "You have watched every motion. You may replay any of them, or continue.";
  }

  // Over the stopped player (its last frame stays visible) or an empty frame.
  function overlay(text, buttonLabel, index, iframe, focus) {
    const btn = h("button", { class: "primary", type: "button", id: "play-next" }, buttonLabel);
    btn.addEventListener("click", () => (index === null ? go.click() : play(index)));
    const panel = h("div", { class: iframe ? "viewer-overlay bottom" : "viewer-overlay" }, h("p", {}, text), btn);
    frame.replaceChildren(...(iframe ? [iframe, panel] : [panel]));
    if (focus) btn.focus();
  }

  function idle(afterIndex, iframe = null, focus = false) {
    const next = firstUnwatched();
    let text;
    if (next === -1) text = afterIndex === null ? "You have watched every motion." : `Motion ${afterIndex + 1} finished. You have watched every motion.`;
    else text = afterIndex === null ? `Press play to watch motion ${next + 1} of ${n}.` : `Motion ${afterIndex + 1} finished.`;
    overlay(text, next === -1 ? "Continue" : `Play motion ${next + 1}`, next === -1 ? null : next, iframe, focus);
    if (afterIndex !== null) live.say(text);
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
      const iframe = h("div", { title: `Motion ${index + 1} of the robot`, id: "viewer", style: "position:absolute;inset:0" });
      const loading = h("div", { class: "viewer-overlay" }, h("p", {}, `Loading motion ${index + 1}…`));
      frame.replaceChildren(iframe, loading);
      frame.focus({ preventScroll: true });
      live.say(`Loading motion ${index + 1}.`);
      const player = await loadPlayer(iframe, d.recording_url);
      const bar = h("div");
      const progress = h("div", { class: "play-progress", style: "position:absolute;left:0;right:0;bottom:0;margin:0;border-radius:0" }, bar);
      frame.replaceChildren(iframe, progress);
      live.say(`Motion ${index + 1} is playing.`);
      // The scene is on screen: the watch time starts now. The server's index of the
      // demonstration (a pre-study trial lists only its own one).
      const start = await post(`/api/participant/demonstrations/${d.index}/plays`, { submission_id: newSubmissionId() });
      await player.play((f) => { bar.style.width = `${100 * f}%`; });
      await endPlay(d.index, start.number);
      d.watched = true;
      d.plays += 1;
      playing = false;
      renderList(null);
      idle(index, iframe, true);
    } catch (err) {
      playing = false;
      if (await ctx.onWrongPage(err)) return;
      error.show(err instanceof ApiError ? err.message : `The motion could not be played (${err.message}). Please try again.`);
      renderList(null);
      idle(null, null, true);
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
    h("div", { class: "calibration" }, frame, h("div", { class: "calibration-side" }, h("h2", { style: "margin-top:0" }, "Motions"), list, error.el, actions(hint, go))),
    live.el,
  );
}
