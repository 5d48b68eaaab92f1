// Every page kind the browser can show: the one place main.js looks a page's kind up.
//
// The server sends the current page as `{ key, kind, step, steps, robot, content }`; `kind` is
// the server's page kind (a key of PAGES in app/study/pages/registry.py, or the key of a
// terminal page: declined, refused_browser, timed_out), and this registry maps it to the JS module of the
// same name, `static/js/pages/<kind>.js`. A page module exports:
//
//   render(page, ctx) -> Node   the page's content. `ctx` is
//       { info,            the study (GET /api/study): title, estimated_minutes, ...
//         submit(data),    submit this page's answer; resolves with the server's answer and
//                          shows the next page when it advanced (throws ApiError on a 4xx)
//         reload(),        show the page the server says the participant is on
//         show(...nodes),  replace what is shown (a page that turns into another one)
//         startAgain(),    forget this browser's session and open the link again (a browser
//                          the check refused may start again from the beginning)
//         onWrongPage(err) true when err says the participant is on another page; that page
//                          is then shown }
//   wide                    optional, true: the page needs the wide layout (a canvas or a viewer)
//
// Adding a page kind on the browser side: write `static/js/pages/<kind>.js` exporting `render`
// (forms submit with `send` from ../ui.js, build elements with `h` from ../lib/dom.js, and
// never use innerHTML), then import it below and add it to PAGE_KINDS under the server's kind
// name. Nothing else changes: main.js only ever asks `pageKind(kind)`. The server side of a
// new kind is described in app/study/pages/__init__.py; tests/static/test_page_registry.py
// checks that both sides name the same kinds.
import * as browser_check from "./browser_check.js";
import * as consent from "./consent.js";
import * as demographics from "./demographics.js";
import * as instructions from "./instructions.js";
import * as calibration from "./calibration.js";
import * as estimation from "./estimation.js";
import * as collaboration from "./collaboration.js";
import * as ratings from "./ratings.js";
import * as trial from "./trial.js";
import * as debrief from "./debrief.js";
import * as complete from "./complete.js";
import * as declined from "./declined.js";
import * as refused_browser from "./refused_browser.js";
import * as timed_out from "./timed_out.js";

const PAGE_KINDS = {
  browser_check,
  consent,
  demographics,
  instructions,
  calibration,
  estimation,
  collaboration,
  ratings,
  trial,
  debrief,
  complete,
  declined,
  refused_browser,
  timed_out,
};

// The module for a page kind: { render, wide }. A kind this page does not know (a server newer
// than the cached script) is an error the participant is asked to reload for.
export function pageKind(kind) {
  const module = Object.hasOwn(PAGE_KINDS, kind) ? PAGE_KINDS[kind] : null;
  if (!module) throw new Error(`this page cannot show a "${kind}" page yet; please reload`);
  return { render: module.render, wide: module.wide === true };
}
