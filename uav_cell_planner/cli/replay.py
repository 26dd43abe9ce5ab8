"""``uav-cell-replay FILE.mcap``: summary, offline check, ROS re-publication and recovery of a planner log.

Every chunk of the file is checked against its CRC, and every other part the format protects
(see :mod:`uav_cell_planner.log.reader`): damage is named (where, why, how many messages lost),
never read as data, and never a traceback.

Exit codes, one per outcome (with one line on stderr for each but 0 and 1):

- 0: success (``--summary``/``--check``: the file is complete and intact, every plan reproduced;
  ``--recover``: OUT written, with every intact message; what was dropped is listed on stdout);
- 1: ``--check`` found a plan that is not reproduced, or the log has no plan;
- 2: user error: bad option, missing or unreadable file, not an MCAP file, OUT not writable;
- 3: the file is damaged (``--summary``, ``--check``; takes precedence over 1);
- 4: the file is truncated, it ends before its footer (``--summary``, ``--check``; 1 takes precedence);
- 5: ``--recover`` found no intact message to recover (OUT is not written);
- 6: ``--publish``: no subscriber matched within ``--wait`` seconds, nothing was published;
- 141: stdout was closed early (``uav-cell-replay FILE | head``), nothing more is written.
"""
from __future__ import annotations

import argparse
import signal
import sys
from typing import Any, TextIO

from ..log.contents import LogContents
from ..log.reader import LogReadError, read_log
from ..log.recorder import RecorderError
from ..log.recover import NothingRecoveredError, recover
from ..ros.flight_log.check import check_lines
from ..ros.flight_log.replay import NoSubscriberError, PublishOptions, publish
from ..ros.flight_log.summary import summary_lines
from .common import fail, print_error, run_cli

EXIT_OK = 0
EXIT_DIFFERS = 1
EXIT_USAGE = 2
EXIT_DAMAGED = 3
EXIT_TRUNCATED = 4
EXIT_NOTHING_RECOVERED = 5
EXIT_NO_SUBSCRIBER = 6


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="uav-cell-replay", description=__doc__.split("\n")[0])
    p.add_argument("file", help="MCAP log written by the planner")
    p.add_argument("--summary", action="store_true", help="state, topics, counts, time span and the plans (default)")
    p.add_argument("--check", action="store_true",
                   help="re-plan every recorded plan offline; exit 1 if any differs (3 damaged, 4 truncated)")
    p.add_argument("--publish", action="store_true", help="re-publish the recorded topics on ROS, like ros2 bag play")
    p.add_argument("--recover", metavar="OUT",
                   help="rewrite a truncated or damaged log into a valid MCAP file OUT with every intact message")
    p.add_argument("--rate", type=float, default=1.0, help="--publish speed factor (default 1)")
    p.add_argument("--topics", nargs="+", metavar="TOPIC", help="--publish only these topics (default: all)")
    p.add_argument("--loop", action="store_true", help="--publish in a loop until Ctrl-C")
    p.add_argument("--start-offset", type=float, default=0.0, metavar="S",
                   help="--publish starting S seconds after the first message")
    p.add_argument("--wait", type=float, default=10.0, metavar="S",
                   help="--publish: wait up to S seconds for matched subscribers before the first message, "
                        "exit 6 if there are none (default 10; 0: publish at once)")
    p.add_argument("--wait-for", nargs="+", metavar="TOPIC",
                   help="--publish: the topics that must each have a subscriber (default: every --topics topic, "
                        "or else any one topic)")
    p.add_argument("--delay", type=float, default=0.0, metavar="S",
                   help="--publish: sleep S more seconds after the wait for subscribers")
    p.add_argument("--hold", type=float, default=1.0, metavar="S",
                   help="--publish: keep the publishers S seconds after the last message (default 1)")
    p.add_argument("-v", "--verbose", action="store_true", help="--publish: print every message")
    return p


def write_lines(lines: list[str], out: TextIO) -> None:
    """Print each line to ``out``."""
    for line in lines:
        print(line, file=out)


def _lost(contents: LogContents) -> str:
    lost = contents.messages_lost
    return "an unknown number of messages" if lost is None else f"{lost} message{'s' * (lost != 1)}"


def recover_lines(contents: LogContents, source: str, target: str) -> list[str]:
    """What ``--recover`` kept and what it dropped (how many messages and bytes, and why)."""
    lines = [f"recovered {len(contents.messages)} messages on {len(contents.channels)} topics from {source} "
             f"into {target}"]
    if contents.truncated:
        lines.append(f"  the input is truncated: {contents.stop_reason}")
    for damage in contents.damage:
        lines.append(f"  dropped: {damage.describe()}")
    if contents.damage:
        lines.append(f"  in all {_lost(contents)} lost and {contents.bytes_damaged} damaged bytes dropped")
    return lines


def _state_code(contents: LogContents, name: str) -> int:
    """EXIT_DAMAGED / EXIT_TRUNCATED with one line on stderr, or EXIT_OK for a complete, intact file."""
    if contents.damaged:
        first = contents.damage[0].describe()
        more = f" (and {len(contents.damage) - 1} more damaged parts)" if len(contents.damage) > 1 else ""
        print_error(f"{name} is damaged: {first}{more}; {_lost(contents)} lost in all; --recover keeps what is intact")
        return EXIT_DAMAGED
    if contents.truncated:
        print_error(f"{name} is truncated: {contents.stop_reason}; --recover rewrites it into a complete file")
        return EXIT_TRUNCATED
    return EXIT_OK


def _body(argv: list[str] | None) -> int:
    args = build_parser().parse_args(argv)
    if args.recover:
        try:
            kept = recover(args.file, args.recover)
        except NothingRecoveredError as err:
            fail(str(err), EXIT_NOTHING_RECOVERED)
        except (LogReadError, RecorderError) as err:
            fail(str(err))
        write_lines(recover_lines(kept, args.file, args.recover), sys.stdout)
        if not (args.summary or args.check or args.publish):
            return EXIT_OK
    try:
        contents = read_log(args.file)
    except LogReadError as err:
        fail(str(err))
    code = EXIT_OK
    if args.summary or not (args.check or args.publish or args.recover):
        write_lines(summary_lines(contents, args.file), sys.stdout)
    if args.check:
        ok, lines = check_lines(contents)
        write_lines(lines, sys.stdout)
        code = EXIT_OK if ok else EXIT_DIFFERS
    if args.summary or args.check or not (args.publish or args.recover):
        state = _state_code(contents, args.file)
        code = state if state == EXIT_DAMAGED or code == EXIT_OK else code
    if args.publish:
        if not contents.complete and not (args.summary or args.check):
            print_error(f"{args.file}: {contents.state()}; publishing what is intact")
        options = PublishOptions(rate=args.rate, topics=args.topics, loop=args.loop,
                                 start_offset_s=args.start_offset, delay_s=args.delay, hold_s=args.hold,
                                 wait_s=args.wait, wait_topics=args.wait_for)
        try:
            count = publish(contents, options, echo=print if args.verbose else None)
        except ValueError as err:
            fail(str(err))
        except NoSubscriberError as err:
            fail(str(err), EXIT_NO_SUBSCRIBER)
        print(f"published {count} messages")
    return code


def main(argv: list[str] | None = None) -> int:
    """Console entry point ``uav-cell-replay``. SIGTERM stops it as SIGINT does, at any moment (before
    ``--publish`` has begun: exit 130; while it publishes: the count, exit 0), never with a traceback."""
    previous = signal.signal(signal.SIGTERM, _terminate)
    try:
        return run_cli(lambda: _body(argv))
    finally:
        signal.signal(signal.SIGTERM, previous)


def _terminate(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt


if __name__ == "__main__":
    sys.exit(main())
