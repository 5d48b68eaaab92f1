// Drafts: what the participant has marked, chosen or typed on a page and not sent yet, kept in
// localStorage so that a reload, a crashed browser or the same page opened in another tab
// starts from it instead of from nothing. A page's answer, once sent, is kept by api.js until
// the server has it; the draft is what comes before that.
//
// One draft per page (and per part of a page: each adaptive estimate of a calibration page),
// stored under the participant's token and the page's key, so a draft never fills another
// page, nor the same page of another session in this browser (a browser the check refused
// starts again with a new token). main.js deletes a page's draft once the server has accepted
// the page's answer, and every draft of a page the participant has left. Storage that is full
// or switched off loses only the draft: the page works as before.

let prefix = null; // `<storage key>:draft:<token's first characters>:`
let family = null; // `<storage key>:draft:`, every token's

function keys() {
  try {
    return Object.keys(localStorage);
  } catch (err) {
    return [];
  }
}

function remove(key) {
  try {
    localStorage.removeItem(key);
  } catch (err) {
    // Storage switched off: there is nothing to remove.
  }
}

// The participant whose drafts these are: `storageKey` is the study's and platform id's (as
// for the token), `token` the session's. Drafts of an earlier session here can never be shown
// again, so they go.
export function setDraftOwner(storageKey, token) {
  family = `${storageKey}:draft:`;
  // Twelve characters of the token (72 random bits) tell sessions apart.
  prefix = `${family}${token.slice(0, 12)}:`;
  for (const key of keys()) if (key.startsWith(family) && !key.startsWith(prefix)) remove(key);
}

// The draft of page `pageKey`, or of its part `part`: { read(), save(value), clear() }.
// `read` gives the saved value (any JSON) or null.
export function draftFor(pageKey, part = null) {
  const key = prefix && `${prefix}${pageKey}${part === null ? "" : `/${part}`}`;
  return {
    read() {
      if (!key) return null;
      try {
        const text = localStorage.getItem(key);
        return text === null ? null : JSON.parse(text);
      } catch (err) {
        return null;
      }
    },
    save(value) {
      if (!key) return;
      try {
        localStorage.setItem(key, JSON.stringify(value));
      } catch (err) {
        // Full or switched off: the participant's work is still on the page.
      }
    },
    clear() {
      if (key) remove(key);
    },
  };
}

// Delete this participant's drafts of every page but `pageKey` (and its parts): the pages
// the participant has left, whose drafts no page will show again.
export function dropDraftsBut(pageKey) {
  if (!prefix) return;
  const own = `${prefix}${pageKey}`;
  for (const key of keys()) {
    if (key.startsWith(prefix) && key !== own && !key.startsWith(`${own}/`)) remove(key);
  }
}
