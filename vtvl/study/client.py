"""The service's client: `vtvl study submit | status | watch | report` over REST.

    vtvl study submit STUDY.json --url URL [--token T]      prints the id
    vtvl study status [ID] --url URL [--token T]            one study, or the token's list
    vtvl study watch ID --url URL [--token T]               live progress bar from SSE
    vtvl study report ID -o FILE --url URL [--token T]      the HTML report
    vtvl study report ID -o FILE --db FILE                  the same, built from a local store

The token may also come from ``VTVL_TOKEN``, the URL from ``VTVL_URL``.
:func:`iter_events` is the SSE reader: it reconnects with ``Last-Event-ID``
after a dropped connection (a service restart), so no event is missed or
repeated.
"""
from __future__ import annotations

import json
import math
import os
import sys
import time
from pathlib import Path
from typing import Iterator, Optional


class ClientError(RuntimeError):
    pass


def _headers(token: Optional[str]) -> dict:
    return {"Authorization": f"Bearer {token}"} if token else {}


def _check(r) -> None:
    if r.status_code >= 400:
        try:
            detail = r.json().get("detail")
        except Exception:  # noqa: BLE001
            detail = r.text
        if isinstance(detail, list) and detail and isinstance(detail[0], dict):
            detail = "; ".join(f"{d.get('path') or '.'.join(map(str, d.get('loc', [])))}: {d.get('msg')}"
                               for d in detail)
        raise ClientError(f"HTTP {r.status_code}: {detail}")


def submit(url: str, study: dict, token: Optional[str] = None) -> dict:
    import httpx
    r = httpx.post(f"{url}/v1/studies", json=study, headers=_headers(token), timeout=60)
    _check(r)
    return r.json()


def get_study(url: str, study_id: int, token: Optional[str] = None) -> dict:
    import httpx
    r = httpx.get(f"{url}/v1/studies/{study_id}", headers=_headers(token), timeout=30)
    _check(r)
    return r.json()


def parse_sse(lines: Iterator[str]) -> Iterator[dict]:
    """SSE fields to events: {'id': int|None, 'event': str, 'data': parsed JSON or text}."""
    ev: dict = {"id": None, "event": "message", "data": []}
    for line in lines:
        if line == "":
            if ev["data"]:
                text = "\n".join(ev["data"])
                try:
                    data = json.loads(text)
                except ValueError:
                    data = text
                yield {"id": ev["id"], "event": ev["event"], "data": data}
            ev = {"id": None, "event": "message", "data": []}
            continue
        if line.startswith(":"):
            continue
        field, _, value = line.partition(":")
        value = value[1:] if value.startswith(" ") else value
        if field == "data":
            ev["data"].append(value)
        elif field == "event":
            ev["event"] = value
        elif field == "id":
            ev["id"] = int(value) if value.isdigit() else None


TERMINAL = ("study_done", "study_cancelled")


def iter_events(url: str, study_id: int, token: Optional[str] = None, last_event_id: int = 0,
                reconnect_s: float = 0.5, give_up_s: float = 120.0, on_reconnect=None) -> Iterator[dict]:
    """The study's SSE events until its terminal event, reconnecting with Last-Event-ID when dropped."""
    import httpx
    last = int(last_event_id)
    down_since = None
    while True:
        headers = _headers(token)
        if last:
            headers["Last-Event-ID"] = str(last)
        try:
            with httpx.stream("GET", f"{url}/v1/studies/{study_id}/events", headers=headers,
                              timeout=httpx.Timeout(30.0, read=60.0)) as r:
                if r.status_code >= 400:
                    r.read()
                    _check(r)
                down_since = None
                ended = False
                for ev in parse_sse(r.iter_lines()):
                    if ev["id"] is not None:
                        last = ev["id"]
                    yield ev
                    if ev["event"] in TERMINAL:
                        return
                ended = True
            if ended:  # the server closed a finished study's stream without a terminal event after `last`
                return
        except (httpx.TransportError, httpx.RemoteProtocolError):
            now = time.monotonic()
            down_since = down_since or now
            if now - down_since > give_up_s:
                raise ClientError(f"{url}: unreachable for {give_up_s:.0f} s") from None
            if on_reconnect is not None:
                on_reconnect(last)
            time.sleep(reconnect_s)


# ---------------------------------------------------------------------------------------------- commands

def _conn(args) -> tuple[str, Optional[str]]:
    url = (args.url or os.environ.get("VTVL_URL") or "").rstrip("/")
    if not url:
        raise ClientError("give --url (or VTVL_URL)")
    return url, args.token or os.environ.get("VTVL_TOKEN")


def cmd_submit(args) -> int:
    from vtvl.schemas import loads_document
    url, token = _conn(args)
    doc = loads_document(Path(args.study).read_text())
    out = submit(url, doc, token)
    print(f"study {out['id']} ({out['name']}): {out['state']}, {out['tasks']} tasks"
          + (" - already submitted" if out["existing"] else ""), file=sys.stderr)
    print(out["id"])
    return 0


def _print_study(s: dict) -> None:
    p = s["progress"]
    print(f"study {s['id']} {s['name']}: {s['state']}  tasks {s['tasks']}  "
          f"{p['fraction'] * 100:.0f}%  {p['evaluations_stored']} evaluations stored")
    for b in s["best"]:
        print(f"  best {b['metric']}: {b['value']:.6g} (task {b['task_id']}: "
              + ", ".join(f"{k}={v:.5g}" for k, v in b["design"].items() if v is not None) + ")")
    for e in s["errors"]:
        print(f"  task {e['task_id']} {e['state']}: {e['error'].splitlines()[0]}")


def cmd_status_remote(args) -> int:
    import httpx
    url, token = _conn(args)
    if args.study_id is not None:
        _print_study(get_study(url, args.study_id, token))
        return 0
    r = httpx.get(f"{url}/v1/studies", params={"limit": 200}, headers=_headers(token), timeout=30)
    _check(r)
    for s in r.json()["items"]:
        t = s["tasks"]
        print(f"  {s['id']:>4}  {s['name']:<32} {s['state']:<9} {t['complete']}/{sum(t.values())} tasks")
    return 0


def cmd_watch(args) -> int:
    url, token = _conn(args)
    width = 30
    tasks: dict[int, tuple[int, int]] = {}
    total = sum(get_study(url, args.study_id, token)["tasks"].values())
    ended = 0
    best = None
    state = None
    for ev in iter_events(url, args.study_id, token, args.last_event_id or 0):
        d = ev["data"] if isinstance(ev["data"], dict) else {}
        kind = ev["event"]
        if kind in ("iteration", "progress"):
            tasks[d.get("task_id")] = (d.get("evaluations_done") or 0, d.get("evaluations_total") or 1)
            b = d.get("best_objective")
            if isinstance(b, (int, float)) and math.isfinite(b):
                best = b
        elif kind in ("task_done", "task_failed"):
            ended += 1
            tasks.pop(d.get("task_id"), None)
        elif kind in TERMINAL:
            state = d.get("state")
        frac = (ended + sum(min(1.0, a / max(1, b)) for a, b in tasks.values())) / max(1, total)
        filled = int(width * min(1.0, frac))
        sys.stderr.write(f"\r  [{'#' * filled}{'.' * (width - filled)}] {ended}/{total} tasks  "
                         f"{len(tasks)} running  last {kind:<12} best {best if best is None else f'{best:.5g}'}   ")
        sys.stderr.flush()
    sys.stderr.write("\n")
    s = get_study(url, args.study_id, token)
    _print_study(s)
    return 0 if (state or s["state"]) == "complete" else 1


def cmd_report(args) -> int:
    if getattr(args, "db", None):  # a local store: the same report, built here
        from vtvl.study.report import build_report
        from vtvl.study.store import Store
        if not Path(args.db).is_file():
            print(f"vtvl: error: {args.db}: no such store", file=sys.stderr)
            return 2
        store = Store(args.db)
        try:
            store.get_study(args.study_id)
        except KeyError:
            print(f"vtvl: error: {args.db}: no study {args.study_id}", file=sys.stderr)
            return 2
        text = build_report(store, args.study_id)
    else:
        import httpx
        url, token = _conn(args)
        r = httpx.get(f"{url}/v1/studies/{args.study_id}/report", headers=_headers(token), timeout=600)
        _check(r)
        text = r.text
    out = Path(args.output)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_suffix(out.suffix + ".tmp")
    tmp.write_text(text)
    tmp.replace(out)
    print(f"  report: {out}")
    return 0


def add_connection(p) -> None:
    p.add_argument("--url", default=None, help="service URL, e.g. http://127.0.0.1:8720 (or VTVL_URL)")
    p.add_argument("--token", default=None, help="API token (or VTVL_TOKEN)")


def register(sub) -> None:
    """Add submit / watch / report to `vtvl study` (status is shared with the local --db form)."""
    p = sub.add_parser("submit", help="submit a study file to a service")
    p.add_argument("study", help="study JSON")
    add_connection(p)
    p.set_defaults(func=cmd_submit)

    p = sub.add_parser("watch", help="follow a study's progress (SSE) until it ends")
    p.add_argument("study_id", type=int)
    p.add_argument("--last-event-id", type=int, default=None, help="resume after this event")
    add_connection(p)
    p.set_defaults(func=cmd_watch)

    p = sub.add_parser("report", help="a study's HTML report, from a service (--url) or a local store (--db)")
    p.add_argument("study_id", type=int)
    p.add_argument("-o", "--output", required=True, help="HTML file to write")
    p.add_argument("--db", default=None, help="build it from this local SQLite store instead of a service")
    add_connection(p)
    p.set_defaults(func=cmd_report)
