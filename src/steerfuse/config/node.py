"""The ROS node on the car (the `node:` section): topics, speed, limits, safety and deadline.

Every field can be overridden at launch by the ROS private parameter of the same name
(`~speed_m_s`, `~watchdog_timeout_s`, ...), as ROS users expect.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class NodeParams:
    """`steerfuse node`: what it subscribes to, what it publishes, when it stops the car."""

    scan_topic: str = "/scan"  # sensor_msgs/LaserScan
    events_topic: str = "/dvs/events"  # dvs_msgs/EventArray or event_camera_msgs/EventPacket
    # ackermann_msgs/AckermannDriveStamped, on the input of the car's mux
    command_topic: str = "/vesc/high_level/ackermann_cmd_mux/input/nav_1"
    speed_topic: str = ""  # std_msgs/Float64 speed in m/s; empty = always `speed_m_s`
    speed_m_s: float = 1.0
    max_speed_m_s: float = 3.0  # a speed topic's value is clipped to [0, this]
    max_steering_deg: float = 24.0  # commands are clipped to +-this (the car's servo range)
    frame_id: str = "base_link"
    watchdog_timeout_s: float = 0.1  # silence on scans or events longer than this: stop
    max_inference_s: float = 0.05  # one inference running longer than this: stop
    stop_steering: str = "centre"  # a stop's steering: "centre" (0) or "hold" (the last sent)
    # events silent (LiDAR on): "stop", or "lidar_only" = steer on where the model ignores
    # its events input (a LiDAR-only row); a model that reads events stops either way
    camera_silence: str = "stop"
    max_events_per_message: int = 500_000  # a bigger event message is subsampled to this
    max_nan_share: float = 0.5  # a scan with more NaN ranges than this share is dropped
    deadline_s: float = 0.025  # scan arrival -> command publication (the 40 Hz scan period)
    # a pair closes once an event past its end arrived, or this long after its second scan
    window_timeout_s: float = 0.05
    # behind (inference slower than the scans): answer only the newest closed pair
    latest_only: bool = True
    # with latest_only, behind by more than a pair: feed only the last two scans of what is
    # queued (and what came with and after the first); the rest is counted as shed, undecoded
    shed_backlog: bool = True
    poll_hz: float = 200.0  # watchdog and window-timeout checks per second
    # Python's thread switch interval in the node: a callback or the watchdog waits at most
    # this long for the worker to hand over the interpreter (Python's default is 5 ms)
    switch_interval_s: float = 0.001
    diagnostics_topic: str = "/steerfuse/diagnostics"  # diagnostic_msgs/DiagnosticArray
    diagnostics_hz: float = 1.0
    startup_timeout_s: float = 10.0  # wait this long for the first scan and events, else fail
    # `steerfuse bench node`: the recording's length, the simulated segment it repeats, the
    # playback rates, resident-memory sampling and where its slope starts
    bench_duration_s: float = 120.0
    bench_segment_s: float = 20.0
    bench_rates: tuple[float, ...] = (1.0, 2.0, 5.0)
    bench_rss_sample_s: float = 1.0
    bench_slope_from_s: float = 60.0

    def __post_init__(self) -> None:
        for name in ("scan_topic", "events_topic", "command_topic", "diagnostics_topic"):
            if not getattr(self, name).startswith("/"):
                raise ValueError(
                    f"{name} must be an absolute topic name, got {getattr(self, name)!r}"
                )
        if self.speed_topic and not self.speed_topic.startswith("/"):
            raise ValueError(f"speed_topic must be empty or absolute, got {self.speed_topic!r}")
        if not 0 <= self.speed_m_s <= self.max_speed_m_s:
            raise ValueError("speed_m_s must be within 0..max_speed_m_s")
        if self.max_steering_deg <= 0:
            raise ValueError("max_steering_deg must be positive")
        for name in (
            "watchdog_timeout_s",
            "deadline_s",
            "poll_hz",
            "diagnostics_hz",
            "switch_interval_s",
        ):
            if getattr(self, name) <= 0:
                raise ValueError(f"{name} must be positive")
        if self.max_inference_s <= 0:
            raise ValueError("max_inference_s must be positive")
        if self.stop_steering not in ("centre", "hold"):
            raise ValueError(f"stop_steering must be centre or hold, got {self.stop_steering!r}")
        if self.camera_silence not in ("stop", "lidar_only"):
            raise ValueError(
                f"camera_silence must be stop or lidar_only, got {self.camera_silence!r}"
            )
        if self.max_events_per_message < 1:
            raise ValueError("max_events_per_message must be at least 1")
        if not 0 <= self.max_nan_share <= 1:
            raise ValueError("max_nan_share must be within 0..1")
        if self.bench_duration_s <= 0 or self.bench_segment_s <= 0 or self.bench_rss_sample_s <= 0:
            raise ValueError("bench_duration_s, bench_segment_s, bench_rss_sample_s must be > 0")
        if not self.bench_rates or min(self.bench_rates) <= 0:
            raise ValueError("bench_rates must be a non-empty list of positive rates")
        if self.window_timeout_s < 0 or self.startup_timeout_s <= 0:
            raise ValueError("window_timeout_s must be >= 0 and startup_timeout_s positive")
