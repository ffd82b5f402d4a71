"""Headless Debian chromium under Selenium for the dashboard tests and the bench: the driver named
explicitly (/usr/bin/chromedriver) and Selenium Manager off, so nothing is ever downloaded; the browser
told to resolve no host but loopback and to make no background requests of its own; its console and
network logs kept for the checks of :func:`console_errors` and :func:`foreign_requests`."""
from __future__ import annotations

import json
import os
from pathlib import Path

CHROMIUM = "/usr/bin/chromium"
CHROMEDRIVER = "/usr/bin/chromedriver"
FLAGS = ["--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--no-first-run",
         "--no-default-browser-check", "--disable-background-networking", "--disable-component-update",
         "--disable-sync", "--disable-extensions", "--disable-default-apps", "--metrics-recording-only",
         "--disable-features=MediaRouter,OptimizationHints,Translate", "--window-size=1400,1000",
         # no name resolves but loopback's: a request to another host fails here instead of leaving
         "--host-resolver-rules=MAP * ~NOTFOUND , EXCLUDE localhost , EXCLUDE 127.0.0.1"]


def chromium_missing() -> str | None:
    for p in (CHROMIUM, CHROMEDRIVER):
        if not (os.path.exists(p) and os.access(p, os.X_OK)):
            return f"{p} is missing: tools/install-deps.sh installs Debian's chromium and chromium-driver"
    return None


def make_driver(download_dir: Path | None = None):
    os.environ["SE_OFFLINE"] = "true"  # Selenium Manager, should anything call it, must not fetch
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service
    missing = chromium_missing()
    if missing:
        raise RuntimeError(missing)
    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for f in FLAGS:
        opts.add_argument(f)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL", "performance": "ALL"})
    if download_dir is not None:
        opts.add_experimental_option("prefs", {"download.default_directory": str(download_dir),
                                               "download.prompt_for_download": False})
    driver = webdriver.Chrome(service=Service(executable_path=CHROMEDRIVER), options=opts)
    driver.download_dir = str(download_dir) if download_dir is not None else None
    if download_dir is not None:
        driver.execute_cdp_cmd("Browser.setDownloadBehavior", {"behavior": "allow",
                                                               "downloadPath": str(download_dir)})
    return driver


def console_errors(entries: list[dict]) -> list[str]:
    return [e["message"] for e in entries if e.get("level") == "SEVERE"]


def requested_urls(entries: list[dict]) -> list[str]:
    """The URLs of every request the page made (performance log: Network.requestWillBeSent)."""
    out = []
    for e in entries:
        m = json.loads(e["message"])["message"]
        if m.get("method") == "Network.requestWillBeSent":
            out.append(m["params"]["request"]["url"])
    return out


def foreign_requests(urls: list[str], base: str) -> list[str]:
    return [u for u in urls if not (u.startswith(base + "/") or u.startswith(("data:", "blob:" + base)))]
