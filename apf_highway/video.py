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
from apf_highway.highway import simulation_frequency

FORCE_PX_PER_UNIT = 12.0


def _lane_to_world(lane, s: np.ndarray, d: np.ndarray) -> np.ndarray:
    return np.array([lane.position(si, di) for si, di in zip(s, d, strict=True)])


def draw_overlay(frame: np.ndarray, env, driver, label: str) -> np.ndarray:
    """The frame with the driver's last fields, force and a text panel drawn on it."""
    image = Image.fromarray(frame)
    draw = ImageDraw.Draw(image)
    core = env.unwrapped
    surface = core.viewer.sim_surface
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
    ego = core.vehicle
    accel = decision.accel_mps2 if decision is not None else ego.action.get("acceleration", 0.0)
    steer = decision.steering_rad if decision is not None else ego.action.get("steering", 0.0)
    text = (f"{label}  t={core.time:5.1f}s  v={ego.speed:4.1f}m/s  a={accel:+4.1f}m/s2  "
            f"steer={np.degrees(steer):+4.1f}deg")
    draw.rectangle([0, 0, image.width, 12], fill=(255, 255, 255))
    draw.text((3, 0), text, fill=(0, 0, 0))
    return np.asarray(image)


def _writer(path: Path, fps: int):
    import imageio.v2 as imageio

    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix.lower() == ".gif":
        return imageio.get_writer(path, mode="I", duration=1000 / fps, loop=0)
    return imageio.get_writer(path, fps=fps, macro_block_size=1, codec="libx264", quality=6)


def record_episode(spec: EpisodeSpec, path: Path, overlay: bool = True):
    """Run one episode and write every simulation frame to `path` (.mp4 or .gif).

    Returns (metrics, timing) with the episode's wall time with recording [s].
    """
    os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")
    frames: list[np.ndarray] = []

    def on_frame(env, driver):
        frame = env.render()
        frames.append(draw_overlay(frame, env, driver, spec.controller) if overlay else frame)

    t0 = time.perf_counter()
    metrics = run_episode(spec, render=True, on_frame=on_frame)
    fps = simulation_frequency(spec.env)
    with _writer(Path(path), fps) as writer:
        for frame in frames:
            writer.append_data(frame)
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
        notes.append(f"{spec.controller}: crashed={metrics.crashed} "
                     f"mean_speed={metrics.mean_speed_mps:.1f} m/s "
                     f"lane_changes={metrics.lane_changes}")
    if len(paths) >= 2:
        import imageio.v2 as imageio

        a, b = (imageio.mimread(p, memtest=False) for p in paths[:2])
        n = max(len(a), len(b))
        stacked = out / f"{specs[0].env}_{specs[0].controller}_vs_{specs[1].controller}.mp4"
        with _writer(stacked, simulation_frequency(specs[0].env)) as writer:
            for k in range(n):
                writer.append_data(np.vstack([a[min(k, len(a) - 1)], b[min(k, len(b) - 1)]]))
        paths.append(stacked)
        notes.append(f"{specs[0].controller} (top) vs {specs[1].controller} (bottom)")
    return list(zip(paths, notes, strict=True))
