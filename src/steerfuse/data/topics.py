"""Which topic of a bag plays which role (scan, events, steering, ...).

Names come from `params.topics`. Where the configured name is absent and the bag has
exactly one topic of the expected type, that one is used and a note says so (ROS2 teams
and other cars name their topics differently).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

from steerfuse.bags import types as T
from steerfuse.bags.reader import Bag
from steerfuse.config import Topics
from steerfuse.errors import SteerfuseError

log = logging.getLogger(__name__)

EXPECTED: dict[str, tuple[str, ...]] = {
    "scan": (T.LASER_SCAN,),
    "events": (T.EVENT_ARRAY, T.EVENT_PACKET),
    "camera_info": (T.CAMERA_INFO,),
    "ackermann": (T.ACKERMANN_DRIVE_STAMPED,),
    "servo": (T.FLOAT64,),
    "odom": (T.ODOMETRY,),
}


@dataclass
class ResolvedTopics:
    roles: dict[str, str | None]  # role -> topic name (None: absent)
    types: dict[str, str]  # role -> message type
    steering: str  # "ackermann" or "servo"
    notes: list[str] = field(default_factory=list)

    def topic(self, role: str) -> str | None:
        return self.roles.get(role)


def _find(bag: Bag, role: str, configured: str, notes: list[str], *, required: bool) -> str | None:
    expected = EXPECTED[role]
    info = bag.topics.get(configured)
    if info is not None:
        if info.msgtype not in expected:
            raise SteerfuseError(
                f"has type {info.msgtype}, expected {' or '.join(expected)} (topics.{role})",
                file=str(bag.path),
                topic=configured,
            )
        return configured
    candidates = sorted(t for t, i in bag.topics.items() if i.msgtype in expected)
    if len(candidates) == 1:
        note = f"topics.{role}: {configured} is not in the bag; using {candidates[0]}, its only {bag.topics[candidates[0]].msgtype} topic"
        notes.append(note)
        log.warning("%s: %s", bag.path, note)
        return candidates[0]
    if not required:
        return None
    if candidates:
        raise SteerfuseError(
            f"topic not in bag, and several topics have type {' or '.join(expected)} "
            f"({', '.join(candidates)}): set topics.{role}",
            file=str(bag.path),
            topic=configured,
        )
    present = ", ".join(f"{t} ({i.msgtype})" for t, i in sorted(bag.topics.items())) or "none"
    raise SteerfuseError(
        f"topic not in bag, and no topic has type {' or '.join(expected)} (bag has: {present})",
        file=str(bag.path),
        topic=configured,
    )


def _check_definition(bag: Bag, topic: str) -> None:
    info = bag.topics[topic]
    if not info.digest:
        return
    try:
        expected = bag.expected_digest(info.msgtype)
    except Exception:  # a type the store cannot hash: nothing to compare with
        return
    if info.digest != expected:
        raise SteerfuseError(
            f"{info.msgtype} has definition hash {info.digest} in the bag, steerfuse expects "
            f"{expected} (a different message definition)",
            file=str(bag.path),
            topic=topic,
        )


def resolve_topics(bag: Bag, topics: Topics, steering_source: str = "auto") -> ResolvedTopics:
    """Map every role to a topic of `bag`; raise for a missing required one."""
    notes: list[str] = []
    roles: dict[str, str | None] = {
        "scan": _find(bag, "scan", topics.scan, notes, required=True),
        "events": _find(bag, "events", topics.events, notes, required=True),
        "camera_info": _find(bag, "camera_info", topics.camera_info, notes, required=False),
        "odom": _find(bag, "odom", topics.odom, notes, required=False),
    }
    if steering_source == "servo":
        roles["servo"] = _find(bag, "servo", topics.servo, notes, required=True)
        steering = "servo"
    else:
        ack = _find(
            bag, "ackermann", topics.ackermann, notes, required=steering_source == "ackermann"
        )
        roles["ackermann"] = ack
        if ack is not None:
            steering = "ackermann"
        else:
            servo = _find(bag, "servo", topics.servo, notes, required=False)
            if servo is None:
                raise SteerfuseError(
                    f"no steering command: neither {topics.ackermann} "
                    f"({T.ACKERMANN_DRIVE_STAMPED}) nor {topics.servo} ({T.FLOAT64}) is in the bag",
                    file=str(bag.path),
                )
            roles["servo"] = servo
            steering = "servo"
            note = f"steering from the servo command {servo} (no Ackermann topic)"
            notes.append(note)
            log.warning("%s: %s", bag.path, note)
    # the command's speed is the cleansing fallback even when steering comes from the servo
    if "ackermann" not in roles:
        roles["ackermann"] = _find(bag, "ackermann", topics.ackermann, notes, required=False)
    types = {}
    for role, topic in roles.items():
        if topic is not None:
            _check_definition(bag, topic)
            types[role] = bag.topics[topic].msgtype
    return ResolvedTopics(roles=roles, types=types, steering=steering, notes=notes)
