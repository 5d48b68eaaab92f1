// What every form page does when it submits: show 4xx messages inline, follow a moved page.
import { ApiError } from "../api.js";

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
