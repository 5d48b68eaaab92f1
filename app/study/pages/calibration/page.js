// Watch the robot's demonstrations one after another in the study's player, each to the end.
//
// A play is logged only once its scene is loaded and its first frame fully on screen; the
// player then plays the motion once and stops on its last frame, its end is logged, and the
// server checks that end against the logged start. A replay is a new play, logged the same way.
//
// The adaptive condition (`content.adaptive` set): the next motion is chosen from what this
// participant believes now. After each motion but the last, the page turns into the marking
// widget; the estimate goes to POST .../demonstrations/{i}/estimate (kept in the browser and
// sent again until the server has it, as every answer is), then the page says that it is
// choosing the next motion while it reads the page every `poll_ms` until the server has
// planned and recorded it (or fallen back to the prepared one), and plays it. After a reload
// the server's `state` of each motion (ready | planning | waiting) says where the page was.
// Each estimate starts from the one before it (kept as the page's draft of that estimate until
// the participant leaves the page), so the participant corrects it rather than starting over.
import { ApiError, get, newSubmissionId, post } from "../api.js";
import { loadPlayer } from "/static/viewer/player.js";
import { h, paragraphs, actions, errorLine, busy, liveRegion } from "../lib/dom.js";
import { markingCard } from "../lib/marking.js";
import { send } from "../ui.js";

const sleep = (ms) => new Promise((r) => setTimeout(r, ms));
// Past this, the page says the wait is longer than it should be (the server's deadline then
// gives the prepared motion).
const SLOW_WAIT_MS = 15000;

export const wide = true;

export function render(page, ctx) {
  const c = page.content;
  const adaptive = c.adaptive || null;
  const demos = c.demonstrations.map((d) => ({ ...d }));
  const estimated = new Set(adaptive ? adaptive.estimated : []);
  const n = demos.length;
  const robot = page.robot.name;
  // Focus rests on the frame while a motion plays (its button is gone), then moves to the next
  // button, so it never drops to the page body.
  const frame = h("div", { class: "viewer-frame", id: "viewer-frame", tabindex: -1, role: "region", "aria-label": "Robot motion player" });
  const live = liveRegion();
  const list = h("ol", { class: "motions", id: "motions" });
  const error = errorLine();
  const go = h("button", { class: "primary", type: "button", id: "continue" }, "Continue");
  const hint = h("span", { class: "hint" });
  let playing = false;
  let choosing = null; // the motion being chosen, while the page waits for it

  const firstUnwatched = () => demos.findIndex((d) => !d.watched);
  // Adaptive: the motion after which an estimate is still owed, or -1.
  const owedEstimate = () => (adaptive ? demos.findIndex((d, i) => i < n - 1 && d.watched && !estimated.has(i)) : -1);
  const isReady = (d) => !adaptive || d.state === "ready";

  function stateText(d, i, current) {
    if (playing && i === current) return "playing…";
    if (d.watched) return `watched ✓${d.plays > 1 ? ` (${d.plays}×)` : ""}`;
    if (adaptive && d.state === "planning") return "being chosen…";
    if (adaptive && d.state === "waiting") return "to be chosen from your estimate";
    return "not watched yet";
  }

  function renderList(current) {
    list.replaceChildren(...demos.map((d, i) => {
      const unlocked = (i === 0 || demos[i - 1].watched) && isReady(d);
      const btn = h("button", { type: "button", class: "toggle", disabled: playing || choosing !== null || !unlocked, "data-index": i }, d.watched ? "Replay" : "Play");
      btn.addEventListener("click", () => play(i));
      return h("li", { class: `motion${d.watched ? " watched" : ""}${i === current ? " current" : ""}` },
        h("div", {}, h("div", { class: "name" }, `Motion ${i + 1}`), h("div", { class: "state" }, stateText(d, i, current))), btn);
    }));
    const left = demos.filter((d) => !d.watched).length;
    go.disabled = playing || left > 0;
    const owed = owedEstimate();
    if (owed !== -1) hint.textContent = `Mark your estimate to see motion ${owed + 2}.`;
    else if (choosing !== null) hint.textContent = `Motion ${choosing + 1} is being chosen.`;
    else hint.textContent = left ? `Watch ${left} more motion${left > 1 ? "s" : ""} to continue.` : "You have watched every motion. You may replay any of them, or continue.";
  }

  // Over the stopped player (its last frame stays visible) or an empty frame.
  function overlay(text, buttonLabel, onClick, iframe, focus) {
    const btn = h("button", { class: "primary", type: "button", id: "play-next" }, buttonLabel);
    btn.addEventListener("click", onClick);
    const panel = h("div", { class: iframe ? "viewer-overlay bottom" : "viewer-overlay" }, h("p", {}, text), btn);
    frame.replaceChildren(...(iframe ? [iframe, panel] : [panel]));
    if (focus) btn.focus();
  }

  function idle(afterIndex, iframe = null, focus = false) {
    const owed = owedEstimate();
    if (owed !== -1) {
      const finished = afterIndex === null ? "" : `Motion ${afterIndex + 1} finished. `;
      const text = `${finished}Before motion ${owed + 2}, mark where you think ${robot} can reach.`;
      overlay(text, "Mark where it can reach", () => mark(owed), iframe, focus);
      if (afterIndex !== null) live.say(text);
      return;
    }
    const next = firstUnwatched();
    if (next !== -1 && !isReady(demos[next])) {
      waitFor(next, false);
      return;
    }
    let text;
    if (next === -1) text = afterIndex === null ? "You have watched every motion." : `Motion ${afterIndex + 1} finished. You have watched every motion.`;
    else text = afterIndex === null ? `Press play to watch motion ${next + 1} of ${n}.` : `Motion ${afterIndex + 1} finished.`;
    overlay(text, next === -1 ? "Continue" : `Play motion ${next + 1}`, () => (next === -1 ? go.click() : play(next)), iframe, focus);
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

  // -- the adaptive condition's estimate after motion i, and the wait for motion i + 1 --------

  const marks = new Map(); // one card per motion: going back to the motions keeps the marks
  const estimateDraft = (i) => ctx.draft(`estimate-${i}`);
  // The latest estimate before the one after motion i: sent, its draft stays until the page
  // is left, as the next one's start.
  const previousEstimate = (i) => {
    for (let j = i - 1; j >= 0; j -= 1) {
      const a = estimateDraft(j).read();
      if (a) return a;
    }
    return null;
  };

  function mark(i) {
    if (!marks.has(i)) {
      const back = h("button", { type: "button", class: "link-button", id: "back-to-motions" }, i === 0 ? "watch it again" : "watch them again");
      back.addEventListener("click", () => { ctx.show(card); idle(null, null, true); });
      const seen = i === 0 ? "motion 1" : `motions 1 to ${i + 1}`;
      marks.set(i, markingCard({
        title: `Where can ${robot} reach, as far as you can tell now?`,
        texts: [
          [`You have watched ${seen} of ${n} (`, back, "). Your answer is used to choose the next motion for you."],
          ...adaptive.estimate.paragraphs,
        ],
        content: adaptive.estimate,
        button: "Send my estimate",
        id: "send-estimate",
        draft: estimateDraft(i),
        start: previousEstimate(i),
        submit: (answer, err) => sendEstimate(i, answer, err),
      }));
    }
    ctx.show(marks.get(i));
  }

  async function sendEstimate(i, answer, err) {
    err.hide();
    let next;
    try {
      const body = { client_id: newSubmissionId(), data: answer };
      next = await post(`/api/participant/demonstrations/${i}/estimate`, body, { saving: true });
    } catch (e) {
      if (await ctx.onWrongPage(e)) return;
      // Given already (another tab, or sent before a reload): the server's page says what next.
      if (e instanceof ApiError && e.status === 409 && /already/.test(e.message)) {
        ctx.stale("This estimate was already sent from another tab or window of this study. The marks in this tab were not sent.");
        return;
      }
      if (e instanceof ApiError) { err.show(e.message); return; }
      throw e;
    }
    estimated.add(i);
    marks.delete(i);
    // This estimate stays as the next one's start (also when sent unchanged from its own
    // start); the ones before it are done.
    estimateDraft(i).save(answer);
    for (let j = 0; j < i; j += 1) estimateDraft(j).clear();
    ctx.show(card);
    await waitFor(i + 1, true, next.next === "ready");
  }

  // Say that motion `index` is being chosen, and read the page until it is ready; then play it
  // (`autoplay`, right after the estimate) or offer it.
  async function waitFor(index, autoplay, readyNow = false) {
    if (choosing !== null) return;
    choosing = index;
    demos[index].state = "planning";
    renderList(null);
    const detail = h("p", { class: "small", id: "choosing-detail" }, adaptive.waiting.join(" "));
    frame.replaceChildren(h("div", { class: "viewer-overlay", id: "choosing" },
      h("div", { class: "spinner", "aria-hidden": "true" }), h("p", { class: "choosing-title" }, "Choosing your next motion…"), detail));
    frame.focus({ preventScroll: true });
    live.say(`Choosing your next motion… ${adaptive.waiting.join(" ")}`);
    const t0 = performance.now();
    let wait = readyNow ? 0 : adaptive.poll_ms;
    try {
      for (;;) {
        await sleep(wait);
        wait = adaptive.poll_ms;
        if (!card.isConnected) { choosing = null; return; } // another page is shown now
        const fresh = await get("/api/participant/page");
        if (fresh.key !== page.key) { choosing = null; ctx.stale(); return; }
        const d = fresh.content.demonstrations[index];
        for (const k of fresh.content.adaptive.estimated) estimated.add(k);
        if (d.state === "ready") { Object.assign(demos[index], d); break; }
        if (d.state === "waiting") { choosing = null; demos[index].state = "waiting"; renderList(null); idle(null, null, true); return; }
        const s = Math.round((performance.now() - t0) / 1000);
        if (performance.now() - t0 > SLOW_WAIT_MS) detail.textContent = `This is taking longer than usual (${s} s). Please wait a little more: your next motion is on its way.`;
      }
    } catch (e) {
      // A 4xx (the session ended, say): the page cannot wait on; reloading shows where it is.
      choosing = null;
      if (await ctx.onWrongPage(e)) return;
      renderList(null);
      overlay(`Your next motion could not be loaded (${e.message}).`, "Try again", () => waitFor(index, autoplay), null, true);
      return;
    }
    choosing = null;
    if (autoplay) { play(index); return; }
    renderList(null);
    overlay(`Your next motion is ready. Press play to watch motion ${index + 1} of ${n}.`, `Play motion ${index + 1}`, () => play(index), null, true);
    live.say(`Motion ${index + 1} is ready.`);
  }

  go.addEventListener("click", busy(go, () => send(ctx, {}, error)));
  const card = h(
    "div",
    { class: "card" },
    h("h1", {}, `Watch ${robot}`),
    ...paragraphs(c.paragraphs),
    h("div", { class: "calibration" }, frame, h("div", { class: "calibration-side" }, h("h2", { style: "margin-top:0" }, "Motions"), list, error.el, actions(hint, go))),
    live.el,
  );
  renderList(null);
  idle(null);
  return card;
}
