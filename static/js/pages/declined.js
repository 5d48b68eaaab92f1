// The end for someone who did not consent: only the decline is stored.
import { textCard } from "../ui.js";

export const render = (page) => textCard("Thank you", page.content.paragraphs);
