"""The `mjcyl` command line: each command's parser and handler are in mjcyl.commands."""

from __future__ import annotations

import argparse
import os
import sys

from mjcyl.commands import COMMANDS


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="mjcyl",
        description="An elliptical cylinder rolling on a plane under a torque of at most 1e-3 N m: play, train, "
        "render and study its controllers on the analytic and the MuJoCo backend.",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    for command in COMMANDS:
        command.add(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "policy", None) and args.controller not in ("dqn", "sac", "td3", "ppo"):
        parser.error("--policy is for the trained controllers: --controller dqn, sac, td3 or ppo")
    if getattr(args, "levels", 3) != 3 and args.controller != "dp":
        parser.error("--levels is for --controller dp")
    if getattr(args, "trust_policy", False) and not args.policy:
        parser.error("--trust-policy is for a --policy file")
    try:
        return args.run(args)
    except (ValueError, FileNotFoundError, FileExistsError, RuntimeError) as exc:
        print(f"mjcyl {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        hint = "; best.zip holds the best policy so far, --resume goes on from the last checkpoint"
        print(f"\nmjcyl {args.command}: interrupted{hint if args.command == 'train' else ''}", file=sys.stderr)
        return 130
    except OSError as exc:  # a disk full, a folder removed under a run: one line, not a traceback
        print(f"mjcyl {args.command}: error: {exc.strerror or exc}: {exc.filename or ''}".rstrip(": "), file=sys.stderr)
        return 2
    except MemoryError:
        print(f"mjcyl {args.command}: error: out of memory (a value too large for this machine?)", file=sys.stderr)
        return 2
    except Exception as exc:  # what no check foresaw: still one line; MJCYL_DEBUG=1 shows where it came from
        if os.environ.get("MJCYL_DEBUG"):
            raise
        where = "unforeseen; MJCYL_DEBUG=1 shows the traceback"
        print(f"mjcyl {args.command}: error: {type(exc).__name__}: {exc} ({where})", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
