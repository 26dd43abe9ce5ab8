"""``uav-cell-replay --publish``: a planner log's messages published on ROS again.

:func:`publish` works like ``ros2 bag play``: every selected topic gets a publisher with the
reliability and durability recorded in its ``offered_qos_profiles`` (latched topics transient
local) and a history deep enough for every message of the topic in one pass (a burst recorded
with depth 1 is not overwritten before the subscribers take it); it waits (bounded) until
subscribers are matched, then sends the recorded CDR bytes at their recorded log-time spacing
divided by ``rate``, and before it ends waits until the reliable subscribers acknowledged them.
"""
from __future__ import annotations

import signal
import time
from dataclasses import dataclass, replace
from typing import Any, Callable, Iterable, Mapping, Sequence

import rclpy
from rclpy.duration import Duration
from rclpy.signals import SignalHandlerOptions

from ...log.contents import LogContents
from ...log.rosbag2_format import Qos
from ...log.topics import topic_qos
from .codec import format_time, message_class, qos_profile


@dataclass
class PublishOptions:
    """Options of :func:`publish` (the ``ros2 bag play`` ones that matter here).

    :param wait_s: longest wait for matched subscribers before the first message, s (0: do not wait).
    :param wait_topics: topics that must each have a matched subscriber; ``None``: every topic of
        ``topics`` when given, else any one topic (then until no new topic matched for ``settle_s``).
    :param settle_s: in the "any topic" case, how long the set of matched topics must stay unchanged, s.
    :param delay_s: a further sleep after the wait, s (``ros2 bag play --delay``).
    :param hold_s: how long the publishers stay after the last message (for late joiners of latched topics), s.
    """

    rate: float = 1.0
    topics: Iterable[str] | None = None
    loop: bool = False
    start_offset_s: float = 0.0
    delay_s: float = 0.0
    hold_s: float = 1.0
    wait_s: float = 10.0
    wait_topics: Iterable[str] | None = None
    settle_s: float = 0.5


class NoSubscriberError(RuntimeError):
    """Nobody subscribed in time (:attr:`PublishOptions.wait_s`); nothing was published."""


#: Longest wait for the reliable subscribers' acknowledgements after the last message, s.
ACK_TIMEOUT_S = 5.0


def playback_qos(recorded: Qos, count: int) -> Qos:
    """The recorded offer (reliability, durability) with a history of at least ``count`` messages.

    ``ros2 bag play`` keeps the recorded policies that decide compatibility and replaces the
    history (depth 10); here the depth holds every message of the topic in one pass, so a burst
    is not overwritten in the writer before a reliable subscriber has it. A late joiner of a
    latched topic gets up to that many messages (its own depth decides how many it keeps).
    """
    return replace(recorded, depth=max(1, recorded.depth, count))


def _absolute(topic: str) -> str:
    return topic if topic.startswith("/") else "/" + topic


def wait_for_subscribers(publishers: Mapping[str, Any], required: Sequence[str] | None, timeout_s: float,
                         settle_s: float = 0.5, poll_s: float = 0.01) -> list[str]:
    """Wait until subscribers are matched; returns the topics that have one.

    :param publishers: topic -> rclpy publisher.
    :param required: topics that must each have a matched subscriber; ``None``: any one, then
        until no new topic matched for ``settle_s`` (the other endpoints of a discovered node
        arrive within milliseconds of the first).
    :param timeout_s: bound of the whole wait, s.
    :raises NoSubscriberError: a required topic (or, with ``required=None``, every topic) has no
        matched subscriber after ``timeout_s``; the message names them.
    """
    deadline = time.monotonic() + timeout_s
    matched: list[str] = []
    changed = time.monotonic()
    while True:
        now_matched = [t for t, pub in publishers.items() if pub.get_subscription_count() > 0]
        now = time.monotonic()
        if now_matched != matched:
            matched, changed = now_matched, now
        if required is not None and all(t in matched for t in required):
            return matched
        if required is None and matched and (now - changed >= settle_s or len(matched) == len(publishers)):
            return matched
        if now >= deadline:
            if required is None and matched:
                return matched
            missing = [t for t in (required if required is not None else publishers) if t not in matched]
            what = "any of" if required is None else "on"
            raise NoSubscriberError(f"no subscriber matched {what} {', '.join(missing)} within {timeout_s:g} s; "
                                    f"nothing published (start the subscriber first, or raise --wait)")
        time.sleep(poll_s)


def publish(contents: LogContents, options: PublishOptions,
            echo: Callable[[str], Any] | None = None) -> int:
    """Publish the recorded messages on ROS; returns how many were published.

    :raises ValueError: bad options or topics not in the log.
    :raises NoSubscriberError: nobody subscribed within ``options.wait_s`` (see :func:`wait_for_subscribers`).
    """
    if not options.rate > 0:
        raise ValueError(f"--rate must be > 0, got {options.rate!r}")
    if options.start_offset_s < 0:
        raise ValueError(f"--start-offset must be >= 0 s, got {options.start_offset_s!r}")
    if not options.wait_s >= 0:
        raise ValueError(f"--wait must be >= 0 s, got {options.wait_s!r}")
    known = contents.topics()
    wanted = list(known) if options.topics is None else [_absolute(t) for t in options.topics]
    required = None if options.wait_topics is None and options.topics is None else \
        [_absolute(t) for t in (options.wait_topics if options.wait_topics is not None else wanted)]
    missing = [t for t in wanted + (required or []) if t not in known]
    if missing:
        raise ValueError(f"topics {missing} are not in the log (it has {sorted(known)})")
    if required is not None and any(t not in wanted for t in required):
        raise ValueError(f"--wait-for topics {[t for t in required if t not in wanted]} are not published")
    messages = sorted((m for m in contents.messages if m.topic in wanted), key=lambda m: m.log_time_ns)
    if not messages:
        return 0
    begin = messages[0].log_time_ns + int(round(options.start_offset_s * 1e9))
    messages = [m for m in messages if m.log_time_ns >= begin]
    counts = {t: sum(m.topic == t for m in messages) for t in wanted}
    qos = {t: playback_qos(q, counts.get(t, 0)) for t, q in topic_qos(contents).items()}
    # Our own handlers: SIGINT/SIGTERM end the replay between two messages, not inside rcl.
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    previous = {sig: signal.signal(sig, _interrupt) for sig in (signal.SIGINT, signal.SIGTERM)}
    published = 0
    try:
        node = rclpy.create_node("uav_cell_replay")
        pubs = {t: node.create_publisher(message_class(known[t]), t, qos_profile(qos[t])) for t in wanted}
        if options.wait_s > 0:
            matched = wait_for_subscribers(pubs, required, options.wait_s, options.settle_s)
            if echo:
                echo(f"subscribers matched on {', '.join(matched)}")
        time.sleep(options.delay_s)
        while True:
            wall0 = time.monotonic()
            for msg in messages:
                due = wall0 + (msg.log_time_ns - begin) / 1e9 / options.rate
                pause = due - time.monotonic()
                if pause > 0:
                    time.sleep(pause)
                pubs[msg.topic].publish(msg.data)
                published += 1
                if echo:
                    echo(f"{msg.topic} at {format_time(msg.log_time_ns)}")
            if not options.loop:
                break
        for topic, pub in pubs.items():  # delivered before the publishers go (reliable ones acknowledge)
            if qos[topic].reliable and pub.get_subscription_count() > 0:
                pub.wait_for_all_acked(Duration(seconds=ACK_TIMEOUT_S))
        time.sleep(options.hold_s)
        node.destroy_node()
    except KeyboardInterrupt:
        if echo:
            echo("interrupted")
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        rclpy.try_shutdown()
    return published


def _interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt
