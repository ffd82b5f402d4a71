// The dashboard's charts (Plotly, the global of /ui/static/plotly.min.js): the Pareto pairs of the task
// optima, the design map of every evaluated design, a design's flight. plotly.min.js (4.8 MB) is loaded
// by loadPlotly(), which the page calls first, so that its compile overlaps the page's data requests.

let ready = null;
export function loadPlotly() {
  if (!ready) {
    ready = new Promise((resolve, reject) => {
      const s = document.createElement("script");
      s.src = "/ui/static/plotly.min.js";
      s.onload = () => resolve(window.Plotly);
      s.onerror = () => reject(new Error("/ui/static/plotly.min.js did not load"));
      document.head.append(s);
    });
  }
  return ready;
}
const P = () => window.Plotly;
const CONFIG = { displaylogo: false, responsive: true, modeBarButtonsToRemove: ["toImage"] };
const MODEBAR = { orientation: "v" };
const COLORS = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f",
                "#bcbd22", "#17becf"];
export const fmt = (v) => (v === null || v === undefined ? "-" : typeof v === "number" ? Number(v.toPrecision(6)).toString() : String(v));

function layout(x, y, extra = {}) {
  return { margin: { l: 60, r: 10, t: 30, b: 45 }, xaxis: { title: { text: x } }, yaxis: { title: { text: y } },
           hovermode: "closest", legend: { font: { size: 10 } }, modebar: MODEBAR, ...extra };
}

/** The pairs (i, j) of objectives a chart is drawn for (one objective: itself against the task). */
export function pairs(names) {
  const out = [];
  for (let i = 0; i < names.length; i++) for (let j = i + 1; j < names.length; j++) out.push([i, j]);
  return out.length ? out : [[0, -1]];
}

/** One Pareto chart of objectives (i, j) from /pareto.json?all=true: non-dominated points labelled by task. */
export async function paretoChart(el, pareto, i, j) {
  await loadPlotly();
  const names = pareto.objectives;
  const xs = names[i], ys = j >= 0 ? names[j] : null;
  const groups = { front: [], dominated: [], infeasible: [] };
  for (const p of pareto.points) {
    const g = !p.feasible ? "infeasible" : p.dominated ? "dominated" : "front";
    groups[g].push(p);
  }
  const trace = (pts, name, marker, text) => ({
    type: "scatter", mode: text ? "markers+text" : "markers", name, marker,
    x: pts.map((p) => p.objectives[xs]), y: pts.map((p) => (ys ? p.objectives[ys] : p.task_id)),
    text: pts.map((p) => `task ${p.task_id}`), textposition: "top right", textfont: { size: 9 },
    hovertemplate: `task %{customdata}<br>${xs} %{x}<br>${ys || "task"} %{y}<extra>${name}</extra>`,
    customdata: pts.map((p) => p.task_id),
  });
  const data = [trace(groups.infeasible, "infeasible", { color: "#bbb", symbol: "x", size: 8 }),
                trace(groups.dominated, "dominated", { color: "#aaa", size: 8 }),
                trace(groups.front, "non-dominated", { color: COLORS[0], size: 10 }, true)];
  return P().react(el, data, layout(xs, ys || "task", { title: { text: `${xs} vs ${ys || "task"}`, font: { size: 12 } } }), CONFIG);
}

/** The design map: every evaluated design in objectives (x, y), coloured by the integer variable, the
 *  non-dominated ones ringed, infeasible grey; point index in customdata (hover and select use it). */
export async function designMapChart(el, d, x, y) {
  await loadPlotly();
  const c = d.columns;
  const n = c.key.length;
  const ox = c.objective[x], oy = c.objective[y];
  const by = d.color_by;
  const levels = by ? [...new Set(c.design[by])].sort((a, b) => a - b) : [null];
  const traces = [];
  const idx = (pred) => { const out = []; for (let k = 0; k < n; k++) if (pred(k)) out.push(k); return out; };
  const tr = (ks, name, marker) => ({
    type: "scatter", mode: "markers", name, marker, customdata: ks,
    x: ks.map((k) => ox[k]), y: ks.map((k) => oy[k]),
    hovertemplate: `${x} %{x}<br>${y} %{y}<extra>${name}</extra>`,
  });
  traces.push(tr(idx((k) => !c.feasible[k] && ox[k] !== null && oy[k] !== null), "infeasible",
                 { color: "#c8c8c8", symbol: "x", size: 5 }));
  levels.forEach((v, li) => {
    traces.push(tr(idx((k) => c.feasible[k] && (by === null || c.design[by][k] === v)),
                   by ? `${by} = ${v}` : "feasible", { color: COLORS[li % COLORS.length], size: 6, opacity: 0.6 }));
  });
  traces.push(tr(idx((k) => c.feasible[k] && !c.dominated[k]), "non-dominated",
                 { color: "rgba(0,0,0,0)", size: 11, line: { color: "#000", width: 1.2 } }));
  return P().react(el, traces, layout(x, y, { title: { text: `every evaluated design: ${x} vs ${y}`, font: { size: 12 } } }), CONFIG);
}

/** A design's flight (POST /designs/{key}/flight): the report's trajectory figure as stacked charts. */
export async function flightChart(el, flight, title) {
  await loadPlotly();
  const c = flight.columns;
  const t = c.time_s;
  const s = (y, name, axis, extra = {}) => ({ type: "scatter", mode: "lines", x: t, y, name, xaxis: "x", yaxis: axis, ...extra });
  const data = [
    s(c.pos_e_m, "E", "y", { line: { color: COLORS[0] } }), s(c.ref_e_m, "E ref", "y", { line: { color: COLORS[0], dash: "dash", width: 1 } }),
    s(c.pos_n_m, "N", "y", { line: { color: COLORS[1] } }), s(c.ref_n_m, "N ref", "y", { line: { color: COLORS[1], dash: "dash", width: 1 } }),
    s(c.pos_u_m, "U", "y", { line: { color: COLORS[2] } }), s(c.ref_u_m, "U ref", "y", { line: { color: COLORS[2], dash: "dash", width: 1 } }),
    s(c.vel_e_m_s, "v_E", "y2"), s(c.vel_n_m_s, "v_N", "y2"), s(c.vel_u_m_s, "v_U", "y2"),
    s(c.omega_x_deg_s, "ω_x", "y3"), s(c.omega_y_deg_s, "ω_y", "y3"), s(c.omega_z_deg_s, "ω_z", "y3"),
    s(c.gimbal_x_deg, "δ_x", "y4"), s(c.gimbal_y_deg, "δ_y", "y4"), s(c.gimbal_z_deg, "δ_z", "y4"),
    s(c.thrust_N, "thrust", "y5"),
  ];
  const axis = (text, domain) => ({ title: { text, font: { size: 10 } }, domain });
  const lay = {
    title: { text: title, font: { size: 12 } }, height: 760, margin: { l: 60, r: 10, t: 40, b: 40 },
    hovermode: "x unified", showlegend: true, legend: { font: { size: 9 } },
    xaxis: { title: { text: "time [s]" }, anchor: "y5" },
    yaxis: axis("position ENU [m]", [0.82, 1]), yaxis2: axis("velocity ENU [m/s]", [0.615, 0.795]),
    yaxis3: axis("body rate [deg/s]", [0.41, 0.59]), yaxis4: axis("gimbal [deg]", [0.205, 0.385]),
    yaxis5: axis("thrust [N]", [0, 0.18]),
  };
  return P().react(el, data, lay, CONFIG);
}
