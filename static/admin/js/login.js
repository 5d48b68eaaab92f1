// The login form: the password goes to the API; the session comes back as an HttpOnly cookie.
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
    const r = await fetch("/api/admin/session", {
      method: "POST",
      credentials: "same-origin",
      headers: { "Content-Type": "application/json", Accept: "application/json" },
      body: JSON.stringify({ password: document.getElementById("password").value }),
    });
    if (r.ok) {
      location.assign(nextPage());
      return;
    }
    let detail = `${r.status}`;
    try { detail = (await r.json()).detail || detail; } catch (err) { /* keep the status */ }
    error.textContent = r.status === 401 ? "Wrong password." : detail;
    error.hidden = false;
  } catch (err) {
    error.textContent = "The server cannot be reached. Is it running?";
    error.hidden = false;
  } finally {
    submit.disabled = false;
  }
});
