"""`mjcyl render`: one episode of a controller as an MP4."""

from __future__ import annotations

import argparse

from mjcyl import gl
from mjcyl.commands.demo import DEMO_SLOW_MOTION
from mjcyl.commands.options import (
    CREATES,
    add_episode_options,
    episode,
    fraction,
    output_path,
    plant_of,
    positive,
    positive_int,
)


def run(args: argparse.Namespace) -> int:
    output_path(args, args.out, ".mp4")
    gl.check()
    from mjcyl.evaluate import table
    from mjcyl.render import render_video

    result, traj = episode(args)
    video = render_video(
        traj,
        plant_of(result).cylinder,
        result["tau_max"],
        args.out,
        fps=args.fps,
        seconds=args.seconds,
        width=args.width,
        height=args.height,
        slow_motion=args.slow_motion,
    )
    print(table(result))
    print(
        f"wrote {video['path']}: {video['seconds']:.2f} s, {video['frames']} frames at {video['fps']:g} fps, "
        f"{video['width']} x {video['height']}, rendered at {video['render_fps']:.0f} frames/s"
    )
    return 1 if result.get("failed") else 0  # the controller failed: the episode was cut there


def add(sub: argparse._SubParsersAction) -> None:
    rd = sub.add_parser(
        "render",
        help="run a controller for one episode and write an MP4 of it",
        description="Run a controller for one episode and write an H.264 MP4 of it, drawn offscreen (EGL).",
    )
    add_episode_options(rd)
    rd.add_argument(
        "--out", default="rollout.mp4", metavar="FILE", help=f"the MP4 to write (default rollout.mp4; {CREATES})"
    )
    rd.add_argument(
        "--seconds", type=positive, help="span shown in real time (default: the manoeuvre and a hold, >= 3 s)"
    )
    rd.add_argument(
        "--slow-motion",
        type=fraction,
        metavar="S",
        help="then replay the manoeuvre at S times real time, marked as such "
        f"(default: no replay; the demo's: {DEMO_SLOW_MOTION:g})",
    )
    rd.add_argument("--fps", type=positive, default=30.0, help="frames per second of video (default 30)")
    rd.add_argument("--width", type=positive_int, default=640, help="pixels (default 640)")
    rd.add_argument("--height", type=positive_int, default=480, help="pixels (default 480)")
    rd.set_defaults(run=run)
