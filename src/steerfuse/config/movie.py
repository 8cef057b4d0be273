"""`steerfuse movie` and the evaluate stage's clips (the `movie:` section)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class MovieParams:
    """What a movie shows and how big it is: one video frame per scan pair."""

    fps: float = 40.0  # video frames per second (40 = real time at the Hokuyo's 40 Hz)
    height_px: int = 240  # height of the sensor panels; the frame is about 3x as wide
    strip_s: float = 4.0  # seconds of steering history in the strip chart
    strip_range_deg: float = 25.0  # strip chart's and wheel's full scale (+-)
    top_view_m: float = 10.0  # LiDAR from above: metres ahead over the panel height
    clip_start_s: float = 1.0  # evaluate's clip per row: from this second of the first test bag
    # ... this long: bounds its size (measured: 3 s at 738x360, one model, 2.4 MB)
    clip_duration_s: float = 2.0

    def __post_init__(self) -> None:
        if self.fps <= 0:
            raise ValueError("fps must be positive")
        if self.height_px < 64:
            raise ValueError("height_px must be at least 64")
        if self.strip_s <= 0 or self.strip_range_deg <= 0 or self.top_view_m <= 0:
            raise ValueError("strip_s, strip_range_deg and top_view_m must be positive")
        if self.clip_start_s < 0 or self.clip_duration_s <= 0:
            raise ValueError("clip_start_s must be >= 0 and clip_duration_s > 0")
