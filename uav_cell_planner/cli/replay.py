"""``uav-cell-replay FILE.mcap``: summary, offline check, ROS re-publication and recovery of a planner log.

Exit codes: 0 success; 1 ``--check`` found a plan that is not reproduced (or the log has no
plan); 2 user error (missing file, not an MCAP file, bad option), one line on stderr.
"""
from __future__ import annotations

import argparse
import sys

from ..log.reader import LogReadError, read_log
from ..log.recorder import RecorderError, recover
from ..log.replay import PublishOptions, check_lines, publish, summary_lines, write_lines
from .common import fail, run_cli


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="uav-cell-replay", description=__doc__.split("\n")[0])
    p.add_argument("file", help="MCAP log written by the planner")
    p.add_argument("--summary", action="store_true", help="topics, counts, time span and the plans (default)")
    p.add_argument("--check", action="store_true",
                   help="re-plan every recorded plan offline; exit 1 if any differs")
    p.add_argument("--publish", action="store_true", help="re-publish the recorded topics on ROS, like ros2 bag play")
    p.add_argument("--recover", metavar="OUT", help="rewrite a truncated log into a valid MCAP file OUT")
    p.add_argument("--rate", type=float, default=1.0, help="--publish speed factor (default 1)")
    p.add_argument("--topics", nargs="+", metavar="TOPIC", help="--publish only these topics (default: all)")
    p.add_argument("--loop", action="store_true", help="--publish in a loop until Ctrl-C")
    p.add_argument("--start-offset", type=float, default=0.0, metavar="S",
                   help="--publish starting S seconds after the first message")
    p.add_argument("--delay", type=float, default=0.0, metavar="S",
                   help="--publish: wait S seconds after creating the publishers (discovery)")
    p.add_argument("--hold", type=float, default=1.0, metavar="S",
                   help="--publish: keep the publishers S seconds after the last message (default 1)")
    p.add_argument("-v", "--verbose", action="store_true", help="--publish: print every message")
    return p


def _body(argv: list[str] | None) -> int:
    args = build_parser().parse_args(argv)
    code = 0
    if args.recover:
        try:
            kept = recover(args.file, args.recover)
        except (LogReadError, RecorderError) as err:
            fail(str(err))
        state = f"truncated ({kept.stop_reason})" if kept.truncated else "complete"
        print(f"recovered {len(kept.messages)} messages on {len(kept.channels)} topics from {args.file} "
              f"({state}) into {args.recover}")
    try:
        contents = read_log(args.file)
    except LogReadError as err:
        fail(str(err))
    if args.summary or not (args.check or args.publish or args.recover):
        write_lines(summary_lines(contents, args.file), sys.stdout)
    if args.check:
        ok, lines = check_lines(contents)
        write_lines(lines, sys.stdout)
        code = 0 if ok else 1
    if args.publish:
        options = PublishOptions(rate=args.rate, topics=args.topics, loop=args.loop,
                                 start_offset_s=args.start_offset, delay_s=args.delay, hold_s=args.hold)
        try:
            count = publish(contents, options, echo=print if args.verbose else None)
        except ValueError as err:
            fail(str(err))
        print(f"published {count} messages")
    return code


def main(argv: list[str] | None = None) -> int:
    """Console entry point ``uav-cell-replay``."""
    return run_cli(lambda: _body(argv))


if __name__ == "__main__":
    sys.exit(main())
