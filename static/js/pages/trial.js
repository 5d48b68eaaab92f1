// A pre-study trial: watch one designed motion to the end, then paint where the robot can reach.
//
// Watching is the calibration page's player with this trial's single motion; once it has been
// watched (just now, or before a reload), the page turns into the estimation page's drawing
// canvas, and the drawing is the trial's answer. Nothing is submitted between the two: the
// server logs the play, and refuses a drawing before the motion was watched to the end.
import { render as watchMotions } from "./calibration.js";
import { render as drawEstimate } from "./estimation.js";

export const wide = true;

export function render(page, ctx) {
  const c = page.content;
  const drawPage = {
    ...page,
    content: {
      paragraphs: [`Motion ${c.trial} of ${c.trials}.`, ...c.draw_paragraphs],
      mode: "drawing",
      grid: c.grid,
      arm: c.arm,
      view: c.view,
      view_up: c.view_up,
      query_points: [],
      brush_radius: c.brush_radius,
    },
  };
  if (c.demonstration.watched) return drawEstimate(drawPage, ctx);
  const watchPage = {
    ...page,
    content: {
      paragraphs: [`Motion ${c.trial} of ${c.trials}.`, ...c.paragraphs],
      viewer_url: c.viewer_url,
      demonstrations: [c.demonstration],
      min_watch_fraction: c.min_watch_fraction,
    },
  };
  const toDrawing = {
    ...ctx,
    submit: async () => {
      ctx.show(drawEstimate(drawPage, ctx));
      return { accepted: true, advanced: false, next_page: page.key };
    },
  };
  return watchMotions(watchPage, toDrawing);
}
