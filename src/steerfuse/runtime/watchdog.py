"""The car's safety watchdog: why the car must be stopped now, independent of inference.

Transport-free and thread-safe: sensor callbacks report arrivals, the inference thread reports
when a prediction starts and ends and what it gave, and a separate timer asks `check(now)`
for a reason to stop. Nothing here waits on inference, so a stalled or slow prediction
cannot delay the stop it causes.

Causes, each with its own counter: silence on the scans (or on the events, where the model
needs them) longer than `timeout_s`; one inference running longer than `max_inference_s`;
a non-finite prediction (until a finite one); no steering command made for longer than
`timeout_s` while the sensors are live (a catch-all: scans dropped as faulty, a worker stuck
decoding). Times are integer nanoseconds of one monotonic clock.
"""

from __future__ import annotations

import threading
from collections import Counter

CAUSES = ("scan_silence", "camera_silence", "slow_inference", "nonfinite_prediction", "no_command")


class Watchdog:
    """Arrivals and inference progress in, `check(now_ns)` -> (cause, reason) or None out."""

    def __init__(self, *, timeout_s: float, max_inference_s: float, need_events: bool) -> None:
        if timeout_s <= 0 or max_inference_s <= 0:
            raise ValueError("timeout_s and max_inference_s must be positive")
        self.timeout_ns = round(timeout_s * 1e9)
        self.max_inference_ns = round(max_inference_s * 1e9)
        self.need_events = need_events
        self._lock = threading.Lock()
        self._last_scan: int | None = None
        self._last_events: int | None = None
        self._busy_since: int | None = None
        self._last_command: int | None = None  # a steering command made (or the arming)
        self._nonfinite = False
        self.stalls: Counter[str] = Counter()  # how often each cause started a stall
        self._cause: str | None = None

    # -- reports (any thread) ---------------------------------------------------------------
    def scan_arrived(self, now_ns: int) -> None:
        with self._lock:
            last = self._last_scan
            if last is None or now_ns - last > self.timeout_ns:
                self._last_command = now_ns  # armed (again): a command is due from now on
            self._last_scan = now_ns

    def events_arrived(self, now_ns: int) -> None:
        with self._lock:
            last = self._last_events
            if self.need_events and last is not None and now_ns - last > self.timeout_ns:
                self._last_command = now_ns  # the camera is back: a command is due from now
            self._last_events = now_ns

    def inference_started(self, now_ns: int) -> None:
        with self._lock:
            self._busy_since = now_ns

    def inference_finished(self, now_ns: int) -> bool:
        """End of one inference; whether it kept within `max_inference_s`."""
        with self._lock:
            start, self._busy_since = self._busy_since, None
        return start is None or now_ns - start <= self.max_inference_ns

    def prediction(self, finite: bool, now_ns: int) -> None:
        """A steering command was made (finite) or a non-finite prediction came out."""
        with self._lock:
            self._nonfinite = not finite
            if finite:
                self._last_command = now_ns

    # -- the decision (the watchdog's timer) ------------------------------------------------
    def check(self, now_ns: int) -> tuple[str, str] | None:
        """(cause, reason) when the car must be stopped at `now_ns`, else None."""
        with self._lock:
            found = self._check(now_ns)
            cause = None if found is None else found[0]
            if cause is not None and cause != self._cause:
                self.stalls[cause] += 1
            self._cause = cause
        return found

    def _check(self, now: int) -> tuple[str, str] | None:
        if self._last_scan is None:
            return None  # not armed before the first scan
        t = self.timeout_ns
        if now - self._last_scan > t:
            return "scan_silence", f"no scan for {(now - self._last_scan) / 1e9:.3f} s"
        if self.need_events and self._last_events is not None and now - self._last_events > t:
            return "camera_silence", f"no events for {(now - self._last_events) / 1e9:.3f} s"
        busy = self._busy_since
        if busy is not None and now - busy > self.max_inference_ns:
            return "slow_inference", (
                f"inference running for {(now - busy) / 1e9:.3f} s "
                f"(max_inference_s {self.max_inference_ns / 1e9:g})"
            )
        if self._nonfinite:
            return "nonfinite_prediction", "prediction is not finite"
        last = self._last_command
        if last is not None and now - last > t:
            return "no_command", f"no steering command for {(now - last) / 1e9:.3f} s"
        return None

    @property
    def cause(self) -> str | None:
        """The cause of the current stall (as of the last check), or None."""
        return self._cause
