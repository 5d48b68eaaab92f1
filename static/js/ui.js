// What the participant's pages share beyond the DOM helpers of lib/dom.js.
import { ApiError } from "./api.js";
import { h, paragraphs } from "./lib/dom.js";

// Submit a form page's answer: a 4xx message is shown inline, a page that moved on is followed.
// Resolves with the server's answer, or null when there is none to act on.
export async function send(ctx, data, error) {
  error.hide();
  try {
    return await ctx.submit(data);
  } catch (err) {
    if (await ctx.onWrongPage(err)) return null;
    if (err instanceof ApiError) { error.show(err.message); return null; }
    throw err;
  }
}

// A card that only says something: a title and paragraphs.
export function textCard(title, texts) {
  return h("div", { class: "card" }, h("h1", {}, title), ...paragraphs(texts));
}
