// One study, live (#/studies/<id>): its state and progress, the task table, the Pareto pairs and the
// design map, updated from the study's Server-Sent Events (no polling: an event that changes a table
// updates it, one that means new evaluations reloads the design map, at most once a second, ETag-checked);
// a design under the pointer or selected shows its variables and per-seed metrics, its held-out comparison
// (where the study has one), its flight (a job a worker flies) and its vehicle/controller files.
// The stream ends with the study's terminal event; after a cancel the tasks under way end a moment later,
// so the page then reads the events stored after it (the same route, follow=false) once a second until
// no task runs, for a minute at most.

import { api, apiStatus, download, followEvents, storedEvents } from "./api.js";
import { designMapChart, flightChart, fmt, paretoChart, pairs } from "./charts.js";
import { duration, el } from "./dom.js";

const TERMINAL = new Set(["complete", "failed", "cancelled"]);
const DESIGN_RELOAD_MS = 1000;

export const counters = { events: 0, taskUpdates: 0, paretoUpdates: 0, designMapUpdates: 0, designMapRequests: 0 };

export async function showStudy(view, id, me, signal) {
  const s = { id, me, study: null, tasks: new Map(), pareto: null, designs: null, etag: null, axes: null,
              selected: null, reloadAt: 0, reloadTimer: null, reloading: false, signal };
  const [study, tasks] = await Promise.all([api(`/v1/studies/${id}`), api(`/v1/studies/${id}/tasks`)]);
  s.study = study;
  for (const t of tasks.items) s.tasks.set(t.task_id, t);
  view.replaceChildren(
    el("h1", {}, [`Study ${id}: `, el("span", { id: "study-name" }, study.name)]),
    el("div", { id: "summary" }),
    el("div", { id: "actions" }),
    el("h2", {}, "Tasks"), el("table", { id: "task-table" }, [el("thead"), el("tbody")]),
    el("h2", {}, "Pareto front (task optima)"), el("div", { id: "pareto-charts", class: "charts" }),
    el("h2", {}, "Every evaluated design"),
    el("div", { id: "map-controls" }),
    el("div", { class: "map-row" }, [el("div", { id: "design-map", class: "chart" }),
                                     el("aside", { id: "hover-panel", class: "panel" }, "Point at a design.")]),
    el("section", { id: "design-panel", class: "panel", hidden: true }),
  );
  renderSummary(s);
  renderActions(s);
  renderTasks(s);
  await Promise.all([loadPareto(s), loadDesigns(s)]);
  if (!TERMINAL.has(study.state)) {
    followEvents(id, (ev) => onEvent(s, ev), signal).catch((e) => window.vtvlUi.say(String(e)));
  }
  return s;
}

// ---------------------------------------------------------------------------------------------- summary

function renderSummary(s) {
  const st = s.study, p = st.progress;
  const frac = Math.min(1, p.fraction ?? 0);
  const items = [["state", el("span", { id: "study-state", class: `state-${st.state}` }, st.state)],
    ["owner", st.owner ?? "-"], ["objectives", st.objectives.join(", ")],
    ["progress", el("span", {}, [el("div", { class: "bar" }, [el("div", { style: `width:${(100 * frac).toFixed(1)}%` })]),
      ` ${(100 * frac).toFixed(0)} %: ${p.tasks_ended}/${p.tasks_total} tasks, ${p.evaluations_stored} evaluations`])]];
  if (p.seconds_left !== null && p.seconds_left !== undefined) items.push(["time left", el("span", { id: "time-left" }, duration(p.seconds_left))]);
  items.push(["Pareto points", `${st.pareto.points}, hypervolume ${fmt(st.pareto.hypervolume)}`]);
  document.getElementById("summary").replaceChildren(el("table", { class: "kv" }, [el("tbody", {},
    items.map(([k, v]) => el("tr", {}, [el("th", {}, k), el("td", { class: "k" }, v)])))]));
}

async function refreshStudy(s) {
  s.study = await api(`/v1/studies/${s.id}`);
  renderSummary(s);
  renderActions(s);
}

function renderActions(s) {
  const box = document.getElementById("actions");
  const b = [];
  const base = `/v1/studies/${s.id}`;
  if (s.me.can_submit && !TERMINAL.has(s.study.state)) {
    const c = el("button", { id: "cancel", class: "danger" }, "cancel study");
    c.addEventListener("click", async () => {
      c.disabled = true;
      const r = await cancel(s.id);
      if (r.status === 200) { await refreshStudy(s); } else c.disabled = false;
    });
    b.push(c);
  }
  for (const [id, label, path, file] of [["download-csv", "CSV", `${base}/pareto.csv`, `study-${s.id}-pareto.csv`],
    ["download-parquet", "Parquet", `${base}/pareto.parquet`, `study-${s.id}-pareto.parquet`],
    ["download-json", "JSON", `${base}/pareto.json`, `study-${s.id}-pareto.json`],
    ["download-report", "HTML report", `${base}/report`, `study-${s.id}-report.html`]]) {
    const d = el("button", { id, class: "download" }, `download ${label}`);
    d.addEventListener("click", async () => {
      d.disabled = true;
      try { await download(path, file); window.vtvlUi.downloads.push(file); } catch (e) { window.vtvlUi.say(String(e)); }
      d.disabled = false;
    });
    b.push(d);
  }
  box.replaceChildren(...b);
}

/** POST cancel; the status and the service's detail said on the page (a read-only token gets 403). */
export async function cancel(id) {
  const r = await apiStatus(`/v1/studies/${id}/cancel`, "POST");
  if (r.status !== 200) window.vtvlUi.say(`cancel: ${r.status} ${r.body && r.body.detail ? r.body.detail : ""}`);
  return r;
}

// ---------------------------------------------------------------------------------------------- tasks

function convergenceText(c) {
  if (c === null || c === undefined) return "-";
  if (typeof c === "string") return c;
  if (c.converged === null || c.converged === undefined) return "unknown";
  return c.converged ? "converged" : `not converged${c.reason ? ": " + c.reason : ""}`;
}

function renderTasks(s) {
  const table = document.getElementById("task-table");
  const withConv = [...s.tasks.values()].some((t) => t.convergence !== null && t.convergence !== undefined);
  const cols = ["task", "key", "state", "attempts", "requests", "evaluations", "objective", "result",
                ...(withConv ? ["convergence"] : []), "error"];
  const head = table.tHead;
  if (head.dataset.cols !== cols.join()) {
    head.replaceChildren(el("tr", {}, cols.map((c) => el("th", {}, c))));
    head.dataset.cols = cols.join();
  }
  const body = table.tBodies[0];
  const rows = [...s.tasks.values()].sort((a, b) => a.task_id - b.task_id).map((t) =>
    el("tr", { "data-task-id": t.task_id, class: `state-${t.state}` }, [
      el("td", {}, String(t.task_id)), el("td", { class: "k" }, t.task_key), el("td", { class: "state" }, t.state),
      el("td", {}, String(t.attempts)), el("td", { class: "requests" }, fmt(t.requests)), el("td", {}, fmt(t.evaluations)),
      el("td", {}, fmt(t.objective)), el("td", { class: "k" }, t.result ?? "-"),
      ...(withConv ? [el("td", { class: "k convergence" }, convergenceText(t.convergence))] : []),
      el("td", { class: "k" }, t.error ?? ""),
    ]));
  body.replaceChildren(...rows);
  counters.taskUpdates++;
}

function onEvent(s, ev) {
  counters.events++;
  const d = ev.data;
  const t = d.task_id !== null && d.task_id !== undefined ? s.tasks.get(d.task_id) : null;
  let tasksChanged = true;
  switch (ev.event) {
    case "task_start": if (t) Object.assign(t, { state: "running", attempts: d.attempt ?? t.attempts, lease_owner: d.owner }); break;
    case "iteration": if (t) Object.assign(t, { requests: d.iteration, evaluations: d.evaluations_done, objective: d.best_objective }); break;
    case "progress": if (t) Object.assign(t, { evaluations: d.evaluations_done }); break;
    case "task_done":
      if (t) {
        Object.assign(t, { state: "complete", requests: d.requests, evaluations: d.evaluations, objective: d.objective, feasible: d.feasible });
        if (d.converged !== undefined && d.converged !== null) t.convergence = { converged: d.converged, reason: d.convergence_reason };
      }
      // the event has no result code: the ended task's row as the store has it
      api(`/v1/studies/${s.id}/tasks`).then((r) => {
        for (const x of r.items) if (x.state !== "running" && x.state !== "pending") s.tasks.set(x.task_id, x);
        renderTasks(s);
      });
      loadPareto(s);
      refreshStudy(s);
      break;
    case "task_retry": case "task_released": if (t) Object.assign(t, { state: "pending", error: d.error ?? d.reason ?? t.error }); break;
    case "task_failed": case "task_cancelled": if (t) Object.assign(t, { state: "failed", error: d.error }); break;
    case "study_done": case "study_cancelled":
      if (s.tail) break;  // the events read after a cancel
      api(`/v1/studies/${s.id}/tasks`).then((r) => {
        for (const x of r.items) s.tasks.set(x.task_id, x);
        renderTasks(s);
        if (ev.event === "study_cancelled") tailAfterCancel(s, ev.id);
      });
      refreshStudy(s);
      break;
    default: tasksChanged = false;
  }
  if (tasksChanged && t) renderTasks(s);
  if (["iteration", "progress", "task_done", "study_done", "study_cancelled"].includes(ev.event)) scheduleDesigns(s);
}

async function tailAfterCancel(s, after) {
  const running = () => [...s.tasks.values()].some((t) => t.state === "running");
  s.tail = true;
  for (let i = 0; i < 60 && running() && !s.signal.aborted; i++) {
    await new Promise((res) => setTimeout(res, 1000));
    for (const ev of await storedEvents(s.id, after)) { onEvent(s, ev); after = ev.id; }
  }
  await refreshStudy(s);
}

// ---------------------------------------------------------------------------------------------- charts

async function loadPareto(s) {
  s.pareto = await api(`/v1/studies/${s.id}/pareto.json?all=true`);
  const box = document.getElementById("pareto-charts");
  const ps = pairs(s.pareto.objectives);
  if (box.children.length !== ps.length) box.replaceChildren(...ps.map((_, k) => el("div", { class: "chart small", id: `pareto-${k}` })));
  await Promise.all(ps.map(([i, j], k) => paretoChart(box.children[k], s.pareto, i, j)));
  box.dataset.points = String(s.pareto.points.length);
  counters.paretoUpdates++;
}

function scheduleDesigns(s) {
  if (s.reloadTimer !== null) return;
  const wait = Math.max(0, s.reloadAt + DESIGN_RELOAD_MS - Date.now());
  s.reloadTimer = setTimeout(async () => {
    s.reloadTimer = null;
    if (s.reloading) { scheduleDesigns(s); return; }
    s.reloading = true;
    try { await loadDesigns(s); } catch (e) { window.vtvlUi.say(String(e)); } finally { s.reloading = false; }
  }, wait);
}

async function loadDesigns(s) {
  s.reloadAt = Date.now();
  counters.designMapRequests++;
  const r = await api(`/v1/studies/${s.id}/designs`, { etag: s.etag || "" });
  if (r.notModified) return;
  s.designs = r.body;
  s.etag = r.etag;
  const d = s.designs;
  if (!s.axes) s.axes = [d.objectives[0], d.objectives[1] ?? d.objectives[0]];
  renderMapControls(s);
  const chart = document.getElementById("design-map");
  const first = !chart.dataset.rendered;
  await designMapChart(chart, d, s.axes[0], s.axes[1]);
  chart.dataset.points = String(d.count);
  if (first) {
    chart.dataset.rendered = "1";
    performance.mark("design-map-rendered");
    chart.on("plotly_hover", (e) => showHover(s, e.points[0].customdata));
    chart.on("plotly_click", (e) => selectDesign(s, e.points[0].customdata));
  }
  counters.designMapUpdates++;
}

function renderMapControls(s) {
  const box = document.getElementById("map-controls");
  const d = s.designs;
  if (box.dataset.objectives === d.objectives.join()) {
    box.querySelector("#map-count").textContent = countText(d);
    return;
  }
  box.dataset.objectives = d.objectives.join();
  const sel = (id, k) => {
    const e = el("select", { id }, d.objectives.map((m) => el("option", { value: m, selected: m === s.axes[k] }, m)));
    e.addEventListener("change", () => { s.axes[k] = e.value; designMapChart(document.getElementById("design-map"), s.designs, s.axes[0], s.axes[1]); });
    return e;
  };
  box.replaceChildren("x ", sel("map-x", 0), " y ", sel("map-y", 1), " ", el("span", { id: "map-count" }, countText(d)));
}

function countText(d) {
  const c = d.columns;
  const feas = c.feasible.filter(Boolean).length;
  const nd = c.feasible.filter((f, k) => f && !c.dominated[k]).length;
  return `${d.count} designs evaluated on every seed, ${feas} feasible, ${nd} non-dominated` +
    (d.color_by ? `; coloured by ${d.color_by}` : "");
}

// ---------------------------------------------------------------------------------------------- one design

function designTables(s, k) {
  const d = s.designs, c = d.columns;
  const vars = el("table", { class: "kv design-variables" }, [el("tbody", {}, d.variables.map((v) =>
    el("tr", {}, [el("th", {}, v), el("td", { "data-variable": v }, fmt(c.design[v][k]))])))]);
  const head = ["metric", "statistic", ...d.seeds.map((sd) => `seed ${sd}`)];
  const rows = d.seed_metrics.map((m) => el("tr", {}, [el("th", {}, m),
    el("td", {}, d.objectives.includes(m) ? fmt(c.objective[m][k]) : ""),
    ...c.seed_metric[m][k].map((v, i) => el("td", { class: c.seed_status[k][i] === "ok" ? "" : "bad" }, fmt(v)))]));
  rows.push(el("tr", {}, [el("th", {}, "status"), el("td", {}, c.feasible[k] ? "feasible" : "infeasible"),
    ...c.seed_status[k].map((st) => el("td", {}, st))]));
  const metrics = el("table", { class: "seed-metrics" }, [el("thead", {}, [el("tr", {}, head.map((h) => el("th", {}, h)))]), el("tbody", {}, rows)]);
  return [vars, metrics];
}

function showHover(s, k) {
  const c = s.designs.columns;
  document.getElementById("hover-panel").replaceChildren(
    el("h3", {}, `design ${c.key[k]}`), el("p", { class: "note" }, `task ${c.task_id[k]}; ${c.dominated[k] ? "dominated" : "non-dominated"}`),
    ...designTables(s, k));
}

function heldoutTable(s, figures) {
  const ms = s.designs.objectives.filter((m) => figures[`heldout_${m}`] !== undefined);
  if (!ms.length) return null;
  return el("table", { id: "heldout", class: "seed-metrics" }, [
    el("thead", {}, [el("tr", {}, ["objective", "training seeds", "held-out seeds", "Δ vs baseline", "95 % interval"].map((h) => el("th", {}, h)))]),
    el("tbody", {}, ms.map((m) => el("tr", {}, [el("th", {}, m), el("td", {}, fmt(figures[`train_${m}`])), el("td", {}, fmt(figures[`heldout_${m}`])),
      el("td", {}, fmt(figures[`heldout_delta_${m}`])),
      el("td", {}, `[${fmt(figures[`heldout_delta_${m}_lo`])}, ${fmt(figures[`heldout_delta_${m}_hi`])}]`)])))]);
}

async function selectDesign(s, k) {
  const d = s.designs, c = d.columns, key = c.key[k];
  s.selected = key;
  const panel = document.getElementById("design-panel");
  panel.hidden = false;
  panel.dataset.designKey = key;
  const opt = d.optima[key];
  const files = el("p", { class: "files" });
  for (const part of ["vehicle", "controller"]) {
    const b = el("button", { id: `download-${part}`, class: "download" }, `download ${part}.json`);
    b.addEventListener("click", () => download(`/v1/studies/${s.id}/designs/${key}/files?part=${part}`, `study-${s.id}-${key}-${part}.json`)
      .then(() => window.vtvlUi.downloads.push(`${part}.json`)).catch((e) => window.vtvlUi.say(String(e))));
    files.append(b, " ");
  }
  const held = opt ? heldoutTable(s, opt.figures) : null;
  panel.replaceChildren(
    el("h2", {}, `Selected design ${key}`),
    el("p", { class: "note" }, opt ? `the optimum of task ${opt.task_ids.join(", ")}` : `evaluated by task ${c.task_id[k]}`),
    ...designTables(s, k),
    ...(held ? [el("h3", {}, "Held-out comparison"), held] : []),
    files,
    el("h3", {}, "Flight"), el("div", { id: "flight-status", class: "note" }), el("div", { id: "flight-chart", class: "chart tall" }),
  );
  const status = document.getElementById("flight-status");
  if (!d.flown) { status.textContent = "The study's evaluator is analytic: its designs are not flown."; return; }
  const seed = d.seeds[0];
  status.textContent = `flying seed ${seed} on a worker...`;
  try {
    let job = await api(`/v1/studies/${s.id}/designs/${key}/flight?seed=${seed}&wait_s=20`, { method: "POST" });
    while (job.state === "pending" || job.state === "running") {
      if (s.selected !== key || s.signal.aborted) return;
      job = await api(`/v1/studies/${s.id}/designs/${key}/flight?seed=${seed}&wait_s=20`, { method: "POST" });
    }
    if (s.selected !== key) return;
    if (job.state === "failed") { status.textContent = `the flight failed: ${job.error}`; return; }
    const m = job.result.metrics;
    status.textContent = `seed ${seed}: ${job.result.rows_flown} samples, every ${job.result.step}th drawn; ` +
      d.objectives.map((o) => `${o} ${fmt(m[o])}`).join(", ");
    await flightChart(document.getElementById("flight-chart"), job.result, `design ${key}, seed ${seed}`);
    document.getElementById("flight-chart").dataset.rendered = "1";
  } catch (e) { status.textContent = String(e); }
}
