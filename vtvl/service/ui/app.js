// The dashboard's entry: who the token is (asks for one when the service has tokens, keeps it in
// sessionStorage only), the hash routes #/ (studies list) and #/studies/<id> (one study, live), and the
// page's message line. window.vtvlUi exposes the counters and actions the browser tests read.

import { ApiError, api, prefetch, setToken, token } from "./api.js";
import { loadPlotly } from "./charts.js";
import { el } from "./dom.js";
import { showStudies } from "./studies.js";
import { cancel, counters, showStudy } from "./study.js";

loadPlotly();  // compiles while the first requests run
// A page opened on a study starts the study's reads beside the check of who the token is (showStudy
// takes them), once it knows they are allowed: with a stored token at once, in local mode once the
// health route says so; never without either (no 401 to log).
const opened = location.hash.match(/^#\/studies\/(\d+)$/);
let prefetched = false;
function prefetchOpenedStudy() {
  if (!opened || prefetched) return;
  prefetched = true;
  const base = `/v1/studies/${opened[1]}`;
  for (const p of [base, `${base}/tasks`, `${base}/pareto.json?all=true`]) prefetch(p);
  prefetch(`${base}/designs`, { etag: "" });
}
if (token()) prefetchOpenedStudy();
const view = document.getElementById("view");
const message = document.getElementById("message");
let me = null;
let live = null; // the AbortController of the open study's event stream

window.vtvlUi = {
  counters, downloads: [], cancel,
  say(text) { message.textContent = text; message.hidden = !text; },
};

async function whoAmI() {
  if (!token()) {  // without a token only local mode answers /v1/me: ask the open health route first
    const h = await api("/v1/health");
    if (h.local_mode !== true) return false;
    prefetchOpenedStudy();
  }
  try {
    me = await api("/v1/me");
  } catch (e) {
    if (e instanceof ApiError && e.status === 401) { me = null; return false; }
    throw e;
  }
  document.getElementById("who").textContent = me.local_mode ? "local mode" : `${me.name} (${me.scope})`;
  document.getElementById("forget-token").hidden = me.local_mode;
  return true;
}

function askToken(why) {
  const form = document.getElementById("token-form");
  form.hidden = false;
  view.replaceChildren(el("p", { class: "note", id: "token-needed" }, why));
  document.getElementById("token-input").focus();
}

async function route() {
  if (live) { live.abort(); live = null; }
  window.vtvlUi.say("");
  if (!me && !(await whoAmI())) { askToken(token() ? "That token is not known here." : "This service needs an API token."); return; }
  document.getElementById("token-form").hidden = true;
  const [path, query] = (location.hash.slice(1) || "/").split("?");
  const params = new URLSearchParams(query || "");
  const m = path.match(/^\/studies\/(\d+)$/);
  try {
    if (m) {
      live = new AbortController();
      await showStudy(view, Number(m[1]), me, live.signal);
    } else {
      await showStudies(view, params);
    }
  } catch (e) {
    if (e instanceof ApiError && e.status === 401) { me = null; setToken(null); askToken("The token was refused."); return; }
    view.replaceChildren(el("p", { class: "note", id: "view-error" }, String(e)));
  }
}

document.getElementById("token-form").addEventListener("submit", (ev) => {
  ev.preventDefault();
  setToken(document.getElementById("token-input").value.trim());
  document.getElementById("token-input").value = "";
  me = null;
  route();
});
document.getElementById("forget-token").addEventListener("click", () => { setToken(null); me = null; route(); });
window.addEventListener("hashchange", route);
// leaving the page ends its event stream: a stream left open would hold one of the browser's six
// connections to the service until the service noticed, and six reloads would stall the seventh
window.addEventListener("pagehide", () => { if (live) { live.abort(); live = null; } });
route();
