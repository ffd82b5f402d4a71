"""LCM progress -> SSE: one LCM subscription for the whole service, fanned out to per-study queues.

The LCM thread hands each message to the event loop (``call_soon_threadsafe``);
every SSE client of that study gets it on its own bounded queue. A slow
client whose queue is full loses the oldest live copy, not the event: the
newest copy always gets in, and the SSE stream fills any gap from the store
(``study_events``, page by page) before it sends a relayed message, and
reads the store on a timer too, so a burst, multicast loss, a late
connection or a service restart lose nothing.
"""
from __future__ import annotations

import asyncio
import time
from typing import Optional


class Relay:
    def __init__(self, url: Optional[str]):
        self.url = url
        self.loop: Optional[asyncio.AbstractEventLoop] = None
        self.subscriber = None
        self.queues: dict[int, set[asyncio.Queue]] = {}
        self.relayed = 0
        self.dropped = 0

    def start(self, loop: asyncio.AbstractEventLoop) -> None:
        self.loop = loop
        if self.url:
            from vtvl.progress_lcm import Subscriber
            self.subscriber = Subscriber(self.url, self._from_lcm_thread)
            self.subscriber.start()

    def stop(self) -> None:
        if self.subscriber is not None:
            self.subscriber.stop()
            self.subscriber = None

    @property
    def live(self) -> bool:
        return self.subscriber is not None

    def _from_lcm_thread(self, ev: dict) -> None:
        ev["received_utime"] = int(time.time() * 1e6)
        loop = self.loop
        if loop is not None and not loop.is_closed():
            try:
                loop.call_soon_threadsafe(self._dispatch, ev)
            except RuntimeError:  # the loop is shutting down
                pass

    def _dispatch(self, ev: dict) -> None:
        for q in list(self.queues.get(int(ev["study_id"]), ())):
            if q.full():  # drop the oldest live copy, never the newest: it wakes the stream's gap fill
                try:
                    q.get_nowait()
                    self.dropped += 1
                except asyncio.QueueEmpty:
                    pass
            q.put_nowait(ev)
            self.relayed += 1

    def subscribe(self, study_id: int) -> asyncio.Queue:
        q: asyncio.Queue = asyncio.Queue(maxsize=1000)
        self.queues.setdefault(int(study_id), set()).add(q)
        return q

    def unsubscribe(self, study_id: int, q: asyncio.Queue) -> None:
        qs = self.queues.get(int(study_id))
        if qs is not None:
            qs.discard(q)
            if not qs:
                self.queues.pop(int(study_id), None)

    @property
    def clients(self) -> int:
        """Open event streams."""
        return sum(len(q) for q in self.queues.values())

    def notify(self, ev: dict) -> None:
        """An event the service itself stored (a cancel): wake that study's clients now (any thread)."""
        loop = self.loop
        if loop is None or loop.is_closed():
            return
        try:
            running = asyncio.get_running_loop()
        except RuntimeError:
            running = None
        if running is loop:
            self._dispatch(ev)
        else:
            try:
                loop.call_soon_threadsafe(self._dispatch, ev)
            except RuntimeError:  # the loop is shutting down
                pass
