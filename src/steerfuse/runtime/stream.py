"""The transport-free steering core: scans and event packets in, steering or stop commands out.

Shared by `steerfuse run` (a bag read in order), the ROS node (rospy callbacks) and a
closed-loop simulator: each hands it messages one at a time with explicit times and polls
for commands; nothing here knows about ROS, files or threads.

- Every scan is turned into its depth map as it arrives (the runner's own preprocessing).
- Pairing is extraction's own (`preprocess.pairing.ScanPairer`): the events of the window
  [stamp_k, stamp_k+1) of a scan pair are accumulated into its frame as they come; the pair
  closes once `horizon_s` has passed since scan k+1 arrived (the extraction's rule, so a
  replay sees the dataset's windows), or, with `close_on_events`, as soon as an event at or
  after stamp_k+1 has been received: the camera has passed the window's end, so a live car
  does not wait out the horizon. A replay hands in a pairer that knows the bag's scans.
- A closed pair is predicted (normalisation, onnxruntime) into a `Command`.
- Safety: a watchdog turns silence on either stream longer than `watchdog_timeout_s`
  (integer nanoseconds of the caller's clock), or a non-finite prediction, into a stop command; steering
  resumes once both streams are fresh again.
- Bookkeeping: compute time per pair and, once the caller reports a command published,
  latency from the scan's arrival, p50/p99 and misses of `deadline_s`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal, Protocol

import numpy as np

from steerfuse.bags.events import Events
from steerfuse.errors import SteerfuseError
from steerfuse.preprocess.pairing import Pair, ScanPairer
from steerfuse.runtime.runner import SteeringRunner, check_events


@dataclass(frozen=True)
class Command:
    """What to send to the car: a steering command for a pair, or a stop."""

    kind: Literal["steer", "stop"]
    steering_deg: float  # positive = left; 0 for a stop
    pair: int | None = None  # index of the pair's first scan (steer only)
    stamp_ns: int | None = None  # stamp of the pair's second scan (steer only)
    scan_arrival_ns: int | None = None  # when that scan arrived (caller's clock)
    events: int = 0  # events in the window
    compute_ms: float = 0.0  # depth map of the second scan + normalisation + inference
    model_ms: float = 0.0  # onnxruntime alone
    reason: str = ""  # why a stop, e.g. "no scan for 0.12 s"
    first: bool = False  # first stop of a stall (say it once)
    in_time: bool = True  # the inference kept within the watch's bound (see SteeringCore)

    @property
    def steering_rad(self) -> float:
        return math.radians(self.steering_deg)

    def clipped_deg(self, limit_deg: float) -> float:
        """The steering sent to the servo, bounded by the node's `max_steering_deg` (a
        non-finite prediction never gets here: the core makes it a stop)."""
        return min(max(self.steering_deg, -limit_deg), limit_deg)


class LogHistogram:
    """Milliseconds in log-spaced bins (0.5 % wide, 1 us .. 100 s): percentiles to 0.5 % in
    fixed memory, so a node that runs for hours does not grow with every command. The first
    `EXACT` values are also kept as they are: until then percentiles are numpy's, exactly."""

    RATIO = 1.005
    LOW_MS = 1e-3
    EXACT = 4096

    def __init__(self) -> None:
        self._log_ratio = math.log(self.RATIO)
        bins = math.ceil(math.log(1e5 / self.LOW_MS) / self._log_ratio) + 2
        self.counts = np.zeros(bins, np.int64)
        self._exact = np.zeros(self.EXACT, np.float64)
        self.n = 0
        self.max = -math.inf

    def _bin(self, ms: float) -> int:
        k = 0 if ms <= self.LOW_MS else int(math.log(ms / self.LOW_MS) / self._log_ratio) + 1
        return min(k, len(self.counts) - 1)

    def add(self, ms: float) -> None:
        if self.n < self.EXACT:
            self._exact[self.n] = ms
        self.counts[self._bin(ms)] += 1
        self.n += 1
        self.max = max(self.max, ms)

    def percentile(self, q: float) -> float | None:
        """The q-th percentile (numpy's while every value is kept, then the geometric middle
        of its bin; q=100: the exact maximum)."""
        if not self.n:
            return None
        if q >= 100:
            return self.max
        if self.n <= self.EXACT:
            return float(np.percentile(self._exact[: self.n], q))
        rank = min(math.ceil(q / 100 * self.n), self.n)
        k = int(np.searchsorted(np.cumsum(self.counts), max(rank, 1)))
        if k == 0:
            return self.LOW_MS
        return min(self.LOW_MS * self.RATIO ** (k - 0.5), self.max)

    def share_over(self, ms: float) -> float | None:
        """The share of values above `ms` (to one bin)."""
        if not self.n:
            return None
        return float(self.counts[self._bin(ms) + 1 :].sum()) / self.n


@dataclass
class LatencyStats:
    """Scan arrival -> command publication, in milliseconds, against a deadline (fixed memory)."""

    deadline_ms: float
    latency: LogHistogram = field(default_factory=LogHistogram)
    compute: LogHistogram = field(default_factory=LogHistogram)
    misses: int = 0

    def add(self, latency_ms: float, compute_ms: float) -> None:
        self.latency.add(latency_ms)
        self.compute.add(compute_ms)
        self.misses += latency_ms > self.deadline_ms

    def summary(self) -> dict[str, float | int | None]:
        def r(value: float | None) -> float | None:
            return None if value is None else round(value, 4)

        lat, comp = self.latency, self.compute
        return {
            "published": lat.n,
            "latency_ms_p50": r(lat.percentile(50)),
            "latency_ms_p99": r(lat.percentile(99)),
            "latency_ms_max": r(lat.percentile(100)),
            "compute_ms_p50": r(comp.percentile(50)),
            "compute_ms_p99": r(comp.percentile(99)),
            "deadline_ms": self.deadline_ms,
            "deadline_misses": self.misses,
            "latency_share_over_deadline": r(self.misses / lat.n) if lat.n else None,
        }


class InferenceWatch(Protocol):
    """Told when each prediction starts and ends (a watchdog on another thread)."""

    def inference_started(self, now_ns: int) -> None: ...

    def inference_finished(self, now_ns: int) -> bool:
        """Whether it kept within the bound."""
        ...


@dataclass
class _Scan:
    stamp_ns: int
    arrival_ns: int
    depth: np.ndarray
    depth_ms: float


class SteeringCore:
    """Feed scans (`feed_scan`) and events (`feed_events`), then `poll(now)` for commands.

    `pairer`: the pairing (default: a live one that learns the scans as they come); a replay
    gives one that knows the bag's scans and which pairs to answer: scans that belong to
    none are counted but not preprocessed, and `poll` then takes the bag clock. `watch`: told
    when each prediction starts and ends (monotonic ns); a command it judged late has
    `in_time` False. `latest_only`: when a poll
    finds several pairs closed (the caller fell behind), predict only the newest (a car wants
    the current command, not a queue of stale ones); the others are counted in `skipped`. `watchdog_timeout_s` None
    turns the watchdog off (a replay, whose clock is the bag's).
    """

    def __init__(
        self,
        runner: SteeringRunner,
        *,
        horizon_s: float,
        close_on_events: bool = False,
        watchdog_timeout_s: float | None = None,
        deadline_s: float = 0.025,
        latest_only: bool = False,
        pairer: ScanPairer | None = None,
        watch: InferenceWatch | None = None,
    ) -> None:
        if horizon_s < 0:
            raise ValueError("horizon_s must not be negative")
        if watchdog_timeout_s is not None and watchdog_timeout_s <= 0:
            raise ValueError("watchdog_timeout_s must be positive")
        self.runner = runner
        self.watch = watch
        self.horizon_ns = round(horizon_s * 1e9)
        self.close_on_events = close_on_events
        self.timeout_ns = None if watchdog_timeout_s is None else round(watchdog_timeout_s * 1e9)
        self.latest_only = latest_only
        self.pairer = pairer or ScanPairer.live(
            runner.preprocessing.event_spec, self.horizon_ns, close_on_events=close_on_events
        )
        self.stats = LatencyStats(deadline_ms=deadline_s * 1e3)
        self.scans = 0  # scans received (index of the next one)
        self.answered = 0
        self.stops = 0
        self.suppressed = 0  # pairs closed while stopped (not sent)
        self.skipped = 0  # with latest_only: pairs superseded by a newer one in the same poll
        self._last_scan_ns: int | None = None
        self._last_events_ns: int | None = None
        self._stalled: str | None = None
        self._last_stop_ns: int | None = None
        self._bad_prediction = False
        # called with each closed pair and its command as predicted (before the safety
        # checks): a recorder's view of the model's inputs (`runtime.foxglove`)
        self.on_predict: Callable[[Pair, Command], None] | None = None

    # -- input ------------------------------------------------------------------------------
    def needs_scan(self, j: int) -> bool:
        """Whether scan number `j` belongs to a wanted pair (else its ranges may be None)."""
        return self.pairer.needs(j)

    def feed_scan(self, stamp_ns: int, ranges: np.ndarray | None, arrival_ns: int) -> int:
        """One scan (header stamp, ranges in metres, arrival in ns on the caller's
        monotonic clock); its index.

        `ranges` may be None for a scan that belongs to no wanted pair.
        """
        j = self.pairer.locate(int(stamp_ns))
        if j is None:
            raise SteerfuseError(f"scan stamped {int(stamp_ns)} ns is not one the pairer knows")
        self.scans += 1
        self._last_scan_ns = arrival_ns
        scan = None
        if self.needs_scan(j):
            if ranges is None:
                raise ValueError(f"scan {j} belongs to a wanted pair but has no ranges")
            a = time.perf_counter()
            depth = self.runner.depth_map(ranges)
            depth_ms = (time.perf_counter() - a) * 1e3
            scan = _Scan(int(stamp_ns), int(arrival_ns), depth, depth_ms)
        self.pairer.add_scan(j, scan, stamp_ns=int(stamp_ns), arrival_ns=int(arrival_ns))
        return j

    def feed_events(
        self,
        x: np.ndarray,
        y: np.ndarray,
        polarity: np.ndarray,
        t_ns: np.ndarray,
        arrival_ns: int,
    ) -> None:
        """One decoded event packet (its arrival on the caller's clock)."""
        self._last_events_ns = arrival_ns
        x, y, polarity, t_ns = check_events(x, y, polarity, t_ns)
        stamp = int(t_ns[0]) if len(t_ns) else int(arrival_ns)
        self.pairer.add_events(Events(stamp, 0, 0, x, y, polarity, t_ns))

    def feed_decoded(self, ev: Events, arrival_ns: int) -> None:
        """One event packet decoded and checked by `steerfuse.bags` (a replay)."""
        self._last_events_ns = arrival_ns
        self.pairer.add_events(ev)

    # -- output -----------------------------------------------------------------------------
    def _predict(self, pair: Pair) -> Command:
        s0, s1 = pair.first, pair.second
        if self.watch is not None:
            self.watch.inference_started(time.monotonic_ns())
        a = time.perf_counter()
        d, e = self.runner.model_inputs(s0.depth, s1.depth, pair.frame)
        b = time.perf_counter()
        deg = float(self.runner.infer(d, e)[0])
        c = time.perf_counter()
        in_time = True if self.watch is None else self.watch.inference_finished(time.monotonic_ns())
        cmd = Command(
            "steer",
            deg,
            pair=pair.k,
            stamp_ns=s1.stamp_ns,
            scan_arrival_ns=s1.arrival_ns,
            events=pair.n_events,
            compute_ms=s1.depth_ms + (c - a) * 1e3,
            model_ms=(c - b) * 1e3,
            in_time=in_time,
        )
        if self.on_predict is not None:
            self.on_predict(pair, cmd)
        return cmd

    def _close_pairs(self, now_ns: int | None) -> list[Command]:
        ready = self.pairer.finish() if now_ns is None else self.pairer.poll(now_ns)
        if self.latest_only and len(ready) > 1:  # behind: only the newest pair still matters
            self.skipped += len(ready) - 1
            ready = ready[-1:]
        return [self._predict(p) for p in ready]

    def _silence(self, now_ns: int) -> str | None:
        if self.timeout_ns is None or self._last_scan_ns is None:
            return None  # not armed before the first scan
        gap = now_ns - self._last_scan_ns
        if gap > self.timeout_ns:
            return f"no scan for {gap / 1e9:.3f} s"
        if self._last_events_ns is None:
            return None
        gap = now_ns - self._last_events_ns
        if gap > self.timeout_ns:
            return f"no events for {gap / 1e9:.3f} s"
        return None

    def _stop(self, now_ns: int, reason: str, first: bool) -> Command:
        self.stops += 1
        self._last_stop_ns = now_ns
        return Command("stop", 0.0, reason=reason, first=first)

    def poll(self, now_ns: int) -> list[Command]:
        """Commands due at `now_ns`: steering for every pair that closed, or a stop.

        While stopped, a stop is repeated every `watchdog_timeout_s`; pairs closed then are
        counted in `suppressed` and not sent.
        """
        out: list[Command] = []
        for cmd in self._close_pairs(now_ns):
            if not math.isfinite(cmd.steering_deg):
                out.append(
                    self._stop(now_ns, "prediction is not finite", first=not self._bad_prediction)
                )
                self._bad_prediction = True
                continue
            self._bad_prediction = False
            out.append(cmd)
        silence = self._silence(now_ns)
        if silence is not None:
            suppressed = [c for c in out if c.kind == "steer"]
            self.suppressed += len(suppressed)
            out = [c for c in out if c.kind == "stop"]
            first = self._stalled is None
            self._stalled = silence
            last = self._last_stop_ns
            if first or last is None or now_ns - last >= (self.timeout_ns or 0):
                out.append(self._stop(now_ns, silence, first=first))
        else:
            self._stalled = None
        self.answered += sum(c.kind == "steer" for c in out)
        return out

    def flush(self) -> list[Command]:
        """Close every pair whose two scans are in (end of a recording); no watchdog."""
        out = self._close_pairs(None)
        self.answered += len(out)
        return out

    def published(self, cmd: Command, now_ns: int) -> None:
        """Record that `cmd` went out at `now_ns` (the scan-arrival clock): its latency."""
        if cmd.kind == "steer" and cmd.scan_arrival_ns is not None:
            self.stats.add((now_ns - cmd.scan_arrival_ns) / 1e6, cmd.compute_ms)

    @property
    def late_events(self) -> int:
        """Events that came after their window had closed (dropped)."""
        return self.pairer.counters.late

    @property
    def waiting_events(self) -> int:
        """Events after the newest scan, waiting for the next one."""
        return self.pairer.splitter.waiting_events

    @property
    def stalled(self) -> str | None:
        """Why the car is being stopped now, or None."""
        return self._stalled

    def summary(self) -> dict[str, float | int | None]:
        return {
            "scans": self.scans,
            "answered": self.answered,
            "stops": self.stops,
            "suppressed": self.suppressed,
            "skipped": self.skipped,
            "late_events": self.late_events,
            **self.stats.summary(),
        }
