// The end for someone who did not consent: only the decline is stored.
import { textPage } from "../ui.js";

export const render = (page) => textPage("Thank you", page);
