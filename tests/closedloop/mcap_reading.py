"""Reading back a Foxglove MCAP file as the tests check it (the `mcap` package's reader)."""

from __future__ import annotations

import json
from pathlib import Path

from mcap.reader import make_reader


def read_mcap(path: Path) -> tuple[dict[str, str], dict[str, int], list[tuple[str, int, dict]]]:
    """(topic -> schema name, topic -> message count, messages in the file's own order)."""
    with open(path, "rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        topics = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
        counts = {
            summary.channels[k].topic: v
            for k, v in summary.statistics.channel_message_counts.items()
        }
        # the file's own order (no sorting by the reader)
        messages = [
            (ch.topic, m.log_time, json.loads(m.data))
            for _, ch, m in reader.iter_messages(log_time_order=False)
        ]
    return topics, counts, messages
