"""Dashboard benchmark: figures printed, never asserted.

    .venv/bin/python bench/ui_bench.py [--evaluations N] [--loads N]

The time from navigation to the first render of the design-map chart (the page's
``performance.mark('design-map-rendered')``, after Plotly has drawn it) for a study of
10,000 stored evaluations (5,000 designs on two seeds, filled through the store API),
in headless Debian chromium against a real uvicorn service on loopback: p50 and max of 5
loads, as a user's reloads (the browser's cache on: plotly.min.js and its compiled code come
from it after the first load; every load fetches the one /designs payload, revalidated) and
with the cache off (every load fetches and compiles the 4.8 MB plotly.min.js). The first load
also builds the payload on the service (the service then keeps it while the study is unchanged).
"""
from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(REPO / "tests" / "ui"), str(REPO / "tests" / "service"), str(REPO / "tests" / "e2e")]


def bench_design_map(evaluations: int = 10000, loads: int = 5, cache: bool = True) -> dict:
    from browser import make_driver, requested_urls
    from e2e_helpers import Cluster, wait_for
    from synthetic import fill_design_study
    from vtvl.study.store import Store
    with tempfile.TemporaryDirectory() as d:
        c = Cluster(Path(d), lcm_url=None)
        store = Store(c.db)
        sid = fill_design_study(store, evaluations)
        store.close()
        driver = None
        try:
            c.start_service()
            driver = make_driver()
            driver.execute_cdp_cmd("Network.enable", {})
            driver.execute_cdp_cmd("Network.setCacheDisabled", {"cacheDisabled": not cache})
            marks, payload_requests = [], []
            for _ in range(loads):
                driver.get("about:blank")
                driver.get_log("performance")
                driver.get(f"{c.url}/ui#/studies/{sid}")
                ms = wait_for(lambda: driver.execute_script(
                    "const m = performance.getEntriesByName('design-map-rendered'); "
                    "return m.length ? m[0].startTime : null"), 120, 0.02, "the design map's first render")
                points = int(driver.execute_script("return document.getElementById('design-map').dataset.points"))
                marks.append(ms / 1000.0)
                payload_requests.append(sum("/designs" in u for u in requested_urls(driver.get_log("performance"))))
        finally:
            if driver is not None:
                driver.quit()
            c.close()
    out = {"evaluations": evaluations, "designs": points, "loads": loads, "cache": cache, "p50_s": statistics.median(marks),
           "max_s": max(marks), "first_s": marks[0], "marks_s": marks, "designs_requests_per_load": payload_requests}
    print(f"dashboard: first render of the design map, {evaluations} evaluations ({points} designs), "
          f"{loads} headless loads, browser cache {'on' if cache else 'off'}: p50 {out['p50_s'] * 1e3:.0f} ms, max {out['max_s'] * 1e3:.0f} ms "
          f"(first, payload built: {out['first_s'] * 1e3:.0f} ms); /designs requests per load: {payload_requests}")
    return out


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--evaluations", type=int, default=10000)
    p.add_argument("--loads", type=int, default=5)
    a = p.parse_args()
    t0 = time.perf_counter()
    bench_design_map(a.evaluations, a.loads, cache=True)
    bench_design_map(a.evaluations, a.loads, cache=False)
    print(f"({time.perf_counter() - t0:.1f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
