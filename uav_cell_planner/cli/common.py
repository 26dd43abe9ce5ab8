"""Pieces shared by the console entry points: scenario arguments and user-error handling."""
from __future__ import annotations

import argparse
import os
import sys
from typing import Callable, NoReturn

from ..core import OBJECTIVES, SMOOTHING, DEFAULT_MISSION, Scenario, ScenarioError, random_layout
from ..scenario_file import load_scenario

#: Exit code of a user error (bad input, infeasible mission), as argparse uses it.
EXIT_USAGE = 2


def add_scenario_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``SCENARIO`` / ``--random-layout --seed --mbs --ues`` and ``--objective`` to ``parser``."""
    parser.add_argument("scenario", nargs="?", help="scenario file (YAML or JSON, keys of doc/model.md)")
    parser.add_argument("--objective", choices=list(OBJECTIVES), default="pf", help="reward to maximise (default: pf)")
    parser.add_argument("--smoothing", choices=list(SMOOTHING), default="bezier", help="flown trajectory (default: bezier)")
    parser.add_argument("--random-layout", action="store_true", help="use a seeded random layout on the default mission")
    parser.add_argument("--seed", type=int, default=1, help="seed of --random-layout (default: 1)")
    parser.add_argument("--mbs", type=int, default=4, help="MBS count of --random-layout (default: 4)")
    parser.add_argument("--ues", type=int, default=100, help="UE count of --random-layout (default: 100)")
    parser.add_argument("--duration", type=float, help="override the mission duration T, s")
    parser.add_argument("--grid-step", type=float, help="override the grid step, m (start and goal must stay grid points)")


def scenario_from_args(args: argparse.Namespace) -> Scenario:
    """The scenario the arguments name: a file, or a random layout on the default mission."""
    if args.random_layout == bool(args.scenario):
        raise ScenarioError("give either a SCENARIO file or --random-layout, not both and not neither")
    if args.scenario:
        scenario = load_scenario(args.scenario)
    else:
        mission = DEFAULT_MISSION
        layout = random_layout(args.seed, args.mbs, args.ues, mission.area)
        scenario = Scenario(mission=mission, layout=layout, meta={"seed": args.seed})
    changes = {k: v for k, v in (("duration", args.duration), ("grid_step", getattr(args, "grid_step", None)))
               if v is not None}
    if changes:
        scenario = Scenario(scenario.mission.replace(**changes), scenario.layout, scenario.meta)
    return scenario


#: Exit code when stdout was closed before everything was written (``... | head``): 128 + SIGPIPE,
#: what a tool that the signal ends reports.
EXIT_BROKEN_PIPE = 141


def print_error(message: str) -> None:
    """Print one line ``<prog>: error: <message>`` on stderr (the caller picks the exit code)."""
    prog = sys.argv[0].rsplit("/", 1)[-1] if sys.argv and sys.argv[0] else "uav-cell"
    print(f"{prog}: error: {' '.join(str(message).split())}", file=sys.stderr)


def fail(message: str, code: int = EXIT_USAGE) -> NoReturn:
    """Print one line ``<prog>: error: <message>`` on stderr and exit with ``code``."""
    print_error(message)
    raise SystemExit(code)


class OneLineParser(argparse.ArgumentParser):
    """argparse with its errors as one stderr line (exit 2) instead of usage + message."""

    def error(self, message: str) -> NoReturn:
        fail(message)


def run_cli(body: Callable[[], int]) -> int:
    """Run ``body``; a :class:`ScenarioError` becomes exit 2 with one line on stderr, never a traceback.

    A closed stdout (``| head``) ends the command quietly with :data:`EXIT_BROKEN_PIPE`.
    """
    try:
        try:
            code = body()
            sys.stdout.flush()  # a closed pipe shows here at the latest, not at interpreter exit
            return code
        except ScenarioError as err:
            fail(str(err))
        except KeyboardInterrupt:
            return 130
    except BrokenPipeError:
        _silence_stdout()
        return EXIT_BROKEN_PIPE


def _silence_stdout() -> None:
    """Point stdout at /dev/null, so that the interpreter's final flush does not fail again."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError):
        pass
