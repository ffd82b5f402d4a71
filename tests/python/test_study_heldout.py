"""Held-out validation (vtvl.study.heldout) and the export rule (vtvl.study.export).

The held-out columns of a closed-loop study (short PID flights) are checked against an independent
re-flight of the same designs through the plain simulate API (vtvl.simulate, the controller file edited
by hand) and scipy's paired interval; the export rule on an analytic study that overfits its three
training seeds (refused, and written with --force, its provenance saying so) and on one whose optimum
is better everywhere (exported).
"""
import copy
import json
import math

import numpy as np
import pandas as pd
import pytest
from scipy import stats

import vtvl
from vtvl.files import default_path
from vtvl.study import LocalExecutor
from vtvl.study.export import ExportRefused, export_design
from vtvl.study.plan import create_study
from vtvl.study.runner import run_study
from vtvl.study.store import Store

from study_helpers import REPO, rosenbrock

VALIDATION = [11, 12, 13, 14]
PID = {
    "schema": "vtvl.study/1", "name": "pid-heldout",
    "base": {"scenario_label": "pid", "estimator": "truth", "duration_s": 4.0},
    "seeds": [0], "validation_seeds": VALIDATION,
    "variables": [{"name": "position_kp_xy", "paths": ["controller.pid_ff_baseline.gains.position_kp[0]",
                                                        "controller.pid_ff_baseline.gains.position_kp[1]"],
                   "lower": 0.4, "upper": 3.0, "initial": 2.0}],
    "objectives": [{"metric": "rms_position_error_m"}, {"metric": "fuel_used_kg", "scale": 0.05}],
    "pareto": {"weighted_sum": {"weights": [[1, 0], [0.5, 0.5]]}},
    "optimizer": {"max_evaluations": 5},
}

OVERFIT = {
    "schema": "vtvl.study/1", "name": "overfit",
    "base": {"scenario_label": "pid", "estimator": "truth"},
    "evaluator": "vtvl.study.analytic:overfit",
    "seeds": [0, 1, 2],
    "variables": [{"name": "s", "path": "controller.nmpc.weights.output.position[0]", "mode": "scale",
                   "lower": 0.5, "upper": 1.5}],
    "objectives": [{"metric": "f"}],
    "optimizer": {"max_evaluations": 30},
}


@pytest.fixture(scope="module")
def local():
    with LocalExecutor(workers=2) as ex:
        yield ex


def _fly(kp: float | None, seeds):
    """An independent flight of a design: the pid scenario's controller file with position_kp[0:2] = kp."""
    ctrl = json.loads(default_path("controller").read_text())
    if kp is not None:
        ctrl["pid_ff_baseline"]["gains"]["position_kp"][0] = kp
        ctrl["pid_ff_baseline"]["gains"]["position_kp"][1] = kp
    scen = json.loads(default_path("scenario").read_text())
    scen["duration_s"] = 4.0
    run = vtvl.simulate("pid", seeds=seeds, controller=ctrl, scenario_file=scen, estimator="truth", threads=1,
                        keep_trajectories=False)
    return pd.DataFrame([r["metrics"] for r in run.runs])


def test_heldout_columns_agree_with_an_independent_reflight(tmp_path, local):
    db = tmp_path / "pid.db"
    store = Store(db)
    sid, _ = create_study(store, PID)
    run_study(store, sid, local)
    front = store.pareto_points(sid, non_dominated_only=False)
    assert front and all(p["heldout"] for p in front)
    base = _fly(None, VALIDATION)  # the base files as they are: the baseline design
    from vtvl.study.tables import pareto_frame
    df = pareto_frame(store, sid, all_points=True)
    for p in front:
        h = p["heldout"]
        assert h["seeds"] == VALIDATION and h["baseline_design"] == {"position_kp_xy": 1.2}
        mine = _fly(p["design"]["position_kp_xy"], VALIDATION)
        row = df[df.task_id == p["task_id"]].iloc[0]
        for m in ("rms_position_error_m", "fuel_used_kg"):
            d = (mine[m] - base[m]).to_numpy()
            lo, hi = stats.t.interval(0.95, len(d) - 1, loc=d.mean(), scale=stats.sem(d))
            r = h["metrics"][m]
            assert r["heldout"] == pytest.approx(mine[m].mean(), rel=1e-12)
            assert r["baseline"] == pytest.approx(base[m].mean(), rel=1e-12)
            assert r["delta"] == pytest.approx(d.mean(), rel=1e-9, abs=1e-15)
            assert (r["delta_lo"], r["delta_hi"]) == (pytest.approx(lo, rel=1e-9), pytest.approx(hi, rel=1e-9))
            assert r["train"] == pytest.approx(p["objectives"][m], rel=1e-15)
            # the pareto table's columns are the stored figures
            assert row[f"train_{m}"] == r["train"] and row[f"heldout_{m}"] == r["heldout"]
            assert (row[f"heldout_delta_{m}"], row[f"heldout_delta_{m}_lo"], row[f"heldout_delta_{m}_hi"]) == \
                (r["delta"], r["delta_lo"], r["delta_hi"])
        assert h["stable"]["design"] == int(mine["stable"].sum()) and h["stable"]["of"] == len(VALIDATION)
        assert row["converged"] in (True, False) and row["convergence"]
    # the CLI prints them, the report compares them
    from vtvl.cli import main
    assert main(["study", "pareto", str(sid), "--db", str(db), "--all", "--csv", str(tmp_path / "p.csv")]) == 0
    csv = pd.read_csv(tmp_path / "p.csv")
    assert {"train_fuel_used_kg", "heldout_fuel_used_kg", "heldout_delta_fuel_used_kg_lo",
            "heldout_delta_fuel_used_kg_hi", "converged"} <= set(csv.columns)
    from vtvl.study.report import build_report
    html = build_report(store, sid, trajectories=False)
    assert "<table id='heldout'>" in html and "Training and held-out values" in html
    assert "id='export-verdict'" in html and "<table id='convergence'>" in html
    # one row per (optimum, objective), each saying where its 95 % interval of design - baseline lies
    import re
    table = html[html.index("<table id='heldout'>"):]
    table = table[:table.index("</table>")]
    words = re.findall(r"<td data-delta='([^']+)'>[^<]*</td><td>[^<]*</td><td class='k'>([^<]*)</td>", table)
    want = []
    for p in store.pareto_points(sid):
        for m, r in p["heldout"]["metrics"].items():
            lo, hi = r["delta_lo"], r["delta_hi"]
            known = lo is not None and hi is not None and np.isfinite(lo) and np.isfinite(hi)
            want.append((m, "n/a" if not known else "lower" if hi < 0 else "higher" if lo > 0
                         else "no clear difference"))
    assert sorted(words) == sorted(want) and len(want) >= 2
    # the held-out map: each optimum's open marker sits at its held-out means, the star at the baseline's
    names = [o["metric"] for o in PID["objectives"]]
    assert f"alt='held-out map {names[0]} vs {names[1]}'" in html
    from vtvl.study.design_map import design_map
    from vtvl.study.report import heldout_map_figure
    nd = store.pareto_points(sid)
    fig = heldout_map_figure(names, design_map(store, sid), nd, None, names[0], names[1])
    ax = fig.axes[0]
    drawn = sorted((float(c.lines[0].get_xdata()[0]), float(c.lines[0].get_ydata()[0])) for c in ax.containers)
    want = sorted((p["heldout"]["metrics"][names[0]]["heldout"], p["heldout"]["metrics"][names[1]]["heldout"])
                  for p in nd)
    assert np.allclose(drawn, want, rtol=1e-12, atol=0) and len(drawn) == len(nd)
    from matplotlib.collections import PathCollection
    star = [c for c in ax.collections if isinstance(c, PathCollection) and tuple(c.get_sizes()) == (160,)]
    assert len(star) == 1 and tuple(star[0].get_offsets()[0]) == pytest.approx(
        (base[names[0]].mean(), base[names[1]].mean()), rel=1e-12)
    import importlib.util
    spec = importlib.util.spec_from_file_location("study_figure", REPO / "tools" / "study_figure.py")
    tool = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tool)
    png = tmp_path / "map.png"
    assert tool.main(["--db", str(db), "--study", str(sid), "-o", str(png)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and not list(tmp_path.glob("*.tmp.png"))
    assert tool.main(["--db", str(db), "--study", str(sid), "--x", "nope", "-o", str(tmp_path / "x.png")]) == 2


def test_export_refused_for_a_design_not_better_on_heldout_seeds(tmp_path, local):
    db = tmp_path / "o.db"
    store = Store(db)
    sid, _ = create_study(store, OVERFIT)
    run_study(store, sid, local)
    (p,) = store.pareto_points(sid)
    # it did improve on its three training seeds ...
    assert p["objectives"]["f"] < 0 and abs(p["design"]["s"] - 1.0) > 0.01
    r = p["heldout"]["metrics"]["f"]
    assert len(p["heldout"]["seeds"]) == 20 and p["heldout"]["seeds"][0] == 1000
    # ... but not on twenty new ones
    assert r["p_better"] > 0.05
    out = tmp_path / "c.json"
    with pytest.raises(ExportRefused) as e:
        export_design(store, sid, controller_file=out)
    assert "not significantly better" in str(e.value) or "worse" in str(e.value)
    assert not out.exists()
    from vtvl.cli import main
    assert main(["study", "export", str(sid), "--db", str(db), "--controller", str(out)]) == 2
    assert not out.exists()
    assert main(["study", "export", str(sid), "--db", str(db), "--controller", str(out), "--force"]) == 0
    doc = json.loads(out.read_text())
    prov = json.loads(doc["provenance_note"])
    assert prov["forced"] is True and prov["export_verdict"]["export"] is False
    assert prov["heldout"]["metrics"]["f"]["delta"] == pytest.approx(r["delta"], rel=1e-12)
    assert prov["convergence_verdict"].startswith(("converged", "not converged"))
    assert "REFUSED" in doc["notes"]
    # --keep-baseline: the base files' controller, unmodified but for its notes, the refused optimum named
    kept = tmp_path / "kept.json"
    assert main(["study", "export", str(sid), "--db", str(db), "--controller", str(kept), "--keep-baseline"]) == 0
    doc = json.loads(kept.read_text())
    prov = json.loads(doc["provenance_note"])
    assert prov["baseline_kept"] is True and prov["forced"] is False and prov["export_verdict"]["export"] is False
    assert prov["design"] == p["design"] and prov["written_design"] == {"s": pytest.approx(1.0)}
    base = json.loads(default_path("controller").read_text())
    strip = lambda d: {k: v for k, v in d.items() if k not in ("name", "notes", "provenance_note")}  # noqa: E731
    assert strip(doc) == strip(base) and "BASELINE" in doc["notes"]
    assert main(["study", "export", str(sid), "--db", str(db), "--controller", str(kept), "--keep-baseline",
                 "--force"]) == 2


def test_export_allowed_for_a_design_better_on_heldout_seeds(tmp_path, local):
    store = Store(tmp_path / "r.db")
    sid, _ = create_study(store, rosenbrock(validation_seeds=[7, 8, 9]))
    run_study(store, sid, local)
    out = export_design(store, sid, controller_file=tmp_path / "c.json")
    assert out["verdict"]["export"] and out["verdict"]["better"] == ["f"]
    prov = json.loads(json.loads((tmp_path / "c.json").read_text())["provenance_note"])
    assert prov["forced"] is False and prov["export_verdict"]["export"] is True
    assert prov["heldout"]["seeds"] == [7, 8, 9] and prov["convergence"]["converged"] is True
