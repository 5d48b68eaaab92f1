// Which function draws which kind of page.
import { browserCheck } from "./browser_check.js";
import { consent } from "./consent.js";
import { demographics } from "./demographics.js";
import { instructions } from "./instructions.js";
import { calibration } from "./calibration.js";
import { estimation } from "./estimation.js";
import { collaboration } from "./collaboration.js";
import { ratings } from "./ratings.js";
import { trial } from "./trial.js";
import { debrief, complete, terminal } from "./end.js";

export const renderers = {
  browser_check: browserCheck,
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
  declined: terminal("Thank you"),
  refused_browser: terminal("This browser cannot take part"),
};
