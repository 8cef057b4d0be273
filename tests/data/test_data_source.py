"""A bag's second pass through the one pairer: its errors name the file, topic and time."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from bagmaker import short_params, simple_recording, write_bag

from steerfuse.bags.reader import open_bag
from steerfuse.data.plan import plan_bag
from steerfuse.data.source import BagFeed
from steerfuse.errors import SteerfuseError
from steerfuse.preprocess.pairing import ScanPairer, WindowSplitter


def _plan(path: Path):
    params = short_params()
    with open_bag(path) as bag:
        return plan_bag(bag, "run", "train", params), params


def _pair_all(plan, path: Path) -> tuple[ScanPairer, BagFeed, int]:
    """Extraction's pairing of every kept pair of `plan`, over the bag at `path`."""
    wanted = np.zeros(plan.n_pairs, bool)
    wanted[plan.kept] = True
    spec = plan.preprocessing(short_params().extract).event_spec
    pairer = ScanPairer(WindowSplitter(plan.scan_stamps, wanted, spec, 0, plan.clock_offset_ns))
    feed = BagFeed(plan, spec)
    done = 0
    with open_bag(path) as bag:
        for time_ns, j, item in feed.messages(bag):
            if j >= 0:
                pairer.add_scan(j, j)
            else:
                pairer.add_events(item)
            done += len(pairer.poll(time_ns))
    done += len(pairer.finish())
    return pairer, feed, done


def test_every_kept_pair_of_an_intact_bag_is_paired(tmp_path: Path) -> None:
    path = write_bag(tmp_path / "run.bag", simple_recording())
    plan, _ = _plan(path)
    pairer, feed, done = _pair_all(plan, path)
    assert done == len(plan.kept) > 5 and pairer.unpaired == []
    feed.check_paired(pairer.unpaired)  # no error


def test_a_scan_lacking_in_the_second_pass_is_one_clear_error(tmp_path: Path) -> None:
    rec = simple_recording()
    path = write_bag(tmp_path / "run.bag", rec)
    plan, _ = _plan(path)
    k = int(plan.kept[3])
    lost = dataclasses.replace(
        rec,
        scan_stamps=rec.scan_stamps[: k + 1] + rec.scan_stamps[k + 2 :],
        ranges=rec.ranges[: k + 1] + rec.ranges[k + 2 :],
    )
    changed = write_bag(tmp_path / "changed.bag", lost)  # the same bag, scan k+1 gone
    pairer, feed, _ = _pair_all(plan, changed)
    assert pairer.unpaired[:2] == [k, k + 1]
    with pytest.raises(SteerfuseError, match=r"lack a scan in the second pass .*first: pair") as e:
        feed.check_paired(pairer.unpaired)
    assert (
        str(changed) not in str(e.value) and plan.path in str(e.value) and "/scan" in str(e.value)
    )


def test_an_undecodable_event_packet_names_file_topic_and_time(tmp_path: Path) -> None:
    path = write_bag(tmp_path / "run.bag", simple_recording())
    plan, params = _plan(path)
    feed = BagFeed(plan, plan.preprocessing(params.extract).event_spec)
    with pytest.raises(SteerfuseError) as e:
        feed.events(1_700_000_000_123_000_000, b"\x01\x02\x03")
    text = str(e.value)
    assert plan.path in text and params.topics.events in text and "1700000000.123" in text
