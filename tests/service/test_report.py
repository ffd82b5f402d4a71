"""The HTML report of a closed-loop study: the best point per objective is flown and drawn inline."""
import base64
import json
import re
from html.parser import HTMLParser

from vtvl.study.model import load_study
from vtvl.study.report import build_report
from vtvl.study.plan import create_study
from vtvl.study.store import Store

from service_helpers import REPO


class _Imgs(HTMLParser):
    def __init__(self):
        super().__init__()
        self.imgs = {}

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "img":
            self.imgs[a["alt"]] = a["src"]


def test_report_flies_the_best_point_per_objective(tmp_path):
    doc = json.loads((REPO / "jobs" / "studies" / "paper-weights.json").read_text())
    doc["base"]["duration_s"] = 3.0  # a short flight is enough to draw
    doc["pareto"] = {"weighted_sum": {"weights": [[1, 0.2], [0.2, 1]]}, "select_weights": [1, 1]}  # two tasks
    rs = load_study(doc, base_dir=REPO / "jobs" / "studies")
    store = Store(tmp_path / "s.db")
    sid, _ = create_study(store, rs)
    t1, t2 = store.tasks(sid)[:2]
    x0 = rs.initial_values()
    # two non-dominated points: task 1 best in fuel, task 2 best in landing error
    store.add_pareto_point(sid, t1["task_id"], x0, {"fuel_used_kg": 0.10, "landing_error_xy_m": 0.2}, {}, {}, True)
    store.add_pareto_point(sid, t2["task_id"], {k: 1.2 * v for k, v in x0.items()},
                           {"fuel_used_kg": 0.12, "landing_error_xy_m": 0.1}, {}, {}, True)
    html = build_report(store, sid)
    p = _Imgs()
    p.feed(html)
    for tid in (t1["task_id"], t2["task_id"]):
        src = p.imgs[f"trajectory of task {tid}"]
        png = base64.b64decode(src.split(",", 1)[1])
        assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20000
    assert f"best fuel_used_kg = 0.1: task {t1['task_id']}" in html
    assert f"best landing_error_xy_m = 0.1: task {t2['task_id']}" in html
    assert any(k.startswith("Pareto front") for k in p.imgs)
    assert re.search(r"<tr id='point-%d'" % t1["task_id"], html) and "w_position_xy" in html


def test_cli_report_from_a_local_store(tmp_path, capsys):
    from vtvl.cli import main
    doc = json.loads((REPO / "jobs" / "studies" / "paper-weights.json").read_text())
    rs = load_study(doc, base_dir=REPO / "jobs" / "studies")
    store = Store(tmp_path / "s.db")
    sid, _ = create_study(store, rs)
    t1 = store.tasks(sid)[0]
    store.add_pareto_point(sid, t1["task_id"], rs.initial_values(),
                           {"fuel_used_kg": 0.10, "landing_error_xy_m": 0.2}, {}, {}, True)
    out = tmp_path / "r" / "report.html"
    assert main(["study", "report", str(sid), "--db", str(tmp_path / "s.db"), "-o", str(out)]) == 0
    text = out.read_text()
    assert "<tr id='point-%d'" % t1["task_id"] in text and "Pareto front" in text
    assert not list(out.parent.glob("*.tmp"))
    # a missing store or study: exit 2 with the file named, nothing written
    assert main(["study", "report", str(sid), "--db", str(tmp_path / "none.db"), "-o", str(tmp_path / "x.html")]) == 2
    assert main(["study", "report", "99", "--db", str(tmp_path / "s.db"), "-o", str(tmp_path / "y.html")]) == 2
    err = capsys.readouterr().err
    assert "none.db: no such store" in err and "no study 99" in err
    assert not (tmp_path / "x.html").exists() and not (tmp_path / "y.html").exists()
