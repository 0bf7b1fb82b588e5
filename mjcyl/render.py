"""Offscreen pictures of the cylinder, and MP4 videos of a trajectory.

Both backends are drawn the same way: a render-only copy of models/ellipse.xml is posed from the
state (θ, x, z) and drawn through the model's `side` camera. The camera follows the body along x
at a fixed height (the XML's track mode would also follow z, which bobs by a − b as it rolls). On
top: a faint stripe where the orientation stripe points at θ_ref, a blob shadow (real shadow maps
cost half the frame rate in software GL), and a HUD of t, θ, θ_ref and τ with a torque bar.
"""

from __future__ import annotations

import math
import queue
import threading
import time
from collections.abc import Iterable, Iterator
from pathlib import Path

import mujoco
import numpy as np

from analytic import EllipticCylinder, Plant
from analytic.cylinder import Bound
from mjcyl import gl
from mjcyl.files import output_file, replacing
from mjcyl.model import Physics, load_model
from mjcyl.timing import CONTROL_DT
from mjcyl.trajectory import Trajectory

WIDTH, HEIGHT = 640, 480
FPS = 30
TARGET_RGBA = (0.98, 0.78, 0.1, 0.35)  # the stripe's color, faint
SHADOW_RGBA = (0.0, 0.0, 0.0, 0.25)
BAR_WIDTH, BAR_HEIGHT = 0.3, 0.025  # torque bar, as fractions of the frame
MAX_SIZE = 4096  # pixels a side: 4K video (3840 x 2160) fits; H.264 level 5.2, what most players decode, ends there
FRAME_RATE = Bound(1.0, 240.0, "frames/s", "a slideshow to a 240 Hz display; past 100 they interpolate the 10 ms steps")
MIN_SLOW_MOTION = 0.01  # 100 x slower than real time: the 0.7 s swing-up alone is 70 s of video


class Renderer:
    """Draws a cylinder at a given state. `frame(...)` returns an (height, width, 3) uint8 array."""

    def __init__(
        self,
        cylinder: EllipticCylinder,
        tau_max: float,
        theta_ref: float,
        width: int = WIDTH,
        height: int = HEIGHT,
    ) -> None:
        if not all(isinstance(n, int) and not isinstance(n, bool) and 16 <= n <= MAX_SIZE for n in (width, height)):
            raise ValueError(
                f"width and height must be ints from 16 to {MAX_SIZE} pixels (4K video fits; H.264 level 5.2, what "
                f"most players decode, ends there), got {width!r} x {height!r}"
            )
        if width % 2 or height % 2:
            raise ValueError(f"width and height must be even (H.264 video), got {width} x {height}")
        gl.check()
        self.cylinder, self.tau_max, self.theta_ref = cylinder, tau_max, float(theta_ref)
        self.width, self.height = width, height
        model = load_model(Plant(cylinder.mass, cylinder.a, cylinder.b, tau_max))  # its geometry is what shows
        model.vis.global_.offwidth = max(width, model.vis.global_.offwidth)
        model.vis.global_.offheight = max(height, model.vis.global_.offheight)
        self.physics = Physics(model)
        self._context = mujoco.GLContext(width, height)
        self._context.make_current()
        self._mjr = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_150)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._mjr)
        self._scene = mujoco.MjvScene(model, maxgeom=64)
        self._scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
        self._option = mujoco.MjvOption()
        self._camera = mujoco.MjvCamera()
        self._camera.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._camera.fixedcamid = model.camera("side").id
        self._viewport = mujoco.MjrRect(0, 0, width, height)
        self._pixels = np.empty((height, width, 3), dtype=np.uint8)
        # The target marker: the stripe as it would lie at θ_ref, a hair in front of the end face,
        # relative to the center; and the shadow's size. Both fixed for the renderer's life.
        stripe = model.geom("stripe")
        self._marker_size = np.array(stripe.size, dtype=float)
        self._marker_rotation = _rotation_y(self.theta_ref)
        self._marker_offset = self._marker_rotation @ (np.array(stripe.pos) - np.array([0.0, 0.0006, 0.0]))
        half_length = model.geom("collision").size[1]
        self._shadow_size = np.array([0.8 * cylinder.a, 1.1 * half_length, 1e-4])
        # The camera's height above the plane with the cylinder at rest on its minor axis.
        self.physics.set_state(0.0, 0.0, 0.0, cylinder.b, 0.0, 0.0)
        self._camera_z = float(self.physics.data.cam_xpos[self._camera.fixedcamid, 2])
        self.frame(0.0, 0.0, cylinder.b, 0.0, 0.0)  # the first draw differs by a shade (floor texture setup)

    def frame(self, theta: float, x: float, z: float, time: float, tau: float, label: str = "") -> np.ndarray:
        """The picture of the cylinder at angle θ [rad] with its center at (x, z) [m], labelled
        with the time [s], the torque τ [N m] applied and, top right, `label` (e.g. "slow motion")."""
        self._context.make_current()
        physics, data = self.physics, self.physics.data
        physics.set_state(theta, 0.0, x, z, 0.0, 0.0)
        camera = self._camera.fixedcamid
        data.cam_xpos[camera, 2] = self._camera_z  # follow x only
        mujoco.mjv_updateScene(
            physics.model, data, self._option, None, self._camera, mujoco.mjtCatBit.mjCAT_ALL, self._scene
        )
        self._add_target_marker(x, z)
        self._add_shadow(x)
        mujoco.mjr_render(self._viewport, self._scene, self._mjr)
        self._draw_hud(theta, time, tau, label)
        mujoco.mjr_readPixels(self._pixels, None, self._viewport, self._mjr)
        return np.flipud(self._pixels).copy()

    def close(self) -> None:
        if self._context is not None:
            self._mjr.free()
            self._context.free()
            self._context = None

    def __enter__(self) -> Renderer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- scene additions ---------------------------------------------------------------------
    def _add_geom(self, kind: int, size, pos, mat, rgba) -> None:
        scene = self._scene
        if scene.ngeom >= scene.maxgeom:
            return
        geom = scene.geoms[scene.ngeom]
        mujoco.mjv_initGeom(
            geom,
            kind,
            np.asarray(size, float),
            np.asarray(pos, float),
            np.asarray(mat, float).ravel(),
            np.asarray(rgba, np.float32),
        )
        geom.category = mujoco.mjtCatBit.mjCAT_DECOR
        scene.ngeom += 1

    def _add_target_marker(self, x: float, z: float) -> None:
        center = np.array([x, 0.0, z])
        position = center + self._marker_offset
        self._add_geom(mujoco.mjtGeom.mjGEOM_BOX, self._marker_size, position, self._marker_rotation, TARGET_RGBA)

    def _add_shadow(self, x: float) -> None:
        """A flat dark ellipse on the floor under the center."""
        self._add_geom(mujoco.mjtGeom.mjGEOM_ELLIPSOID, self._shadow_size, [x, 0.0, 2e-4], np.eye(3), SHADOW_RGBA)

    def _draw_hud(self, theta: float, time: float, tau: float, label: str) -> None:
        mujoco.mjr_overlay(
            mujoco.mjtFont.mjFONT_NORMAL,
            mujoco.mjtGridPos.mjGRID_TOPLEFT,
            self._viewport,
            "time\nangle\ntarget\ntorque",
            f"{time:6.2f} s\n{theta:+7.3f} rad\n{self.theta_ref:+7.3f} rad\n{1e3 * tau:+6.2f} mN m",
            self._mjr,
        )
        if label:
            mujoco.mjr_overlay(
                mujoco.mjtFont.mjFONT_NORMAL, mujoco.mjtGridPos.mjGRID_TOPRIGHT, self._viewport, label, "", self._mjr
            )
        # The torque bar: a track from -τ_max to +τ_max, labelled at its ends, a tick at zero, and a
        # fill from zero to τ.
        w, h = round(BAR_WIDTH * self.width), max(6, round(BAR_HEIGHT * self.height))
        left, bottom = (self.width - w) // 2, round(0.04 * self.height)
        mujoco.mjr_rectangle(mujoco.MjrRect(left, bottom, w, h), 0.15, 0.15, 0.15, 0.55)
        fill = max(-1.0, min(1.0, tau / self.tau_max)) * (w // 2)
        start = left + w // 2 + min(0, round(fill))
        if round(abs(fill)) > 0:
            color = (0.2, 0.75, 0.3) if fill > 0 else (0.85, 0.3, 0.25)
            mujoco.mjr_rectangle(mujoco.MjrRect(start, bottom, round(abs(fill)), h), *color, 0.95)
        mujoco.mjr_rectangle(mujoco.MjrRect(left + w // 2 - 1, bottom - 3, 2, h + 6), 1.0, 1.0, 1.0, 0.9)
        limit = f"{1e3 * self.tau_max:g}"
        for text, rect, grid in (
            (f"-{limit}", mujoco.MjrRect(left - 200, bottom - 4, 200, h + 8), mujoco.mjtGridPos.mjGRID_BOTTOMRIGHT),
            (f"+{limit} mN m", mujoco.MjrRect(left + w, bottom - 4, 200, h + 8), mujoco.mjtGridPos.mjGRID_BOTTOMLEFT),
        ):
            mujoco.mjr_overlay(mujoco.mjtFont.mjFONT_NORMAL, grid, rect, text, "", self._mjr)


def trajectory_frames(
    renderer: Renderer,
    traj: Trajectory,
    fps: float = FPS,
    seconds: float | None = None,
    slow_motion: float | None = None,
) -> Iterator[np.ndarray]:
    """Frames of a trajectory: the first `seconds` (default: all of it) in real time; then, with
    `slow_motion` = s < 1, the manoeuvre (Trajectory.replay_span()) again at s times real time,
    marked as such. Each frame shows the state at its time (interpolated between control steps)
    and the torque held over that step."""
    for t, label in frame_times(traj, fps, seconds, slow_motion):
        yield renderer.frame(*state_at(traj, t), label=label)


def frame_times(
    traj: Trajectory, fps: float = FPS, seconds: float | None = None, slow_motion: float | None = None
) -> list[tuple[float, str]]:
    """The trajectory time [s] and the label of each frame trajectory_frames() yields."""
    end = traj.t[-1] if seconds is None else min(float(seconds), traj.t[-1])
    times = [(k / fps, "") for k in range(max(1, round(end * fps)))]
    if slow_motion is not None:
        label = f"slow motion: {slow_motion:g} x real time"
        span = min(traj.replay_span(), traj.t[-1])
        times += [(k * slow_motion / fps, label) for k in range(max(1, round(span * fps / slow_motion)) + 1)]
    return times


def state_at(traj: Trajectory, t: float) -> tuple[float, float, float, float, float]:
    """(θ, x, z, t, τ) at time t: the states interpolated linearly between the control steps on
    either side, the torque the one held over that step."""
    n = min(max(t / CONTROL_DT, 0.0), len(traj.t) - 1)
    i = min(int(n), len(traj.t) - 2) if len(traj.t) > 1 else 0
    w = n - i

    def at(values: np.ndarray) -> float:
        return float(values[i]) if len(values) == 1 else float((1 - w) * values[i] + w * values[i + 1])

    tau = float(traj.tau[min(i, len(traj.tau) - 1)]) if len(traj.tau) else 0.0
    return at(traj.theta), at(traj.x), at(traj.z), t, tau


def render_video(
    traj: Trajectory,
    cylinder: EllipticCylinder,
    tau_max: float,
    path: str | Path,
    fps: float = FPS,
    seconds: float | None = None,
    width: int = WIDTH,
    height: int = HEIGHT,
    progress: bool = True,
    slow_motion: float | None = None,
) -> dict:
    """Render a trajectory to an MP4: `seconds` (default Trajectory.manoeuvre_end()) in real time,
    then, with `slow_motion` = s in [0.01, 1), the manoeuvre again at s times real time. The path is
    checked (and its missing folders made) before any frame is drawn. Returns what was written:
    path, frames, seconds (of video), fps, width, height, render_fps, slow_motion."""
    fps = FRAME_RATE.check("fps", fps)
    # seconds has no upper end: the video stops with the trajectory
    if seconds is not None and not (math.isfinite(seconds) and seconds > 0):
        raise ValueError(f"seconds must be > 0, got {seconds!r}")
    if slow_motion is not None and not (math.isfinite(slow_motion) and MIN_SLOW_MOTION <= slow_motion < 1):
        raise ValueError(
            f"slow_motion must be between 0 and 1 (a fraction of real time), at least {MIN_SLOW_MOTION:g} (100 x "
            f"slower makes the 0.7 s swing-up 70 s of video), got {slow_motion!r}"
        )
    path, _ = output_file(path, ".mp4")
    seconds = traj.manoeuvre_end() if seconds is None else seconds
    total = len(frame_times(traj, fps, seconds, slow_motion))
    start = time.perf_counter()
    with Renderer(cylinder, tau_max, traj.theta_ref, width, height) as renderer:
        frames = trajectory_frames(renderer, traj, fps, seconds, slow_motion)
        if progress:
            from tqdm import tqdm

            with tqdm(frames, total=total, unit="frame", desc="render", leave=False) as bar:
                count = write_video(path, bar, fps)  # the bar's line is cleared if this raises
        else:
            count = write_video(path, frames, fps)
    wall = time.perf_counter() - start
    return {
        "path": str(path.resolve()),
        "frames": count,
        "seconds": count / fps,
        "fps": fps,
        "width": width,
        "height": height,
        "render_fps": count / wall,
        "slow_motion": slow_motion,
    }


def _rotation_y(angle: float) -> np.ndarray:
    """MuJoCo's rotation about +y (the hinge `roll`): body x goes to (cos, 0, −sin)."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def write_video(path: str | Path, frames: Iterable[np.ndarray], fps: float = FPS) -> int:
    """Encode frames as H.264 MP4 (imageio-ffmpeg's bundled ffmpeg); returns the frame count. The
    video is written beside `path` and renamed onto it when whole: a failed encode leaves neither half
    a video under the name nor harms the one there before.

    A thread feeds ffmpeg while the caller renders the next frames: a frame is far larger than the
    pipe's buffer, so feeding it from the rendering thread would leave one core idle at a time."""
    path, _ = output_file(path)
    frames = iter(frames)
    first = next(frames, None)
    if first is None:
        raise ValueError("no frames to write")
    with replacing(path) as temp:
        return _encode(temp, _chain(first, frames), first.shape[:2], fps, path)


def _encode(path: Path, frames: Iterator[np.ndarray], size: tuple[int, int], fps: float, name: Path) -> int:
    """Frames of `size` (height, width) into the MP4 at `path`; errors say `name`, the file meant."""
    import imageio_ffmpeg

    height, width = size
    writer = imageio_ffmpeg.write_frames(
        str(path),
        (width, height),
        fps=fps,
        codec="libx264",
        quality=7,  # crf 15: sharp edges on flat colors
        macro_block_size=2,  # any even size, no rescaling
        ffmpeg_log_level="error",
        # superfast on one thread: measured fastest beside software GL on 2 cores (scripts/bench_render.py)
        output_params=["-preset", "superfast", "-threads", "1"],
    )
    writer.send(None)  # start ffmpeg
    pending: queue.Queue = queue.Queue(maxsize=8)
    failed: list[BaseException] = []

    def feed() -> None:
        try:
            while (frame := pending.get()) is not None:
                writer.send(frame)
        except BaseException as error:  # handed to the caller below
            failed.append(error)
            while pending.get() is not None:  # drain, so the producer never blocks
                pass

    feeder = threading.Thread(target=feed, name="mjcyl-video", daemon=True)
    feeder.start()
    count = 0
    try:
        for frame in frames:
            if failed:
                break
            pending.put(np.ascontiguousarray(frame))
            count += 1
    finally:
        pending.put(None)
        feeder.join()
        writer.close()
    if failed:
        raise RuntimeError(f"writing {str(name)!r} failed: {failed[0]}") from failed[0]
    return count


def _chain(first: np.ndarray, rest: Iterator[np.ndarray]) -> Iterator[np.ndarray]:
    yield first
    yield from rest
