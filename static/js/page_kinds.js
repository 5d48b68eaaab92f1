// Every page kind the browser can show: the one place main.js looks a page's kind up.
//
// The server sends the current page as `{ key, kind, step, steps, robot, content }`; `kind` is
// one of the server's page kinds, each a folder app/study/pages/<kind>/ whose `page.js` the
// server serves as /static/js/pages/<kind>.js. The server also makes
// /static/js/pages/registry.js from its page registry: it imports every kind's module up
// front (a participant who goes offline mid-study still has every page) and exports them as
// PAGE_KINDS, by kind. A page module exports:
//
//   render(page, ctx) -> Node   the page's content. `ctx` is
//       { info,            the study (GET /api/study): title, estimated_minutes, ...
//         submit(data),    submit this page's answer; resolves with the server's answer and
//                          shows the next page when it advanced (throws ApiError on a 4xx)
//         reload(),        show the page the server says the participant is on
//         show(...nodes),  replace what is shown (a page that turns into another one)
//         startAgain(),    forget this browser's session and open the link again (a browser
//                          the check refused may start again from the beginning)
//         draft(part),     the page's draft (or its part's, a name): { read(), save(value),
//                          clear() } in localStorage (lib/drafts.js); a page that collects input
//                          saves it as the participant works and starts from it when shown
//                          again. main.js deletes it once the server has the page's answer
//         stale(text),     say that this tab's page was answered in another tab; the page is
//                          then out of use until the participant goes on to the current page
//         onWrongPage(err) true when err says the participant is on another page; this tab
//                          then says so (stale) and offers that page }
//   wide                    optional, true: the page needs the wide layout (a canvas or a viewer)
//
// Adding a page kind on the browser side is its folder's `page.js` exporting `render` (it is
// served beside the other page modules, so it imports ../ui.js, ../lib/dom.js, ...: forms
// submit with `send` from ../ui.js, elements are built with `h` from ../lib/dom.js, never with
// innerHTML). Nothing else changes: the registry is made from the server's, and main.js only
// ever asks `pageKind(kind)`. The server side is described in app/study/pages/__init__.py.
import { PAGE_KINDS } from "./pages/registry.js";

// The module for a page kind: { render, wide }. A kind this page does not know (a server newer
// than the cached script) is an error the participant is asked to reload for.
export function pageKind(kind) {
  const module = Object.hasOwn(PAGE_KINDS, kind) ? PAGE_KINDS[kind] : null;
  if (!module) throw new Error(`this page cannot show a "${kind}" page yet; please reload`);
  return { render: module.render, wide: module.wide === true };
}
