// A pre-study trial: watch one designed motion to the end, then paint where the robot can reach.
//
// Watching is the calibration page's player with this trial's single motion; once it has been
// watched (just now, or before a reload), the page turns into the marking widget's drawing
// canvas, and the drawing is the trial's answer. Nothing is submitted between the two: the
// server logs the play, and refuses a drawing before the motion was watched to the end.
import { render as watchMotions } from "./calibration.js";
import { markingCard } from "../lib/marking.js";
import { send } from "../ui.js";

export const wide = true;

export function render(page, ctx) {
  const c = page.content;
  const drawing = () => markingCard({
    title: `Where can ${page.robot.name} reach?`,
    texts: [`Motion ${c.trial} of ${c.trials}.`, ...c.draw_paragraphs],
    content: { ...c, mode: "drawing", query_points: [] },
    draft: ctx.draft(),
    submit: (answer, error) => send(ctx, answer, error),
  });
  if (c.demonstration.watched) return drawing();
  const watchPage = {
    ...page,
    content: {
      paragraphs: [`Motion ${c.trial} of ${c.trials}.`, ...c.paragraphs],
      viewer_url: c.viewer_url,
      demonstrations: [c.demonstration],
      min_watch_fraction: c.min_watch_fraction,
      adaptive: null,
    },
  };
  const toDrawing = {
    ...ctx,
    submit: async () => {
      ctx.show(drawing());
      return { accepted: true, advanced: false, next_page: page.key };
    },
  };
  return watchMotions(watchPage, toDrawing);
}
