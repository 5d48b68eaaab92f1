// The login form: the password goes to the API; the session comes back as an HttpOnly cookie.
// Not common.js: that one sends a logged-out page here, and this page is where it lands.
import { apiError, jsonInit } from "../../js/lib/http.js";

const form = document.getElementById("login");
const error = document.getElementById("error");
const submit = document.getElementById("submit");

function nextPage() {
  const next = new URLSearchParams(location.search).get("next") || "/admin";
  // Only dashboard pages of this site: never an address someone else put in the link.
  return /^\/admin(\/|\?|$)/.test(next) && !next.startsWith("//") ? next : "/admin";
}

form.addEventListener("submit", async (event) => {
  event.preventDefault();
  error.hidden = true;
  submit.disabled = true;
  try {
    const password = document.getElementById("password").value;
    const r = await fetch("/api/admin/session", { ...jsonInit("POST", { password }), credentials: "same-origin" });
    if (r.ok) {
      location.assign(nextPage());
      return;
    }
    error.textContent = r.status === 401 ? "Wrong password." : (await apiError(r)).message;
    error.hidden = false;
  } catch (err) {
    error.textContent = "The server cannot be reached. Is it running?";
    error.hidden = false;
  } finally {
    submit.disabled = false;
  }
});
