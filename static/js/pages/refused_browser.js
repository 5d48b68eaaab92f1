// The end for a browser the study cannot run in (no WebGL, or a phone where phones are not allowed).
import { textCard } from "../ui.js";

export const render = (page) => textCard("This browser cannot take part", page.content.paragraphs);
