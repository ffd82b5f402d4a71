// The dashboard's client of the REST API: the bearer token (sessionStorage only), JSON requests, the
// study's Server-Sent Events read over fetch (EventSource cannot send a token), downloads as blobs.

const TOKEN_KEY = "vtvl-token";

export class ApiError extends Error {
  constructor(status, detail, path) {
    super(`${status}: ${typeof detail === "string" ? detail : JSON.stringify(detail)} (${path})`);
    this.status = status;
    this.detail = detail;
  }
}

export function token() { return sessionStorage.getItem(TOKEN_KEY); }
export function setToken(t) { if (t) sessionStorage.setItem(TOKEN_KEY, t); else sessionStorage.removeItem(TOKEN_KEY); }

function headers(extra = {}) {
  const t = token();
  return t ? { ...extra, Authorization: `Bearer ${t}` } : extra;
}

async function fail(r, path) {
  let detail = r.statusText;
  try { detail = (await r.json()).detail ?? detail; } catch (e) { /* not JSON */ }
  throw new ApiError(r.status, detail, path);
}

const early = new Map();  // "GET <path> <etag>" -> the promise of a request started by prefetch()

/** Start the GET that `api(path, {etag})` will make, now: the page calls it for a study's reads at its
 *  first script, so they run while it asks who the token is instead of after (one request either way).
 *  An early request that fails is made again by the api() call that wants it (which reports the error). */
export function prefetch(path, { etag = null } = {}) {
  const k = `GET ${path} ${etag}`;
  if (early.has(k)) return;
  const p = api(path, { etag, early: false });
  p.catch(() => {});
  early.set(k, p);
}

/** GET or POST `path`, JSON back; throws ApiError with the status and the service's detail. */
export async function api(path, { method = "GET", etag = null, early: takeEarly = true } = {}) {
  const k = `${method} ${path} ${etag}`;
  if (takeEarly && early.has(k)) {
    const p = early.get(k);
    early.delete(k);
    try { return await p; } catch (e) { /* made again below */ }
  }
  const h = headers({ Accept: "application/json" });
  if (etag) h["If-None-Match"] = etag;
  const r = await fetch(path, { method, headers: h });
  if (r.status === 304) return { notModified: true, etag };
  if (!r.ok) await fail(r, path);
  const body = await r.json();
  return etag !== null ? { body, etag: r.headers.get("ETag"), status: r.status } : body;
}

export async function apiStatus(path, method = "GET") {
  const r = await fetch(path, { method, headers: headers({ Accept: "application/json" }) });
  let body = null;
  try { body = await r.json(); } catch (e) { /* empty */ }
  return { status: r.status, body };
}

/** Fetch `path` with the token and save it under `filename` (the bytes as the route sent them). */
export async function download(path, filename) {
  const r = await fetch(path, { headers: headers() });
  if (!r.ok) await fail(r, path);
  const blob = await r.blob();
  const url = URL.createObjectURL(blob);
  const a = document.createElement("a");
  a.href = url;
  a.download = filename;
  document.body.appendChild(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(url), 10000);
  return blob.size;
}

const TERMINAL = new Set(["study_done", "study_cancelled"]);

/** One SSE block ("id: ..\nevent: ..\ndata: ..") as {id, event, data}; null for a comment or retry. */
function parseBlock(block) {
  const ev = { id: null, event: "message", data: "" };
  for (const line of block.split("\n")) {
    if (line.startsWith(":")) continue;
    const i = line.indexOf(":");
    const field = i < 0 ? line : line.slice(0, i);
    const v = i < 0 ? "" : line.slice(i + 1).replace(/^ /, "");
    if (field === "id") ev.id = Number(v);
    else if (field === "event") ev.event = v;
    else if (field === "data") ev.data += (ev.data ? "\n" : "") + v;
  }
  if (ev.id === null || !ev.data) return null;
  ev.data = JSON.parse(ev.data);
  return ev;
}

/** The study's stored events after `after` (the same route, follow=false: what is stored, then the end). */
export async function storedEvents(studyId, after) {
  const path = `/v1/studies/${studyId}/events?after=${after}&follow=false`;
  const r = await fetch(path, { headers: headers({ Accept: "text/event-stream" }) });
  if (!r.ok) await fail(r, path);
  return (await r.text()).split("\n\n").map(parseBlock).filter((e) => e !== null);
}

/** Follow a study's event stream: onEvent({id, event, data}) for each event, resuming after the last id
 *  when the stream breaks, until the study's terminal event or `signal` aborts. */
export async function followEvents(studyId, onEvent, signal) {
  let last = 0;
  while (!signal.aborted) {
    let ended = false;
    try {
      const r = await fetch(`/v1/studies/${studyId}/events?after=${last}`,
        { headers: headers({ Accept: "text/event-stream" }), signal });
      if (!r.ok) await fail(r, "events");
      const reader = r.body.getReader();
      const decoder = new TextDecoder();
      let buf = "";
      for (;;) {
        const { value, done } = await reader.read();
        if (done) break;
        buf += decoder.decode(value, { stream: true });
        let cut;
        while ((cut = buf.indexOf("\n\n")) >= 0) {
          const ev = parseBlock(buf.slice(0, cut));
          buf = buf.slice(cut + 2);
          if (ev === null) continue;
          last = ev.id;
          onEvent(ev);
          if (TERMINAL.has(ev.event)) ended = true;
        }
        if (ended) break;
      }
    } catch (e) {
      if (signal.aborted) return;
      if (e instanceof ApiError && e.status < 500) throw e;
    }
    if (ended) return;
    await new Promise((res) => setTimeout(res, 1000));
  }
}
