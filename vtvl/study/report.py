"""A study's self-contained HTML report: one file, figures inline as base64 PNGs.

Sections: the summary (state, tasks, evaluations, hypervolume); the Pareto
front in every pair of objectives (non-dominated points labelled by task,
dominated and infeasible ones grey); the map of every design evaluated on all
seeds (coloured by the first integer variable, its own non-dominated set
ringed), and with it the task optima's training values joined to their
held-out values (:func:`heldout_map_figure`); the convergence history of every task
(scalarised objective per optimizer request, best feasible so far); the
chosen designs' parameters and objectives (one table row per non-dominated
point, ``id="point-<task_id>"``, and the point the study's select weights
pick); training against held-out values (``id="heldout"``: every
non-dominated point's objectives on the training seeds and on the
validation seeds, the paired difference from the baseline design with its
95 % interval, the stable flights and their Clopper-Pearson bound, and the
export verdict); every task's convergence verdict in the convergence table
(``id="convergence"``); the time left while the study runs; and a trajectory figure of the best point per objective - one
closed-loop flight of that design on the study's first seed (studies with an
analytic evaluator have no flight, and the report says so).
"""
from __future__ import annotations

import base64
import html
import io
import itertools
import math
import time
from typing import Optional

from vtvl.study.store import Store, public_state


def _png(fig) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90)
    import matplotlib.pyplot as plt
    plt.close(fig)
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode()


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _fmt(x, digits: int = 6) -> str:
    """A number to `digits` significant digits (a table's figure), anything else escaped."""
    if isinstance(x, bool):
        return str(x)
    if isinstance(x, (int, float)):
        return "nan" if isinstance(x, float) and not math.isfinite(x) else f"{x:.{digits}g}"
    return "" if x is None else html.escape(str(x))


def _pct(x) -> str:
    """A percentage to one decimal, signed (a change against the baseline)."""
    if _finite(x):
        return f"{x:+.1f} %"
    return "nan" if isinstance(x, float) else ""


def _finite(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def _interval(lo, hi, fmt) -> str:
    """' [lo, hi]', or nothing when neither bound is known."""
    return f" [{fmt(lo)}, {fmt(hi)}]" if _finite(lo) or _finite(hi) else ""


def _interval_word(lo, hi) -> str:
    """Where a 95 % interval of design - baseline lies: 'lower', 'higher', 'no clear difference', or 'n/a'."""
    if not (_finite(lo) and _finite(hi)):
        return "n/a"
    return "lower" if hi < 0 else ("higher" if lo > 0 else "no clear difference")


def _pareto_figures(names: list[str], all_points: list[dict]) -> list[tuple[str, str]]:
    plt = _plt()
    out = []
    pairs = list(itertools.combinations(range(len(names)), 2)) or [(0, 0)]
    for i, j in pairs:
        fig, ax = plt.subplots(figsize=(5.5, 4.2))
        for p in all_points:
            x = p["objectives"].get(names[i])
            y = p["objectives"].get(names[j]) if i != j else p["task_id"]
            if not (isinstance(x, (int, float)) and isinstance(y, (int, float))
                    and math.isfinite(x) and math.isfinite(y)):
                continue
            nd = p["feasible"] and not p["dominated"]
            ax.scatter([x], [y], c="C0" if nd else "0.7", marker="o" if p["feasible"] else "x", zorder=3 if nd else 2)
            if nd:
                ax.annotate(f"task {p['task_id']}", (x, y), textcoords="offset points", xytext=(4, 4), fontsize=7)
        ax.set_xlabel(names[i])
        ax.set_ylabel(names[j] if i != j else "task")
        ax.set_title(f"{names[i]} vs {names[j]}" if i != j else names[i])
        ax.grid(alpha=0.3)
        fig.tight_layout()
        out.append((f"{names[i]} vs {names[j]}" if i != j else names[i], _png(fig)))
    return out


def _design_map_figures(names: list[str], dmap: dict, color_by: Optional[str]) -> list[tuple[str, str]]:
    """Every evaluated design in each pair of objectives: feasible ones coloured by `color_by` (an integer
    variable such as the engine count), the non-dominated ones of the whole map ringed, infeasible grey."""
    plt = _plt()
    designs = dmap["designs"]
    infeasible = [d for d in designs if not d["feasible"] and all(math.isfinite(d["objectives"][m]) for m in names)]
    feasible = [d for d in designs if d["feasible"]]
    front = [d for d in feasible if not d["dominated"]]
    levels = sorted({d["design"].get(color_by) for d in designs}, key=lambda v: (v is None, v)) if color_by else [None]
    by_level = [(v, [d for d in feasible if color_by is None or d["design"].get(color_by) == v]) for v in levels]
    # frame the feasible designs; infeasible ones far out (crashed flights) would squash them
    limits = {}
    for m in names:
        if feasible:
            lo, hi = min(d["objectives"][m] for d in feasible), max(d["objectives"][m] for d in feasible)
            pad = 0.08 * (hi - lo) if hi > lo else 0.05 * (abs(hi) or 1.0)
            limits[m] = (lo - pad, hi + pad)

    def xy(ds, i, j):
        return [d["objectives"][names[i]] for d in ds], [d["objectives"][names[j]] for d in ds]

    out = []
    for i, j in itertools.combinations(range(len(names)), 2):
        fig, ax = plt.subplots(figsize=(5.5, 4.2))
        ax.scatter(*xy(infeasible, i, j), c="0.8", marker="x", s=10, label="infeasible", zorder=1)
        for k, (v, ds) in enumerate(by_level):
            ax.scatter(*xy(ds, i, j), s=12, c=f"C{k % 10}", alpha=0.55,
                       label=f"{color_by} = {v}" if color_by else "feasible", zorder=2)
        ax.scatter(*xy(front, i, j), s=40, facecolors="none", edgecolors="k", linewidths=0.9,
                   label="non-dominated (all objectives)", zorder=3)
        if limits:
            ax.set_xlim(*limits[names[i]])
            ax.set_ylim(*limits[names[j]])
        ax.set_xlabel(names[i])
        ax.set_ylabel(names[j])
        ax.set_title(f"{names[i]} vs {names[j]}")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
        fig.tight_layout()
        out.append((f"{names[i]} vs {names[j]}", _png(fig)))
    return out


def heldout_map_figure(names: list[str], dmap: dict, front: list[dict], color_by: Optional[str],
                       x: str, y: str, title: Optional[str] = None):
    """The training design map in objectives (x, y) (every evaluated design, light; coloured by `color_by`)
    with each task optimum's training value (filled) joined to its held-out value (open, 95 % interval
    bars of the held-out mean in both objectives), and the baseline design's held-out value (star).
    Returns the matplotlib figure (the report embeds it; `tools/study_figure.py` writes it as a PNG)."""
    plt = _plt()
    designs = dmap["designs"]
    feasible = [d for d in designs if d["feasible"]]
    levels = sorted({d["design"].get(color_by) for d in designs}, key=lambda v: (v is None, v)) if color_by else [None]
    colour = {v: f"C{k % 10}" for k, v in enumerate(levels)}
    fig, ax = plt.subplots(figsize=(9.0, 5.0))
    shown_x, shown_y = [], []  # what the axes must frame: the bulk of the map, every optimum and interval
    for v in levels:
        ds = [d for d in feasible if color_by is None or d["design"].get(color_by) == v]
        ax.scatter([d["objectives"][x] for d in ds], [d["objectives"][y] for d in ds], s=9, c=colour[v], alpha=0.18,
                   label=(f"{color_by} = {v}: training map" if color_by else "training map"), zorder=1)
    z = 1.959963984540054
    base = None
    for p in front:
        h = p.get("heldout")
        if not h or x not in h["metrics"] or y not in h["metrics"]:
            continue
        hx, hy = h["metrics"][x], h["metrics"][y]
        c = colour.get(p["design"].get(color_by) if color_by else None, "k")
        tx, ty = p["objectives"][x], p["objectives"][y]
        ax.plot([tx, hx["heldout"]], [ty, hy["heldout"]], "-", color=c, lw=0.8, alpha=0.8, zorder=3)
        ax.scatter([tx], [ty], s=46, c=c, edgecolors="k", linewidths=0.7, zorder=4)
        ax.errorbar([hx["heldout"]], [hy["heldout"]], xerr=[[z * hx["heldout_se"]], [z * hx["heldout_se"]]],
                    yerr=[[z * hy["heldout_se"]], [z * hy["heldout_se"]]], fmt="o", mfc="white", mec=c, ecolor=c,
                    ms=7, mew=1.4, elinewidth=1.0, capsize=2, zorder=5)
        ax.annotate(f"{p['task_id']}", (hx["heldout"], hy["heldout"]), textcoords="offset points", xytext=(5, 4),
                    fontsize=7, color=c)
        shown_x += [tx, hx["heldout"] - z * hx["heldout_se"], hx["heldout"] + z * hx["heldout_se"]]
        shown_y += [ty, hy["heldout"] - z * hy["heldout_se"], hy["heldout"] + z * hy["heldout_se"]]
        base = base or (hx.get("baseline"), hy.get("baseline"), len(h["seeds"]))
    handles = [plt.Line2D([], [], ls="", marker="o", mfc="0.5", mec="k", label="task optimum, training seeds"),
               plt.Line2D([], [], ls="", marker="o", mfc="white", mec="0.3", mew=1.4,
                          label="the same, held-out seeds (95 % interval)")]
    if base and base[0] is not None and base[1] is not None:
        ax.scatter([base[0]], [base[1]], marker="*", s=160, c="gold", edgecolors="k", linewidths=0.8, zorder=6)
        handles.append(plt.Line2D([], [], ls="", marker="*", ms=12, mfc="gold", mec="k",
                                  label=f"baseline design, held-out ({base[2]} seeds)"))
        shown_x.append(base[0])
        shown_y.append(base[1])
    # frame the map's bulk (2nd to 98th percentile: a crashed design far out would squash the rest)
    for vals, shown, setter in ((x, shown_x, ax.set_xlim), (y, shown_y, ax.set_ylim)):
        bulk = sorted(d["objectives"][vals] for d in feasible if math.isfinite(d["objectives"][vals]))
        if bulk:
            shown = shown + [bulk[int(0.02 * (len(bulk) - 1))], bulk[int(0.98 * (len(bulk) - 1))]]
        shown = [s for s in shown if s is not None and math.isfinite(s)]
        if shown:
            lo, hi = min(shown), max(shown)
            pad = 0.06 * (hi - lo) if hi > lo else 0.05 * (abs(hi) or 1.0)
            setter(lo - pad, hi + pad)
    leg1 = ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.add_artist(leg1)
    ax.legend(handles=handles, fontsize=7, loc="lower left", bbox_to_anchor=(1.01, 0.0))
    ax.set_xlabel(x)
    ax.set_ylabel(y)
    ax.grid(alpha=0.3)
    ax.set_title(title or f"training design map and held-out values: {x} vs {y}", fontsize=10)
    fig.tight_layout()
    return fig


def _convergence_figure(tasks: list[dict]) -> Optional[str]:
    plt = _plt()
    runs = [(t, (t.get("result") or {}).get("history") or []) for t in tasks]
    runs = [(t, h) for t, h in runs if h]
    if not runs:
        return None
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for k, (t, h) in enumerate(runs):
        xs = [e["request"] for e in h]
        ys = [e["scalar"] for e in h]
        best, bys = math.inf, []
        for e in h:
            if e["feasible"] and e["scalar"] < best:
                best = e["scalar"]
            bys.append(best if math.isfinite(best) else math.nan)
        c = f"C{k % 10}"
        ax.plot(xs, ys, ".", color=c, alpha=0.35, ms=3)
        ax.plot(xs, bys, "-", color=c, label=f"task {t['task_id']}")
    ax.set_xlabel("optimizer request")
    ax.set_ylabel("scalarised objective")
    ax.set_yscale("symlog", linthresh=1e-3)
    ax.grid(alpha=0.3)
    if len(runs) <= 12:
        ax.legend(fontsize=7, ncol=2)
    ax.set_title("convergence: best feasible so far (lines), every request (dots)")
    fig.tight_layout()
    return _png(fig)


def _trajectory(rs, point: dict, seed: int, title: str) -> str:
    """One closed-loop flight of a design (:func:`vtvl.study.flight.fly`); its outputs like the paper's figures."""
    from vtvl.figures import flight_figure
    from vtvl.study.flight import fly
    df, _ = fly(rs, point["design"], seed)
    buf = io.BytesIO()
    import tempfile
    from pathlib import Path
    with tempfile.TemporaryDirectory() as d:
        path = flight_figure(df, Path(d) / "flight.png", title)
        buf.write(path.read_bytes())
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode()


def _time_left(store: Store, row: dict) -> str:
    from vtvl.study.views import study_view
    if public_state(row) in ("complete", "failed", "cancelled"):
        return "none (the study has ended)"
    left = study_view(store, row)["progress"].get("seconds_left")
    return "not known yet" if left is None else f"about {left:.0f} s at most (at the rate measured so far)"


def _heldout_section(store: Store, study_id: int, front: list[dict], names: list[str]) -> list[str]:
    """Training against held-out values of every non-dominated point, and the export verdict."""
    e = html.escape
    out = ["<h2>Training and held-out values</h2>"]
    with_h = [p for p in front if p.get("heldout")]
    if not with_h:
        out.append("<p class='note'>No point has a held-out validation (none yet, or a store from before "
                   "validation).</p>")
        return out
    h0 = with_h[0]["heldout"]
    out.append(f"<p>Every task's optimum and the baseline design (the base files: "
               + e(", ".join(f"{k} = {_fmt(v)}" for k, v in h0["baseline_design"].items()))
               + f") flown on {len(h0['seeds'])} validation seeds the optimizer never saw ({h0['seeds'][0]} .. "
               f"{h0['seeds'][-1]}); delta = design - baseline per seed, mean and 95 % Student-t interval.</p>")
    # one row per task and objective (a long table: as narrow with five objectives as with two)
    out.append("<div class='wide'><table id='heldout'><thead><tr><th>task</th><th>objective</th><th>train</th>"
               "<th>held out</th><th>baseline (held out)</th><th>delta [95 %]</th><th>in % of baseline [95 %]</th>"
               "<th>held out vs baseline</th><th>stable (held out)</th><th>P(stable) &ge; (95 %)</th>"
               "</tr></thead><tbody>")
    for p in with_h:
        h = p["heldout"]
        st = h["stable"]
        ms = [m for m in names if m in h["metrics"]] or names
        for i, m in enumerate(ms):
            r = h["metrics"].get(m, {})
            lo, hi = r.get("delta_lo"), r.get("delta_hi")
            word = _interval_word(lo, hi)
            first = i == 0
            lead = (f"<tr data-heldout-task='{p['task_id']}'><td rowspan='{len(ms)}'>task {p['task_id']}</td>"
                    if first else "<tr>")
            tail = (f"<td rowspan='{len(ms)}'>{st['design']} of {st['of']}</td>"
                    f"<td rowspan='{len(ms)}'>{_fmt(st['cp_lower'], 3)}</td>" if first else "")
            out.append(lead + f"<td class='k'>{e(m)}</td><td data-train='{e(m)}'>{_fmt(r.get('train'), 4)}</td>"
                       f"<td data-heldout='{e(m)}'>{_fmt(r.get('heldout'), 4)}</td>"
                       f"<td>{_fmt(r.get('baseline'), 4)}</td>"
                       f"<td data-delta='{e(m)}'>{_fmt(r.get('delta'), 3)}{_interval(lo, hi, lambda x: _fmt(x, 3))}</td>"
                       f"<td>{_pct(r.get('rel_pct'))}"
                       f"{_interval(r.get('rel_lo_pct'), r.get('rel_hi_pct'), _pct)}</td>"
                       f"<td class='k'>{word}</td>" + tail + "</tr>")
    out.append("</tbody></table></div>")
    try:
        from vtvl.study.export import select_point
        from vtvl.study.heldout import export_verdict
        sel = select_point(store, study_id)
        v = export_verdict(front, sel["task_id"])
        out.append(f"<p id='export-verdict' data-export='{str(v['export']).lower()}'>Export of task "
                   f"{sel['task_id']}: <b>{'allowed' if v['export'] else 'refused'}</b>: {e(v['reason'])}.</p>")
    except ValueError:
        pass
    return out


CSS = """body{font-family:system-ui,sans-serif;max-width:1100px;margin:2em auto;color:#222}
table{border-collapse:collapse;font-size:13px;margin:1em 0}td,th{border:1px solid #ccc;padding:3px 7px;text-align:right}
th{background:#f2f2f2}td.k{text-align:left}img{max-width:100%}.note{color:#666}figure{display:inline-block;margin:.5em}
div.wide{overflow-x:auto;max-width:100%}div.wide table{margin:0}td{white-space:nowrap}td.k{white-space:normal}"""


def build_report(store: Store, study_id: int, trajectories: bool = True) -> str:
    from vtvl.study.model import DEFAULT_EVALUATOR, load_study
    from vtvl.study.export import select_point
    row = store.get_study(study_id)
    spec = row["spec"]
    names = [o["metric"] for o in spec["objectives"]]
    tasks = store.tasks(study_id)
    front = store.pareto_points(study_id)
    every = store.pareto_points(study_id, non_dominated_only=False)
    counts = store.task_counts(study_id)
    try:
        hv, ref = store.hypervolume(study_id)
    except Exception:  # noqa: BLE001
        hv, ref = math.nan, []
    e = html.escape
    parts = [f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>vtvl study {study_id}: {e(row['name'])}"
             f"</title><style>{CSS}</style></head><body>",
             f"<h1>Study {study_id}: {e(row['name'])}</h1>",
             "<table><tbody>"
             + "".join(f"<tr><th>{k}</th><td class='k'>{v}</td></tr>" for k, v in [
                 ("state", e(public_state(row))), ("owner", e(str(row.get("owner")))),
                 ("objectives", e(", ".join(names))),
                 ("tasks", e(", ".join(f"{k} {v}" for k, v in counts.items()))),
                 ("evaluations stored", store.count_evaluations(study_id)),
                 ("non-dominated points", len(front)),
                 ("hypervolume", f"{_fmt(hv)} (reference {', '.join(_fmt(r) for r in ref)})"),
                 ("algorithm", e(spec.get("optimizer", {}).get("algorithm", "LD_SLSQP"))),
                 ("evaluator", e(spec.get("evaluator", DEFAULT_EVALUATOR))),
                 ("code version", e(row["code_version"])),
                 ("time left", e(_time_left(store, row))),
                 ("generated", time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime()))])
             + "</tbody></table>"]

    # chosen designs
    parts.append("<h2>Chosen designs (non-dominated points)</h2>")
    if front:
        dkeys = list(dict.fromkeys(k for p in front for k in p["design"]))
        keys = {t["task_id"]: t["task_key"] for t in tasks}
        parts.append("<div class='wide'><table id='pareto-points'><thead><tr><th>task</th><th>task key</th>"
                     + "".join(f"<th>{e(m)}</th>" for m in names) + "".join(f"<th>{e(k)}</th>" for k in dkeys)
                     + "</tr></thead><tbody>")
        for p in front:
            parts.append(f"<tr id='point-{p['task_id']}' data-task-id='{p['task_id']}'><td>task {p['task_id']}</td>"
                         f"<td class='k'>{e(keys.get(p['task_id'], ''))}</td>"
                         + "".join(f"<td data-objective='{e(m)}'>{_fmt(p['objectives'].get(m), 4)}</td>" for m in names)
                         + "".join(f"<td>{_fmt(p['design'].get(k), 4)}</td>" for k in dkeys) + "</tr>")
        parts.append("</tbody></table></div>")
        try:
            sel = select_point(store, study_id)
            parts.append(f"<p>Selected by the study's select weights: <b>task {sel['task_id']}</b> ("
                         + ", ".join(f"{e(k)} = {_fmt(v, 4)}" for k, v in sel["design"].items()) + ").</p>")
        except ValueError:
            pass
    else:
        parts.append("<p class='note'>No feasible point yet.</p>")

    parts += _heldout_section(store, study_id, front, names)

    # Pareto pairs
    parts.append("<h2>Pareto front, pairs of objectives</h2>")
    if every:
        for title, src in _pareto_figures(names, every):
            parts.append(f"<figure><img alt='Pareto front {e(title)}' src='{src}'><figcaption>{e(title)}"
                         "</figcaption></figure>")
    else:
        parts.append("<p class='note'>No point yet.</p>")

    # the map of every evaluated design
    parts.append("<h2>Every evaluated design</h2>")
    try:
        from vtvl.study.design_map import design_map
        dmap = design_map(store, study_id)
    except Exception as ex:  # noqa: BLE001 - the report still comes out
        dmap = {"designs": []}
        parts.append(f"<p class='note'>The design map could not be built: {e(str(ex))}</p>")
    if dmap["designs"] and len(names) > 1:
        ints = [v["name"] for v in spec.get("variables", []) if v.get("type") == "integer"]
        nd = [d for d in dmap["designs"] if d["feasible"] and not d["dominated"]]
        parts.append(f"<p id='design-map'>{len(dmap['designs'])} designs evaluated on every seed (the optimizers' "
                     f"iterates and finite-difference points), {sum(d['feasible'] for d in dmap['designs'])} "
                     f"feasible, {len(nd)} non-dominated among them; hypervolume {_fmt(dmap['hypervolume'])} "
                     f"(the task optima alone: {_fmt(hv)}).</p>")
        for title, src in _design_map_figures(names, dmap, ints[0] if ints else None):
            parts.append(f"<figure><img alt='design map {e(title)}' src='{src}'><figcaption>{e(title)}"
                         "</figcaption></figure>")
        if any(p.get("heldout") for p in front):
            x, y = names[0], names[1]
            src = _png(heldout_map_figure(names, dmap, front, ints[0] if ints else None, x, y))
            parts.append(f"<figure><img alt='held-out map {e(x)} vs {e(y)}' src='{src}'><figcaption>the task optima "
                         f"on the training seeds and on the held-out seeds: {e(x)} vs {e(y)}</figcaption></figure>")
    elif not dmap["designs"]:
        parts.append("<p class='note'>No design evaluated on every seed yet.</p>")
    else:
        parts.append(f"<p class='note'>{len(dmap['designs'])} designs evaluated on every seed; one objective has "
                     "no pairs to draw (see the table above).</p>")

    # convergence
    parts.append("<h2>Convergence</h2>")
    conv = _convergence_figure(tasks)
    parts.append(f"<img alt='convergence' src='{conv}'>" if conv else "<p class='note'>No task has finished.</p>")
    from vtvl.study.convergence import verdict
    parts.append("<div class='wide'><table id='convergence'><thead><tr><th>task</th><th>task key</th><th>state</th><th>attempts</th>"
                 "<th>requests</th><th>evaluations</th><th>result</th><th>gradients</th><th>projected gradient</th>"
                 "<th>tolerance</th><th>last step</th><th>verdict</th><th>error</th></tr></thead><tbody>")
    for t in tasks:
        r = t.get("result") or {}
        opt = r.get("optimizer") or {}
        conv = r.get("convergence") or {}
        v = verdict(conv) if t["state"] == "complete" else ""
        parts.append(f"<tr data-convergence-task='{t['task_id']}' data-converged='{str(conv.get('converged', '')).lower()}'>"
                     f"<td>{t['task_id']}</td><td class='k'>{e(t['task_key'])}</td><td>{e(t['state'])}</td>"
                     f"<td>{t['attempts']}</td><td>{_fmt(opt.get('requests', ''))}</td>"
                     f"<td>{_fmt(r.get('evaluations', ''))}</td><td class='k'>{e(str(opt.get('result', '')))}</td>"
                     f"<td>{_fmt(conv.get('gradients', ''))}</td><td>{_fmt(conv.get('projected_gradient', ''), 3)}</td>"
                     f"<td>{_fmt(conv.get('tolerance', ''), 3)}</td><td>{_fmt(conv.get('last_step', ''), 3)}</td>"
                     f"<td class='k'>{e(v)}</td><td class='k'>{e(t.get('error') or '')}</td></tr>")
    parts.append("</tbody></table></div>")

    # trajectories of the best point per objective
    parts.append("<h2>Trajectories: best point per objective</h2>")
    evaluator = spec.get("evaluator", DEFAULT_EVALUATOR)
    if not front:
        parts.append("<p class='note'>No feasible point yet.</p>")
    elif evaluator != DEFAULT_EVALUATOR:
        parts.append(f"<p class='note'>The evaluator {e(evaluator)} is analytic: its designs are not flown, so there "
                     "is no trajectory.</p>")
    elif not trajectories:
        parts.append("<p class='note'>Trajectory figures are switched off in this service's configuration.</p>")
    else:
        rs = load_study(spec)
        seed = rs.study.monte_carlo_seeds[0]
        flown: dict[int, str] = {}
        for m in names:
            best = min(front, key=lambda p: (p["objectives"][m], p["task_id"]))
            tid = best["task_id"]
            if tid not in flown:
                try:
                    flown[tid] = _trajectory(rs, best, seed, f"task {tid}: best {m} (seed {seed})")
                except Exception as ex:  # noqa: BLE001 - the report still comes out
                    flown[tid] = ""
                    parts.append(f"<p class='note'>task {tid}: the flight failed: {e(str(ex))}</p>")
            if flown[tid]:
                parts.append(f"<figure><img alt='trajectory of task {tid}' src='{flown[tid]}'><figcaption>best "
                             f"{e(m)} = {_fmt(best['objectives'][m])}: task {tid}, seed {seed}</figcaption></figure>")
    parts.append("</body></html>")
    return "\n".join(parts)
