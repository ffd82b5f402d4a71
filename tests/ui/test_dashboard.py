"""The dashboard (GET /ui) in a real browser: Debian's headless chromium driven by Selenium against a real
uvicorn service and real `vtvl worker` processes on loopback, with API tokens configured.

One service and one browser for the module; every test ends by checking the browser's console (no
error) and its network log (no request to any host but the service). Screenshots of the studies list
and of a running study go to build/ui-screenshots/.
"""
from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import httpx
import pytest

HERE = Path(__file__).resolve().parent
sys.path[:0] = [str(HERE), str(HERE.parent / "e2e"), str(HERE.parent / "service")]

from browser import console_errors, foreign_requests, make_driver, requested_urls  # noqa: E402
from e2e_helpers import REPO, Cluster, wait_for  # noqa: E402
from service_helpers import TINY_FLOWN, study  # noqa: E402

SHOTS = REPO / "build" / "ui-screenshots"
ALICE_TOKEN, READER_TOKEN = "alice-token-0123456789", "reader-token-012345678"
TOKENS = [{"name": "alice", "scope": "submit", "token": ALICE_TOKEN},
          {"name": "reader", "scope": "read", "token": READER_TOKEN}]
ALICE = {"Authorization": f"Bearer {ALICE_TOKEN}"}
FLOWN = TINY_FLOWN  # a closed-loop study a worker runs in seconds: 4 s flights of scenario I


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    c = Cluster(tmp_path_factory.mktemp("ui"), lcm_url=None)
    c.start_service(config={"sse_poll_s": 0.2}, tokens=TOKENS)
    yield c
    c.close()


@pytest.fixture(scope="module")
def driver(tmp_path_factory):
    d = make_driver(tmp_path_factory.mktemp("downloads"))
    d.set_script_timeout(60)
    yield d
    d.quit()


@pytest.fixture
def browser(driver, cluster):
    """The module's browser, its logs emptied; afterwards: no console error, no foreign request."""
    driver.get_log("browser")
    driver.get_log("performance")
    log = {"expected_errors": [], "urls": []}
    yield driver, log
    errors = [e for e in console_errors(driver.get_log("browser"))
              if not any(x in e for x in log["expected_errors"])]
    assert errors == [], errors
    urls = log["urls"] + requested_urls(driver.get_log("performance"))
    assert urls, "the performance log holds the page's requests"
    assert foreign_requests(urls, cluster.url) == []


def submit(cluster, doc) -> int:
    r = httpx.post(f"{cluster.url}/v1/studies", json=doc, headers=ALICE, timeout=30)
    assert r.status_code in (200, 201), r.text
    return r.json()["id"]


def sign_in(driver, cluster, token: str, hash_: str = "#/") -> None:
    from selenium.webdriver.common.by import By
    driver.get(f"{cluster.url}/ui/static/style.css")  # the service's origin, no page: forget the last token
    driver.execute_script("sessionStorage.clear()")
    driver.get(f"{cluster.url}/ui{hash_}")
    box = wait_for(lambda: _visible(driver, "token-input"), 30, what="the token form")
    box.send_keys(token)
    driver.find_element(By.ID, "token-submit").click()
    wait_for(lambda: driver.find_element(By.ID, "token-form").get_attribute("hidden") is not None, 30,
             what="the token accepted")
    assert driver.execute_script("return sessionStorage.getItem('vtvl-token')") == token
    assert driver.execute_script("return localStorage.length") == 0


def _visible(driver, id_):
    from selenium.webdriver.common.by import By
    els = driver.find_elements(By.ID, id_)
    return els[0] if els and els[0].is_displayed() else None


def _text(driver, css) -> str:
    """The rendered text of the first element `css` selects ('' if none), read in one script: the page may
    replace the element at any time."""
    return driver.execute_script("const e = document.querySelector(arguments[0]); return e ? e.innerText : ''", css)


def test_the_studies_list_shows_a_submitted_study(browser, cluster):
    from selenium.webdriver.common.by import By
    driver, _ = browser
    sid = submit(cluster, study("listed", divisions=2))
    sign_in(driver, cluster, ALICE_TOKEN)
    row = wait_for(lambda: driver.find_elements(By.CSS_SELECTOR, f"#studies tr[data-study-id='{sid}']"), 30,
                   what="the study's row")[0]
    cells = [td.text for td in row.find_elements(By.TAG_NAME, "td")]
    assert cells[0] == str(sid) and cells[1] == "listed" and cells[2] == "pending" and cells[3] == "alice"
    assert cells[4] == "f1, f2" and "0/3 tasks" in cells[5]
    assert "time left" not in driver.find_element(By.ID, "studies").text  # no cost model in this build
    SHOTS.mkdir(parents=True, exist_ok=True)
    driver.save_screenshot(str(SHOTS / "studies.png"))
    # the state filter is the service's: no study is complete yet
    driver.get(f"{cluster.url}/ui#/?state=complete")
    wait_for(lambda: driver.find_elements(By.ID, "no-studies"), 30, what="the empty filtered list")
    assert httpx.post(f"{cluster.url}/v1/studies/{sid}/cancel", headers=ALICE).status_code == 200


def test_a_running_study_updates_from_sse_and_cancel_from_the_page_ends_it(browser, cluster, tmp_path):
    from selenium.webdriver.common.by import By
    driver, log = browser
    sid = submit(cluster, study("live", divisions=3))
    sign_in(driver, cluster, ALICE_TOKEN, f"#/studies/{sid}")
    wait_for(lambda: driver.find_elements(By.CSS_SELECTOR, "#task-table tbody tr"), 30, what="the task table")
    # count the DOM updates of the task table, the Pareto charts and the design map from here on
    driver.execute_script("""
        window.__mut = {tasks: 0, pareto: 0, map: 0};
        const watch = (sel, k) => new MutationObserver(() => window.__mut[k]++).observe(
            document.querySelector(sel), {childList: true, subtree: true, characterData: true, attributes: true});
        watch('#task-table tbody', 'tasks'); watch('#pareto-charts', 'pareto'); watch('#design-map', 'map');""")
    before = driver.execute_script("return {...window.vtvlUi.counters}")
    worker = cluster.start_worker("ui-w1", env={"VTVL_STUDY_ANALYTIC_SLEEP_S": "0.03"}, lease_s=10)
    mut = lambda: driver.execute_script("return window.__mut")  # noqa: E731
    now = lambda: driver.execute_script("return {...window.vtvlUi.counters}")  # noqa: E731
    # the DOM changes, and the page's own count of the Pareto redraws it made on events (a DOM mutation
    # alone may be Plotly finishing the first draw on a loaded machine)
    wait_for(lambda: mut()["tasks"] >= 5 and mut()["pareto"] >= 1 and mut()["map"] >= 1
             and now()["paretoUpdates"] > before["paretoUpdates"], 120,
             what="task table, Pareto chart and design map updates from the event stream")
    assert "running" in _text(driver, "#task-table tbody")
    SHOTS.mkdir(parents=True, exist_ok=True)
    size = driver.get_window_size()
    driver.set_window_size(1400, 1900)
    time.sleep(0.5)  # the responsive charts re-lay out
    driver.save_screenshot(str(SHOTS / "study-running.png"))
    driver.set_window_size(size["width"], size["height"])
    after = driver.execute_script("return {...window.vtvlUi.counters}")
    assert after["events"] > before["events"] and after["paretoUpdates"] > before["paretoUpdates"]
    # the updates came from the event stream: one stream; the task list read once, then once a task end
    perf = requested_urls(driver.get_log("performance"))
    log["urls"] += perf
    assert sum("/events" in u for u in perf) <= 2, perf
    ended = httpx.get(f"{cluster.url}/v1/studies/{sid}", headers=ALICE).json()["progress"]["tasks_ended"]
    assert sum(u.endswith(f"/v1/studies/{sid}/tasks") for u in perf) <= 1 + ended, perf
    # cancel from the page
    driver.find_element(By.ID, "cancel").click()
    wait_for(lambda: _text(driver, "#study-state") == "cancelled", 30, what="the page to say cancelled")
    wait_for(lambda: httpx.get(f"{cluster.url}/v1/studies/{sid}", headers=ALICE).json()["tasks"]["running"] == 0,
             60, what="the running task to end")
    assert httpx.get(f"{cluster.url}/v1/studies/{sid}", headers=ALICE).json()["state"] == "cancelled"
    wait_for(lambda: "running" not in _text(driver, "#task-table tbody"), 30, what="the task table to end")
    assert not driver.find_elements(By.ID, "cancel")
    worker.term()
    # downloads: the bytes of the REST routes
    for button, route, name in [("download-csv", "pareto.csv", f"study-{sid}-pareto.csv"),
                                ("download-parquet", "pareto.parquet", f"study-{sid}-pareto.parquet"),
                                ("download-json", "pareto.json", f"study-{sid}-pareto.json"),
                                ("download-report", "report", f"study-{sid}-report.html")]:
        rest = httpx.get(f"{cluster.url}/v1/studies/{sid}/{route}", headers=ALICE, timeout=60).content
        driver.find_element(By.ID, button).click()
        path = wait_for(lambda: _downloaded(driver, name), 60, what=f"the download of {name}")
        assert path.read_bytes() == rest, name


def _downloaded(driver, name):
    p = Path(driver.download_dir) / name
    return p if p.is_file() and not (p.parent / (name + ".crdownload")).exists() and p.stat().st_size else None


def test_hover_and_select_show_a_designs_variables_and_its_flight(browser, cluster):
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By
    driver, _ = browser
    sid = submit(cluster, FLOWN)
    worker = cluster.start_worker("ui-w2", lease_s=30)
    wait_for(lambda: httpx.get(f"{cluster.url}/v1/studies/{sid}", headers=ALICE).json()["state"] == "complete",
             180, every_s=0.5, what="the flown study to finish")
    d = httpx.get(f"{cluster.url}/v1/studies/{sid}/designs", headers=ALICE).json()
    sign_in(driver, cluster, ALICE_TOKEN, f"#/studies/{sid}")
    wait_for(lambda: driver.find_elements(By.CSS_SELECTOR, "#design-map[data-rendered] g.trace path.point"), 30,
             what="the design map")
    assert driver.find_element(By.ID, "design-map").get_attribute("data-points") == str(d["count"])
    # the ringed (non-dominated) trace is the last; point at one of its designs
    pts = driver.find_elements(By.CSS_SELECTOR, "#design-map g.trace.scatter:last-of-type path.point")
    assert pts
    ActionChains(driver).move_to_element(pts[0]).perform()
    key = wait_for(lambda: _text(driver, "#hover-panel h3").removeprefix("design ").strip() or None, 30,
                   what="the hover panel")
    k = d["columns"]["key"].index(key)
    cell = driver.find_element(By.CSS_SELECTOR, "#hover-panel td[data-variable='w_position_xy']")
    assert float(cell.text) == pytest.approx(d["columns"]["design"]["w_position_xy"][k], rel=1e-5)
    seeds_text = _text(driver, "#hover-panel table.seed-metrics")
    assert "seed 0" in seeds_text and "seed 1" in seeds_text and "rms_position_error_m" in seeds_text
    ActionChains(driver).move_to_element(pts[0]).click().perform()
    panel = wait_for(lambda: _visible(driver, "design-panel"), 30, what="the selected design's panel")
    assert panel.get_attribute("data-design-key") == key
    assert "heldout" not in [e.get_attribute("id") for e in panel.find_elements(By.TAG_NAME, "table")]
    wait_for(lambda: driver.find_elements(By.CSS_SELECTOR, "#flight-chart[data-rendered] g.trace"), 120,
             what="the flight chart (flown by the worker)")
    job = httpx.post(f"{cluster.url}/v1/studies/{sid}/designs/{key}/flight", headers=ALICE).json()
    assert job["state"] == "complete"
    assert f"rms_position_error_m {job['result']['metrics']['rms_position_error_m']:.6g}"[:28] in \
        _text(driver, "#flight-status")
    worker.term()


def test_a_read_only_token_sees_no_cancel_button_and_gets_403(browser, cluster):
    from selenium.webdriver.common.by import By
    from vtvl.study.plan import create_study
    from vtvl.study.store import Store
    driver, log = browser
    store = Store(cluster.db)
    sid, _ = create_study(store, study("readers", divisions=1))
    with store.transaction() as c:
        c.execute("UPDATE studies SET owner = 'reader' WHERE study_id = ?", (sid,))
    sign_in(driver, cluster, READER_TOKEN, f"#/studies/{sid}")
    wait_for(lambda: driver.find_elements(By.ID, "download-csv"), 30, what="the study page")
    assert _text(driver, "#who") == "reader (read)"
    assert not driver.find_elements(By.ID, "cancel")
    log["expected_errors"].append("403")  # the refused request below, as the browser's console reports it
    status = driver.execute_async_script(
        "const done = arguments[1]; window.vtvlUi.cancel(arguments[0]).then((r) => done(r.status));", sid)
    assert status == 403
    assert "403" in _text(driver, "#message") and "read-only" in _text(driver, "#message")
    assert httpx.get(f"{cluster.url}/v1/studies/{sid}", headers=ALICE).status_code == 404  # alice's view: none
    store.close()


def test_a_design_map_of_10000_evaluations_arrives_as_one_payload(browser, cluster):
    """5,000 designs on two seeds (filled through the store API): one /designs request, every design drawn."""
    from selenium.webdriver.common.by import By
    from synthetic import fill_design_study
    from vtvl.study.store import Store
    driver, log = browser
    store = Store(cluster.db)
    sid = fill_design_study(store, 10000, owner="alice")
    store.close()
    sign_in(driver, cluster, ALICE_TOKEN, f"#/studies/{sid}")
    wait_for(lambda: driver.find_elements(By.CSS_SELECTOR, "#design-map[data-rendered]"), 120,
             what="the design map")
    assert driver.find_element(By.ID, "design-map").get_attribute("data-points") == "5000"
    drawn = driver.execute_script("return document.querySelectorAll('#design-map g.trace path.point').length")
    nd = httpx.get(f"{cluster.url}/v1/studies/{sid}/designs", headers=ALICE, timeout=60).json()
    ringed = sum(f and not dom for f, dom in zip(nd["columns"]["feasible"], nd["columns"]["dominated"]))
    assert drawn == 5000 + ringed
    assert driver.execute_script("return performance.getEntriesByName('design-map-rendered').length") == 1
    urls = requested_urls(driver.get_log("performance"))
    log["urls"] += urls
    assert sum(f"/v1/studies/{sid}/designs" in u for u in urls) == 1, urls
    # a reload with the token stored: the page starts the study's reads beside /v1/me (api.js prefetch)
    # and shows the study from them: still one request of each, the same map
    driver.refresh()
    wait_for(lambda: driver.execute_script("return performance.getEntriesByName('design-map-rendered').length"),
             120, what="the design map after the reload")
    assert driver.find_element(By.ID, "design-map").get_attribute("data-points") == "5000"
    urls = requested_urls(driver.get_log("performance"))
    log["urls"] += urls
    for route in ("designs", "tasks", "pareto.json?all=true"):
        assert sum(u.endswith(f"/v1/studies/{sid}/{route}") for u in urls) == 1, (route, urls)
    assert sum(u.endswith(f"/v1/studies/{sid}") for u in urls) == 1, urls
