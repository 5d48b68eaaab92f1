// The end for a browser the study cannot run in (no WebGL, or a phone where phones are not allowed).
import { textPage } from "../ui.js";

export const render = (page) => textPage("This browser cannot take part", page);
