#!/usr/bin/env python3
"""Publish a finished study's results out of its store, as files to commit (the store itself is not).

    .venv/bin/python tools/publish_study.py --db STORE --study ID --out DIR [--figure X,Y]

Writes, atomically, into DIR:
- summary.json: the study (name, hash, code version, the resolved study document), per task its state,
  attempts, wall time (claimed -> finished), evaluations, the optimizer's result, the convergence
  record and verdict, the roughness estimate, the training objectives and constraints, the held-out
  validation (means, paired differences with their 95 % intervals, stable counts), and the export
  verdict of the selected point; the flights spent and the run time over all tasks;
- pareto.csv: every task's point with its training, held-out and convergence columns;
- designs.csv: every design evaluated on all training seeds (the design map);
- convergence.csv: every optimizer request of every task (scalarised objective, feasibility);
- heldout-map.png with --figure: tools/study_figure.py's figure of objectives X and Y.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def summary(store, sid: int) -> dict:
    from vtvl.study.convergence import verdict as conv_verdict
    from vtvl.study.export import select_point
    from vtvl.study.heldout import export_verdict
    row = store.get_study(sid)
    tasks = []
    for t in store.tasks(sid):
        r = dict(t.get("result") or {})
        r.pop("history", None)
        wall = (t["finished_at"] - t["started_at"]) if t.get("finished_at") and t.get("started_at") else None
        tasks.append({"task_id": t["task_id"], "task_key": t["task_key"], "state": t["state"],
                      "attempts": t["attempts"], "error": t["error"], "wall_s": wall,
                      "convergence_verdict": conv_verdict(r.get("convergence")) if t["state"] == "complete" else None,
                      "result": r})
    out = {"study": row["name"], "study_hash": row["study_hash"], "code_version": row["code_version"],
           "state": row["state"], "created_at": row["created_at"], "updated_at": row["updated_at"],
           "evaluations_stored": store.count_evaluations(sid),
           "task_wall_s_total": sum(t["wall_s"] or 0.0 for t in tasks), "tasks": tasks, "spec": row["spec"]}
    try:
        hv, ref = store.hypervolume(sid)
        out["hypervolume"], out["hypervolume_reference"] = hv, ref
    except Exception:  # noqa: BLE001 - a study without a feasible point has none
        pass
    try:
        sel = select_point(store, sid)
        out["selected_task"] = sel["task_id"]
        out["export_verdict"] = export_verdict(store.pareto_points(sid), sel["task_id"])
    except ValueError as e:
        out["selected_task"], out["export_verdict"] = None, {"export": False, "reason": str(e)}
    return out


def _write(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    tmp.replace(path)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--db", required=True)
    p.add_argument("--study", type=int, required=True)
    p.add_argument("--out", required=True)
    p.add_argument("--figure", default=None, help="X,Y: the objectives of heldout-map.png")
    a = p.parse_args(argv)
    import pandas as pd
    from vtvl.study.model import json_safe
    from vtvl.study.store import Store
    from vtvl.study.tables import design_map_frame, pareto_frame
    if not Path(a.db).exists():
        print(f"{a.db}: no such store", file=sys.stderr)
        return 2
    store = Store(a.db)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    s = summary(store, a.study)
    _write(out / "summary.json", json.dumps(json_safe(s), indent=1, sort_keys=True) + "\n")
    _write(out / "pareto.csv", pareto_frame(store, a.study, all_points=True).to_csv(index=False))
    _write(out / "designs.csv", design_map_frame(store, a.study).to_csv(index=False))
    rows = [{"task_id": t["task_id"], "task_key": t["task_key"], **{k: e.get(k) for k in ("request", "scalar", "feasible")}}
            for t in store.tasks(a.study) for e in ((t.get("result") or {}).get("history") or [])]
    _write(out / "convergence.csv", pd.DataFrame(rows).to_csv(index=False))
    if a.figure:
        import importlib.util
        spec = importlib.util.spec_from_file_location("study_figure", Path(__file__).with_name("study_figure.py"))
        fig = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(fig)
        x, y = a.figure.split(",")
        if fig.main(["--db", a.db, "--study", str(a.study), "--x", x, "--y", y, "-o", str(out / "heldout-map.png")]):
            return 2
    print(f"{out}: summary.json pareto.csv designs.csv convergence.csv" + (" heldout-map.png" if a.figure else ""))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
