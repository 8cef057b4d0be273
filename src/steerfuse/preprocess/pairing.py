"""The one streaming pairer: scans and event packets in, message by message; closed pairs out.

Used by extraction (a bag's second pass), the replay, the closed-loop simulator and the live
node (the last three through `runtime.stream.SteeringCore`). Pair k is scans k and k+1 and the
events with t_k <= t < t_k+1 between them (event timestamps, scan header stamps).

`WindowSplitter` assigns events to windows: a packet that straddles scan stamps is split; an
empty packet changes nothing. Arrival order is not stamp order across topics, so window k
stays open until the caller's clock has passed scan k+1's arrival by a horizon (or, with
`close_on_events`, until an event at or after t_k+1 has come: the camera has passed the
window's end); an event arriving for a closed window is counted as late and dropped. Only
open windows hold an accumulator, so memory depends on the horizon, never on the length.

The scan stamps are either known in advance (`bounds`: a bag's first pass; arrival = stamp +
clock offset, the bag clock) or learnt as scans come (`live`): then events after the newest
scan wait, raw, for the scan that ends their window.

A splitter may own only a range of windows (one worker's share of a bag): events of other
windows are ignored, so that workers reading overlapping stretches count each event once.

Packets are handled in blocks of `block_events` (a 10 M events/s DAVIS stream comes in
~300 k-event messages): each block's temporaries stay in cache through the bounds check,
the cut at the stamps and the binning. Bins are computed only for events a window takes;
a block that lies wholly in other shares' windows costs a min and a max.

`ScanPairer` joins each closed window with what the caller made of its two scans (depth
maps, ranges) and hands the pairs out in order.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from steerfuse.bags.events import Events
from steerfuse.errors import SteerfuseError
from steerfuse.preprocess.events import EventAccumulator, EventFrameSpec, event_index, in_bounds


class PairingError(SteerfuseError):
    """Scans or events that cannot be paired (time going backwards, an unknown scan)."""


@dataclass
class WindowCounters:
    used: int = 0  # accumulated into a kept window
    in_dropped_pairs: int = 0  # inside a window whose pair was dropped (idle, no target)
    outside_scans: int = 0  # before the first or after the last scan
    late: int = 0  # arrived after their window was closed (raise reorder_horizon_s)
    off_sensor: int = 0  # x >= width or y >= height
    # dropped by the integrity checks before pairing (outside their packet's span, off the
    # sensor): damage, never counted as outside_scans
    rejected: int = 0
    unsorted_packets: int = 0  # packets whose events were not in time order
    packets: int = 0
    empty_packets: int = 0
    t_min_ns: int | None = None
    t_max_ns: int | None = None

    @property
    def events(self) -> int:
        """All events counted (each in exactly one of the categories above)."""
        return (
            self.used
            + self.in_dropped_pairs
            + self.outside_scans
            + self.late
            + self.off_sensor
            + self.rejected
        )

    def as_dict(self) -> dict:
        return {"events": self.events, **self.__dict__}

    def merge(self, other: WindowCounters) -> None:
        for name, value in other.__dict__.items():
            mine = getattr(self, name)
            if name == "t_min_ns":
                value = value if mine is None else mine if value is None else min(mine, value)
            elif name == "t_max_ns":
                value = value if mine is None else mine if value is None else max(mine, value)
            else:
                value = mine + value
            setattr(self, name, value)


@dataclass
class ClosedWindow:
    k: int
    frame: np.ndarray
    saturated: int
    n_events: int


@dataclass
class WindowSplitter:
    """Splits packets into the windows of `bounds` (scan stamps) that `wanted` marks.

    `live`: no bounds in advance (pass empty ones); each scan is announced by `extend`, every
    window is wanted, and events after the newest scan wait raw for the next one.
    """

    bounds: np.ndarray  # (n_scans,) strictly increasing int64
    wanted: np.ndarray  # (n_scans - 1,) bool: windows whose pair is kept
    spec: EventFrameSpec
    horizon_ns: int
    clock_offset_ns: int = 0  # bag time - stamp
    owned: tuple[int, int] | None = None  # windows [lo, hi) this splitter answers for
    counters: WindowCounters = field(default_factory=WindowCounters)
    # events handled per step: 32 k keeps a block's temporaries in L2 (measured: 16% less
    # CPU for the event path than whole 340 k-event packets); any size, the same result
    block_events: int = 32768
    live: bool = False
    # live: a window also closes once an event at or after its end has come
    close_on_events: bool = False

    def __post_init__(self) -> None:
        self._waiting: list[tuple[np.ndarray, ...]] = []  # live: events after the newest scan
        self._watermark = -(2**62)  # latest event time seen (close_on_events)
        if self.live:
            self._start_live()
            return
        self.bounds = np.asarray(self.bounds, np.int64)
        n = len(self.bounds) - 1
        lo, hi = self.owned if self.owned is not None else (0, n)
        self._lo, self._hi, self._n = lo, hi, n
        # the stamp range of owned packets (the first / last share also owns the outside)
        self._t_lo = int(self.bounds[lo]) if lo > 0 else None
        self._t_hi = int(self.bounds[hi]) if hi < n else None
        wanted = np.zeros(n, bool)
        wanted[lo:hi] = np.asarray(self.wanted, bool)[lo:hi]
        self.wanted = wanted
        self._open: dict[int, EventAccumulator] = {}
        self._pool: list[EventAccumulator] = []
        self._wanted_idx = np.flatnonzero(self.wanted)
        self._next = 0  # position in _wanted_idx of the next window to close
        # windows whose events this splitter counts: [lo, hi), with the outside at the ends
        self._own_lo = -1 if lo == 0 else lo
        self._own_hi = n if hi == n else hi - 1
        self._prev_k: int | None = None  # last window of the packet's previous block
        self._unordered = False
        if self.block_events < 1:
            raise ValueError("block_events must be positive")

    def _start_live(self) -> None:
        if self.owned is not None or len(self.bounds):
            raise ValueError("a live splitter owns every window and learns its bounds")
        if self.block_events < 1:
            raise ValueError("block_events must be positive")
        self._cap = 0
        self._grow(256)
        self._set_count(0)
        self._t_lo = self._t_hi = None
        self._own_lo = -1
        self._open = {}
        self._pool = []
        self._next = 0
        self._prev_k = None
        self._unordered = False

    def _grow(self, cap: int) -> None:
        """Room for `cap` scans (amortised: the arrays double; views keep their names)."""
        n = self._cap
        bounds, arrivals = np.zeros(cap, np.int64), np.zeros(cap, np.int64)
        if n:
            bounds[:n], arrivals[:n] = self._bounds_buf[:n], self._arrival_buf[:n]
        self._bounds_buf, self._arrival_buf = bounds, arrivals
        self._wanted_buf = np.ones(cap, bool)
        self._index_buf = np.arange(cap, dtype=np.int64)
        self._cap = cap

    def _set_count(self, scans: int) -> None:
        n = max(scans - 1, 0)  # windows
        self.bounds = self._bounds_buf[:scans]
        self._arrivals = self._arrival_buf[:scans]
        self.wanted = self._wanted_buf[:n]
        self._wanted_idx = self._index_buf[:n]
        self._lo, self._hi, self._n = 0, n, n
        self._own_hi = n

    def extend(self, stamp_ns: int, arrival_ns: int) -> int:
        """Live: the next scan (header stamp; arrival on the caller's clock); its index.

        Events that waited for it are assigned now; a stamp not after the previous one fails.
        """
        if not self.live:
            raise ValueError("extend: the bounds of this splitter were given in advance")
        j = len(self.bounds)
        if j and int(stamp_ns) <= int(self.bounds[-1]):
            raise PairingError(
                f"scan stamp {int(stamp_ns)} ns is not after the previous scan's "
                f"{int(self.bounds[-1])} ns (time went backwards?)"
            )
        if j == self._cap:
            self._grow(2 * self._cap)
        self._bounds_buf[j], self._arrival_buf[j] = int(stamp_ns), int(arrival_ns)
        self._set_count(j + 1)
        waiting, self._waiting = self._waiting, []
        for x, y, p, t in waiting:  # on the sensor already; counted where they land now
            self._prev_k = None
            self._add_block(x, y, p, t, True, True, False)
        return j

    # -- input -------------------------------------------------------------------
    def _owns_packet(self, stamp_ns: int) -> bool:
        return (self._t_lo is None or stamp_ns >= self._t_lo) and (
            self._t_hi is None or stamp_ns < self._t_hi
        )

    def _owns(self, k: int) -> bool:
        if k < 0:
            return self._lo == 0
        if k >= self._n:
            return self._hi == self._n
        return self._lo <= k < self._hi

    def add(self, ev: Events) -> None:
        """Split one packet into its windows (in blocks, so temporaries stay in cache)."""
        c = self.counters
        n = len(ev)
        mine = self._owns_packet(ev.stamp_ns)
        c.packets += mine
        if n == 0:
            c.empty_packets += mine
            return
        if self.close_on_events:
            self._watermark = max(self._watermark, int(ev.t_ns.max()))
        step = self.block_events
        self._prev_k = None
        self._unordered = False
        for a in range(0, n, step):
            b = a + step
            self._add_block(
                ev.x[a:b],
                ev.y[a:b],
                ev.polarity[a:b],
                ev.t_ns[a:b],
                mine,
                ev.on_sensor,
                ev.time_sorted,
            )
        c.unsorted_packets += mine and self._unordered

    def _add_block(
        self,
        x: np.ndarray,
        y: np.ndarray,
        p: np.ndarray,
        t: np.ndarray,
        mine: bool,
        on_sensor: bool = False,
        time_sorted: bool = False,
    ) -> None:
        """One block of a packet; `on_sensor` / `time_sorted`: already checked upstream."""
        c = self.counters
        mask = None if on_sensor else in_bounds(x, y, self.spec)
        if mask is not None:
            c.off_sensor += int(len(t) - np.count_nonzero(mask)) if mine else 0
            x, y, p, t = x[mask], y[mask], p[mask], t[mask]
            if len(t) == 0:
                return
        tmin, tmax = (int(t[0]), int(t[-1])) if time_sorted else (int(t.min()), int(t.max()))
        c.t_min_ns = tmin if c.t_min_ns is None else min(c.t_min_ns, tmin)
        c.t_max_ns = tmax if c.t_max_ns is None else max(c.t_max_ns, tmax)
        b = self.bounds
        k0 = int(np.searchsorted(b, tmin, side="right")) - 1
        k1 = int(np.searchsorted(b, tmax, side="right")) - 1
        # the packet's events are in window order iff every block is and none goes back
        if self._prev_k is not None and k0 < self._prev_k:
            self._unordered = True
        self._prev_k = k1
        if not mine and (k1 < self._own_lo or k0 > self._own_hi):
            return  # read for another share's windows: nothing here to count or add
        if k0 == k1:  # the whole block in one window (or outside the scans), any order
            self._window(k0, x, y, p, t)
            return
        # assume time order, cut at the stamps, then verify each piece lies in its window
        cuts = np.searchsorted(t, b[k0 + 1 : k1 + 1], side="left")
        edges = np.concatenate([[0], cuts, [len(t)]])
        if time_sorted or self._pieces_in_windows(t, edges, k0):
            idx = None
            for j in range(k1 - k0 + 1):
                s, e = edges[j], edges[j + 1]
                if e > s:
                    idx = self._window(k0 + j, x, y, p, t, s, e, idx)
            return
        self._unordered = True  # not in time order: sort the block by window
        idx = event_index(x, y, p, self.spec)
        w = np.searchsorted(b, t, side="right") - 1
        order = np.argsort(w, kind="stable")
        w, idx, t = w[order], idx[order], t[order]
        if self.live:  # events may wait for a scan, raw: keep x, y, p in step
            x, y, p = x[order], y[order], p[order]
        starts = np.flatnonzero(np.r_[True, w[1:] != w[:-1]])
        ends = np.r_[starts[1:], len(w)]
        for s, e in zip(starts, ends, strict=True):  # (bins given: x, y, p are not read)
            self._window(int(w[s]), x, y, p, t, s, e, idx)

    def _pieces_in_windows(self, t: np.ndarray, edges: np.ndarray, k0: int) -> bool:
        b = self.bounds
        for j in range(len(edges) - 1):
            s, e = edges[j], edges[j + 1]
            if s > e:
                return False
            if s == e:
                continue
            k = k0 + j
            piece = t[s:e]
            if k >= 0 and piece.min() < b[k]:
                return False
            if k + 1 < len(b) and piece.max() >= b[k + 1]:
                return False
        return True

    def _window(
        self,
        k: int,
        x: np.ndarray,
        y: np.ndarray,
        p: np.ndarray,
        t: np.ndarray,
        s: int = 0,
        e: int | None = None,
        idx: np.ndarray | None = None,
    ) -> np.ndarray | None:
        """Account events [s, e) for window k; returns their bins if it had to compute them.

        The bins (`event_index`) are computed only for a window that takes the events:
        events outside the scans, in dropped pairs or late are just counted.
        """
        c = self.counters
        n = int((len(t) if e is None else e) - s)
        if not self._owns(k):
            return idx  # another share's window (or its outside)
        # live: after the newest scan (or before any): wait for the scan that places them
        if self.live and n and (k >= self._n or not len(self.bounds)):
            stop = len(t) if e is None else e
            self._waiting.append((x[s:stop], y[s:stop], p[s:stop], t[s:stop]))
            return idx
        if k < 0 or k >= len(self.wanted):
            c.outside_scans += n
            return idx
        if not self.wanted[k]:
            c.in_dropped_pairs += n
            return idx
        if self._next >= len(self._wanted_idx) or k < self._wanted_idx[self._next]:
            c.late += n
            return idx
        acc = self._open.get(k)
        if acc is None:
            acc = self._acquire(k)
        if idx is None:
            idx = event_index(x, y, p, self.spec)
        acc.add_indexed(idx[s:e], t[s:e])
        c.used += n
        return idx

    def _acquire(self, k: int) -> EventAccumulator:
        t0, t1 = int(self.bounds[k]), int(self.bounds[k + 1])
        if self._pool:
            acc = self._pool.pop()
            acc.reset(t0, t1)
        else:
            acc = EventAccumulator(self.spec, t0, t1)
        self._open[k] = acc
        return acc

    # -- output ------------------------------------------------------------------
    def close_until(self, bag_time_ns: int) -> Iterator[ClosedWindow]:
        """Close, in order, the wanted windows that the bag clock has passed by the horizon.

        Live: the caller's clock past scan k+1's arrival by the horizon (or, with
        `close_on_events`, an event at or after its stamp received).
        """
        if self.live:
            while self._next < len(self._wanted_idx):
                k = self._next
                end = int(self.bounds[k + 1])
                due = int(self._arrivals[k + 1]) + self.horizon_ns <= bag_time_ns
                if not (due or (self.close_on_events and self._watermark >= end)):
                    return
                yield self._close(k)
            return
        limit = bag_time_ns - self.clock_offset_ns - self.horizon_ns
        while self._next < len(self._wanted_idx):
            k = int(self._wanted_idx[self._next])
            if self.bounds[k + 1] > limit:
                return
            yield self._close(k)

    def close_all(self) -> Iterator[ClosedWindow]:
        while self._next < len(self._wanted_idx):
            yield self._close(int(self._wanted_idx[self._next]))

    def _close(self, k: int) -> ClosedWindow:
        self._next += 1
        acc = self._open.pop(k, None)
        if acc is None:
            acc = self._acquire(k)
            self._open.pop(k)
        frame, saturated = acc.frame()
        closed = ClosedWindow(k, frame, saturated, acc.n_events)
        self._pool.append(acc)
        return closed

    @property
    def open_windows(self) -> int:
        return len(self._open)

    @property
    def waiting_events(self) -> int:
        """Live: events after the newest scan, held raw until the next one."""
        return sum(len(w[3]) for w in self._waiting)


@dataclass
class Pair:
    """A closed pair: window k's stored frame and what the caller made of scans k and k+1."""

    k: int
    frame: np.ndarray
    saturated: int
    n_events: int
    first: Any
    second: Any


class ScanPairer:
    """Scans and event packets in, in arrival order; the pairs out, in order, once closed.

    The scan side is the caller's (`add_scan(j, payload)`: a depth map, ranges...); a pair is
    handed out when its window has closed and both its scans are in. With bounds given in
    advance, a window may close before its second scan is read (bag order): it waits.
    """

    def __init__(self, splitter: WindowSplitter) -> None:
        self.splitter = splitter
        self._scans: dict[int, Any] = {}
        self._ready: dict[int, ClosedWindow] = {}
        self._needed: np.ndarray | None = None
        if not splitter.live:
            wanted = splitter.wanted
            needed = np.zeros(len(splitter.bounds), bool)
            needed[:-1] |= wanted
            needed[1:] |= wanted
            self._needed = needed

    @classmethod
    def live(
        cls, spec: EventFrameSpec, horizon_ns: int, *, close_on_events: bool = False
    ) -> ScanPairer:
        """A pairer that learns the scans as they come (the car, the closed loop)."""
        empty = np.zeros(0, np.int64)
        return cls(
            WindowSplitter(
                empty, empty, spec, horizon_ns, live=True, close_on_events=close_on_events
            )
        )

    @property
    def counters(self) -> WindowCounters:
        return self.splitter.counters

    def locate(self, stamp_ns: int) -> int | None:
        """The index of the scan with this stamp (None: not among the bounds); live: the next."""
        bounds = self.splitter.bounds
        if self.splitter.live:
            return len(bounds)
        j = int(np.searchsorted(bounds, stamp_ns))
        return j if j < len(bounds) and bounds[j] == stamp_ns else None

    def needs(self, j: int) -> bool:
        """Whether scan j belongs to a wanted pair (else its payload is not kept)."""
        return True if self._needed is None else bool(self._needed[j])

    def has_scan(self, j: int) -> bool:
        return j in self._scans

    def add_scan(self, j: int, payload: Any, *, stamp_ns: int = 0, arrival_ns: int = 0) -> None:
        """Scan j's payload (live: `j` must be `locate`'s, stamp and arrival are its bounds)."""
        if self.splitter.live:
            got = self.splitter.extend(stamp_ns, arrival_ns)
            assert got == j, (got, j)
        if self.needs(j) and j not in self._scans:
            self._scans[j] = payload

    def add_events(self, ev: Events) -> None:
        self.splitter.add(ev)

    def poll(self, now_ns: int) -> list[Pair]:
        """The pairs whose windows `now_ns` closes (and whose scans are in), in order."""
        for cw in self.splitter.close_until(now_ns):
            self._ready[cw.k] = cw
        return self._emit()

    def finish(self) -> list[Pair]:
        """Close every window (the end of a recording); pairs still lacking a scan stay
        counted in `unpaired`."""
        for cw in self.splitter.close_all():
            self._ready[cw.k] = cw
        return self._emit()

    @property
    def unpaired(self) -> list[int]:
        """Closed windows still waiting for a scan."""
        return sorted(self._ready)

    def _emit(self) -> list[Pair]:
        out = []
        for k in sorted(self._ready):
            if k not in self._scans or k + 1 not in self._scans:
                break
            cw = self._ready.pop(k)
            out.append(
                Pair(k, cw.frame, cw.saturated, cw.n_events, self._scans[k], self._scans[k + 1])
            )
            for old in [s for s in self._scans if s <= k]:
                del self._scans[old]
        return out
