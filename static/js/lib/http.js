// What the participant pages and the dashboard both need from a JSON request: the request's
// init, and a final (4xx) answer turned into an ApiError that carries the server's message.

export class ApiError extends Error {
  // currentPage: the page a participant is really on, when the server says it moved on (409).
  // end: how an entry the server refused ends the visit (already taken, closed), with the
  // platform's code or way back.
  constructor(status, message, currentPage = null, end = null) {
    super(message || `request failed (${status})`);
    this.status = status;
    this.currentPage = currentPage;
    this.end = end;
  }
}

export function jsonInit(method, body, headers = {}) {
  const init = { method, headers: { Accept: "application/json", ...headers } };
  if (body !== undefined) {
    init.headers["Content-Type"] = "application/json";
    init.body = JSON.stringify(body);
  }
  return init;
}

// The ApiError for a response that is not ok. The server's `detail` is a sentence, or (for a
// request the validation refused, 422) a list with the same problems as one `message`.
export async function apiError(response) {
  let detail = "";
  let current = null;
  let end = null;
  try {
    const data = await response.json();
    detail = typeof data.detail === "string" ? data.detail : data.message || JSON.stringify(data.detail);
    current = data.current_page || null;
    end = data.end || null;
  } catch (err) {
    detail = `the server answered ${response.status}${response.statusText ? ` ${response.statusText}` : ""}`;
  }
  return new ApiError(response.status, detail, current, end);
}
