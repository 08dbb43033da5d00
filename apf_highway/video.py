"""Offscreen episode videos from `render_mode="rgb_array"` frames, with the field drawn on the road.

Policy frequency = simulation frequency, so one frame per env step is every simulation frame and
the clip plays in real time at the simulation frequency. The overlay draws each obstacle's field
boundary (obstacle at its focus where the shape says so) through the viewer's own world-to-pixel
transform, the total obstacle force on the ego as an arrow, and a text panel.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from apf_highway import fields
from apf_highway.episode import EpisodeSpec, run_episode
from apf_highway.errors import UsageError
from apf_highway.exports import atomic_write
from apf_highway.highway import simulation_frequency

FORCE_PX_PER_UNIT = 12.0


def _lane_to_world(lane, s: np.ndarray, d: np.ndarray) -> np.ndarray:
    return np.array([lane.position(si, di) for si, di in zip(s, d, strict=True)])


def draw_overlay(frame: np.ndarray, env, driver, label: str) -> np.ndarray:
    """The frame with the driver's last fields, force and a text panel drawn on it (on a
    multi-ego env, each ego's driver's fields; the panel is the first ego's)."""
    image = Image.fromarray(frame)
    draw = ImageDraw.Draw(image)
    core = env.unwrapped
    surface = core.viewer.sim_surface
    for each in getattr(driver, "drivers", [driver])[::-1]:
        decision = _draw_fields(draw, surface, each)
    gap = getattr(getattr(driver, "drivers", [driver])[0], "gap_acceptance", None)
    if gap is not None and gap.committed:  # the route step sees only the cars it must
        label += "  committed"
    return _panel(image, draw, core, decision, label)


def _draw_fields(draw, surface, driver):
    """One driver's last fields, its force and its route drawn; returns its last decision."""
    decision = getattr(driver, "last", None)
    if decision is not None:
        scene = decision.scene
        for i in range(len(scene.obs_sd)):
            ring = fields.boundary(decision.geometry, i, points=48)
            gap = np.sign(ring) * np.array([driver.params.field.length_m,
                                            driver.params.field.width_m])
            sd = scene.obs_sd[i] + ring + gap  # the field starts at the footprint's edge
            world = _lane_to_world(scene.lane, sd[:, 0], sd[:, 1])
            pix = [surface.pos2pix(x, y) for x, y in world]
            inside = decision.eta[i] < 1.0
            draw.line(pix, fill=(220, 40, 40) if inside else (60, 110, 220), width=1)
        start = surface.pos2pix(*scene.position)
        force = decision.force_sd * FORCE_PX_PER_UNIT
        draw.line([start, (start[0] + force[0], start[1] + force[1])], fill=(0, 0, 0), width=2)
        _draw_route(draw, surface, driver, scene.position)
    return decision


def _panel(image, draw, core, decision, label: str) -> np.ndarray:
    """The text panel: the label, the time and the ego's speed and commands."""
    ego = core.vehicle
    accel = decision.accel_mps2 if decision is not None else ego.action.get("acceleration", 0.0)
    steer = decision.steering_rad if decision is not None else ego.action.get("steering", 0.0)
    text = (f"{label}  t={core.time:5.1f}s  v={ego.speed:4.1f}m/s  a={accel:+4.1f}m/s2  "
            f"steer={np.degrees(steer):+4.1f}deg")
    draw.rectangle([0, 0, image.width, 12], fill=(255, 255, 255))
    draw.text((3, 0), text, fill=(0, 0, 0))
    return np.asarray(image)


ROUTE_AHEAD_M = 40.0
"""Length of the route drawn ahead of the ego [m]."""


def _draw_route(draw, surface, driver, position) -> None:
    """On a route: its path ahead (grey) and, when a car's field covers it, how far the ego's
    centre may go before the nearest conflict (a red bar across the path)."""
    route = getattr(driver, "route", None)
    if route is None:
        return
    table = route.table
    s_ego, _ = route.coords(position)
    ahead = table[(table[:, 3] >= s_ego) & (table[:, 3] <= s_ego + ROUTE_AHEAD_M)]
    if len(ahead) >= 2:
        draw.line([surface.pos2pix(x, y) for x, y in ahead[:, :2]], fill=(150, 150, 150),
                  width=1)
    conflict = driver.conflict_m
    if np.isfinite(conflict):
        k = min(int(np.searchsorted(table[:, 3], s_ego + conflict)), len(table) - 1)
        x, y, h = table[k, :3]
        half = table[k, 4] / 2
        ends = [(x - side * half * np.sin(h), y + side * half * np.cos(h)) for side in (-1, 1)]
        draw.line([surface.pos2pix(*p) for p in ends], fill=(220, 0, 0), width=3)


VIDEO_SUFFIXES = (".mp4", ".gif")


def check_video_path(path: Path) -> Path:
    """A video destination checked before any episode runs: .mp4 or .gif, not a folder, in a
    folder that exists or can be made. UsageError otherwise."""
    path = Path(path)
    if path.suffix.lower() not in VIDEO_SUFFIXES:
        raise UsageError(f"--video {str(path)!r} must end in .mp4 or .gif")
    if path.is_dir():
        raise UsageError(f"--video {str(path)!r} is a folder; name a file in it")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UsageError(f"--video {str(path)!r}: cannot create its folder "
                         f"({exc.strerror})") from None
    if not os.access(path.parent, os.W_OK):
        raise UsageError(f"--video {str(path)!r}: its folder is not writable")
    return path


def write_video(path: Path, frames, fps: int) -> None:
    """Write frames to `path` (.mp4 through imageio-ffmpeg's own ffmpeg, or .gif) atomically
    (`exports.atomic_write`: a temporary file renamed over `path` once complete, with the mode of
    any new file), so an interrupted or failed write leaves any earlier file of that name as
    it was."""
    path = check_video_path(path)
    atomic_write(path, path.suffix, lambda tmp: _encode(tmp, frames, fps))


def _encode(path: str, frames, fps: int) -> None:
    """Encode frames into `path`; the writer is closed normally (ffmpeg lets go of the file)
    before an error from the frames is raised."""
    import imageio.v2 as imageio

    if path.lower().endswith(".gif"):
        writer = imageio.get_writer(path, mode="I", duration=1000 / fps, loop=0)
    else:
        writer = imageio.get_writer(path, fps=fps, macro_block_size=1, codec="libx264",
                                    quality=6, ffmpeg_log_level="error")
    try:
        for frame in frames:
            writer.append_data(frame if path.lower().endswith(".gif") else even_sized(frame))
    finally:
        writer.close()


def even_sized(frame: np.ndarray) -> np.ndarray:
    """The frame with its last row and column repeated where its height or width is odd:
    H.264 in yuv420p needs both even (u-turn-v0 renders 789 x 289)."""
    h, w = frame.shape[:2]
    return np.pad(frame, ((0, h % 2), (0, w % 2), (0, 0)), mode="edge") if h % 2 or w % 2 \
        else frame


def record_episode(spec: EpisodeSpec, path: Path, overlay: bool = True):
    """Run one episode and write every simulation frame to `path` (.mp4 or .gif).

    Returns (metrics, timing) with the episode's wall time with recording [s].
    """
    frames: list[np.ndarray] = []

    def on_frame(env, driver):
        frame = env.render()
        frames.append(draw_overlay(frame, env, driver, spec.controller) if overlay else frame)

    path = check_video_path(path)
    t0 = time.perf_counter()
    metrics = run_episode(spec, render=True, on_frame=on_frame)
    fps = simulation_frequency(spec.env)
    write_video(path, frames, fps)
    return metrics, {"frames": len(frames), "fps": fps,
                     "record_wall_s": time.perf_counter() - t0}


def record_comparison(specs: list[EpisodeSpec], out: Path, overlay: bool = True
                      ) -> list[tuple[Path, str]]:
    """One clip per spec, plus a stacked clip of the first two (same seed, same frame rate).
    Returns (path, one-line description) per clip."""
    out = Path(out)
    paths, notes = [], []
    for spec in specs:
        path = out / f"{spec.env}_{spec.controller}_seed{spec.seed}.mp4"
        metrics, _ = record_episode(spec, path, overlay)
        paths.append(path)
        metrics = metrics[0] if isinstance(metrics, list) else metrics  # several egos: the first
        notes.append(f"{spec.controller}: crashed={metrics.crashed} "
                     f"mean_speed={metrics.mean_speed_mps:.1f} m/s "
                     f"lane_changes={metrics.lane_changes}")
    if len(paths) >= 2:
        import imageio.v2 as imageio

        a, b = (imageio.mimread(p, memtest=False) for p in paths[:2])
        n = max(len(a), len(b))
        stacked = out / f"{specs[0].env}_{specs[0].controller}_vs_{specs[1].controller}.mp4"
        write_video(stacked, (np.vstack([a[min(k, len(a) - 1)], b[min(k, len(b) - 1)]])
                              for k in range(n)), simulation_frequency(specs[0].env))
        paths.append(stacked)
        notes.append(f"{specs[0].controller} (top) vs {specs[1].controller} (bottom)")
    return list(zip(paths, notes, strict=True))
