// The browser session (opened by the one-time login link `laseralign serve` prints) and the
// screen wake lock while a job runs. No token is ever typed, stored or shown in this page: the
// session cookie is HttpOnly; writes echo the laseralign_csrf cookie in X-CSRF-Token (api.js).
import { api } from "./api.js";

const $ = (s) => document.querySelector(s);

// who this browser is: {role, via, beyond_loopback}; role null = anonymous (reads on loopback only)
export async function loadSession() {
  try {
    return await api("GET", "/api/v1/auth/session");
  } catch (e) {
    if (e.status === 401) return { role: null, via: null, beyond_loopback: true };
    throw e;
  }
}

export function describeSession(s) {
  if (s.role) return `Signed in as ${s.role} (${s.via === "session" ? "this browser's session" : s.via}).`;
  return "Not signed in: open the login link that `laseralign serve` printed on the service machine "
    + "(https://HOST:PORT/?login=…, one use). Until then this console can only read"
    + (s.beyond_loopback ? " nothing: the service is on the network." : ".");
}

export function initSessionUi(session, toast) {
  const info = describeSession(session);
  $("#session-info").textContent = info;
  $("#setup-session").textContent = info;
  $("#logout").hidden = session.via !== "session";
  $("#logout").onclick = async () => {
    await api("POST", "/api/v1/auth/logout");
    toast("Signed out: a new login link is needed to sign in again");
    setTimeout(() => location.reload(), 800);
  };
}

// ---- keep the tablet's screen on while a job runs (Screen Wake Lock API) ---------------------
const AWAKE_STATES = ["queued", "running", "waiting_for_operator"];

export const wake = {
  lock: null,
  wanted: false,
  supported: typeof navigator !== "undefined" && "wakeLock" in navigator,
  async update(job) {
    this.wanted = !!job && AWAKE_STATES.includes(job.state);
    const note = $("#wake-note");
    if (this.wanted && !this.supported) {
      note.hidden = false;
      note.textContent = "This browser cannot keep the screen on (no Screen Wake Lock; it needs HTTPS): "
        + "set the tablet's screen timeout to Never while measuring.";
      return;
    }
    note.hidden = true;
    if (this.wanted && !this.lock) {
      try {
        this.lock = await navigator.wakeLock.request("screen");
        this.lock.addEventListener("release", () => { this.lock = null; });
        document.body.dataset.awake = "on";
      } catch (e) {
        note.hidden = false;
        note.textContent = `The screen may turn off: the browser refused the wake lock (${e.message}).`;
      }
    } else if (!this.wanted && this.lock) {
      await this.lock.release();
      this.lock = null;
    }
    if (!this.lock) document.body.dataset.awake = "off";
  },
};

// the lock is dropped when the page is hidden; take it again when the tablet shows it
document.addEventListener("visibilitychange", () => {
  if (document.visibilityState === "visible" && wake.wanted && !wake.lock) wake.update({ state: "running" });
});
