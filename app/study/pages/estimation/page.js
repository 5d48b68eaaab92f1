// Where can the robot reach? Click query points, or paint the region on the grid.
import { markingCard } from "../lib/marking.js";
import { send } from "../ui.js";

export const wide = true;

export function render(page, ctx) {
  return markingCard({
    title: `Where can ${page.robot.name} reach?`,
    texts: page.content.paragraphs,
    content: page.content,
    draft: ctx.draft(),
    submit: (answer, error) => send(ctx, answer, error),
  });
}
