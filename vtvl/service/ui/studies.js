// The studies list (#/): state, owner, objectives, progress, time left (where the cost model gives it),
// newest first (the service's order), filtered by state.

import { api } from "./api.js";
import { el, duration, when } from "./dom.js";

const STATES = ["", "pending", "running", "complete", "failed", "cancelled"];

export async function showStudies(view, params) {
  const state = params.get("state") || "";
  const q = new URLSearchParams({ limit: "200" });
  if (state) q.set("state", state);
  const page = await api(`/v1/studies?${q}`);
  const filter = el("select", { id: "state-filter" }, STATES.map((s) => el("option", { value: s, selected: s === state }, s || "every state")));
  filter.addEventListener("change", () => { location.hash = filter.value ? `#/?state=${filter.value}` : "#/"; });
  const refresh = el("button", { id: "refresh" }, "refresh");
  refresh.addEventListener("click", () => window.dispatchEvent(new HashChangeEvent("hashchange")));
  const timeLeft = page.items.some((s) => s.progress && s.progress.seconds_left !== null && s.progress.seconds_left !== undefined);
  const head = ["study", "name", "state", "owner", "objectives", "progress", ...(timeLeft ? ["time left"] : []), "created"];
  const rows = page.items.map((s) => {
    const p = s.progress;
    const frac = p.tasks_total ? p.tasks_ended / p.tasks_total : 1;
    const bar = el("div", { class: "bar", title: `${p.tasks_ended} of ${p.tasks_total} tasks ended` },
      [el("div", { style: `width:${(100 * frac).toFixed(1)}%` })]);
    return el("tr", { "data-study-id": s.id, class: `state-${s.state}` }, [
      el("td", {}, [el("a", { href: `#/studies/${s.id}` }, String(s.id))]),
      el("td", { class: "k" }, s.name), el("td", { class: "state" }, s.state), el("td", { class: "k" }, s.owner ?? "-"),
      el("td", { class: "k" }, s.objectives.join(", ")),
      el("td", { class: "progress" }, [bar, el("span", {}, ` ${p.tasks_ended}/${p.tasks_total} tasks, ${p.evaluations_stored}` +
        (p.evaluations_planned ? ` of ≤ ${p.evaluations_planned}` : "") + " evaluations")]),
      ...(timeLeft ? [el("td", { class: "time-left" }, p.seconds_left === null ? "-" : duration(p.seconds_left))] : []),
      el("td", {}, when(s.created_at)),
    ]);
  });
  view.replaceChildren(
    el("h1", {}, "Studies"),
    el("p", {}, [filter, " ", refresh, ` ${page.total} ${page.total === 1 ? "study" : "studies"}`]),
    page.items.length
      ? el("table", { id: "studies" }, [el("thead", {}, [el("tr", {}, head.map((h) => el("th", {}, h)))]), el("tbody", {}, rows)])
      : el("p", { class: "note", id: "no-studies" }, "No study" + (state ? ` in state ${state}` : "") + " yet."),
  );
}
