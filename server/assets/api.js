// The public HTTP API as the page uses it: every call goes through `api()`, which sends the
// bearer token when the server asked for one. The token is asked for once (one dialog however
// many calls are waiting), kept in this tab's sessionStorage, and never put in a URL.

const TOKEN_KEY = "uplift.token";

let asking = null;

/** The stored token, or null. */
export function token() {
  return sessionStorage.getItem(TOKEN_KEY);
}

/** Shows the token dialog once; resolves with the token typed. */
function askToken(message) {
  if (asking) return asking;
  const dialog = document.getElementById("token-dialog");
  const form = document.getElementById("token-form");
  const input = document.getElementById("token-input");
  const error = document.getElementById("token-error");
  error.hidden = !message;
  error.textContent = message || "";
  asking = new Promise((resolve) => {
    form.addEventListener("submit", (event) => {
      event.preventDefault();
      const value = input.value.trim();
      if (!value) return;
      sessionStorage.setItem(TOKEN_KEY, value);
      input.value = "";
      dialog.close();
      asking = null;
      resolve(value);
    }, { once: true });
  });
  dialog.showModal();
  input.focus();
  return asking;
}

/** An API error: the problem document's detail, with its status. */
export class ApiError extends Error {
  constructor(status, problem) {
    super(problem?.detail || problem?.title || `HTTP ${status}`);
    this.status = status;
    this.problem = problem;
  }
}

/** A request to the API; a 401 asks for the token and retries. Answers the Response. */
export async function request(path, options = {}) {
  for (let attempt = 0; ; attempt++) {
    const headers = new Headers(options.headers || {});
    const t = token();
    if (t) headers.set("Authorization", `Bearer ${t}`);
    const res = await fetch(path, { ...options, headers });
    if (res.status !== 401 || attempt >= 5) {
      if (!res.ok) {
        let problem = null;
        try { problem = await res.json(); } catch { /* not a problem document */ }
        throw new ApiError(res.status, problem);
      }
      return res;
    }
    await askToken(t ? "That token was refused; try again." : "");
  }
}

/** GET a JSON document. */
export async function getJson(path) {
  return (await request(path, { headers: { Accept: "application/json" } })).json();
}

/** A query string from an object, leaving out empty values. */
export function query(params) {
  const q = new URLSearchParams();
  for (const [k, v] of Object.entries(params)) {
    if (v !== undefined && v !== null && v !== "") q.set(k, String(v));
  }
  return q.toString();
}

/** Fetches a (token-protected) file as an object URL, for <img> and downloads. */
export async function objectUrl(path) {
  const res = await request(path);
  return URL.createObjectURL(await res.blob());
}
