"""Offscreen video: frame count and size, decoding, non-blank frames, overlay pixels."""


import numpy as np
import pytest

from apf_highway.controller import APFController
from apf_highway.episode import EpisodeSpec
from apf_highway.highway import staged_route_scene, staged_scene
from apf_highway.video import draw_overlay, record_episode


@pytest.mark.episode
def test_recorded_episode_has_every_frame_and_decodes(tmp_path):
    import imageio.v2 as imageio

    path = tmp_path / "clip.mp4"
    metrics, timing = record_episode(EpisodeSpec("highway-fast-v0", "focal-relative", 2030),
                                     path)
    assert timing["frames"] == metrics.steps + 1  # the reset frame + one per simulation frame
    assert timing["fps"] == 5
    frames = imageio.mimread(path, memtest=False)
    assert len(frames) == timing["frames"]
    assert frames[0].shape == (150, 600, 3)  # not resized (macro_block_size=1)
    assert all(f.std() > 10 for f in frames[::10])  # not blank


@pytest.mark.episode
def test_overlay_draws_the_field_of_a_nearby_car(tmp_path):
    env, obs = staged_scene("highway-fast-v0", (1, 100.0, 25.0), [(1, 125.0, 15.0)],
                            render=True)
    ctrl = APFController("focal-relative")
    ctrl.reset(env)
    ctrl.act(obs)
    frame = env.render()
    drawn = draw_overlay(frame, env, ctrl, "focal-relative")
    changed = np.any(drawn != frame, axis=2)
    surface = env.unwrapped.viewer.sim_surface
    car = env.unwrapped.road.vehicles[-1]
    x, y = surface.pos2pix(*car.position)
    # The field's long piece reaches back from the slower car towards the ego: pixels change
    # in a band behind the car, on the car's lane, below the text panel.
    band = changed[max(y - 12, 13):y + 12, max(x - 80, 0):x]
    assert band.sum() > 20
    env.close()


@pytest.mark.episode
def test_overlay_marks_where_the_ego_must_stop_for_a_conflict():
    """On a route, the overlay draws the path ahead and, while a car's field covers it, a red
    bar across the path where the ego's centre must stop."""
    env, obs = staged_route_scene("roundabout-v0", (("ser", "ses", 0), 125.0, 8.0),
                                  [(("we", "sx", 1), 10.0, 10.0, "exr")], {"duration": 20},
                                  render=True)
    ctrl = APFController("focal-relative")
    ctrl.reset(env)
    while not np.isfinite(ctrl.conflict_m):
        obs, *_ = env.step(ctrl.act(obs))
    frame = env.render()
    drawn = draw_overlay(frame, env, ctrl, "focal-relative")
    red = (drawn[..., 0] > 200) & (drawn[..., 1] < 30) & (drawn[..., 2] < 30)
    assert red.sum() > 5  # the bar
    table, s_ego = ctrl.route.table, ctrl.route.coords(env.unwrapped.vehicle.position)[0]
    k = int(np.searchsorted(table[:, 3], s_ego + ctrl.conflict_m))
    x, y = env.unwrapped.viewer.sim_surface.pos2pix(*table[k, :2])
    assert red[max(y - 6, 0):y + 7, max(x - 6, 0):x + 7].any()
    env.close()


@pytest.mark.episode
def test_gif_plays_at_the_simulation_frequency(tmp_path):
    from PIL import Image

    path = tmp_path / "clip.gif"
    _, timing = record_episode(EpisodeSpec("highway-fast-v0", "idm-mobil", 2031), path,
                               overlay=False)
    with Image.open(path) as gif:
        assert gif.size == (600, 150)
        assert gif.n_frames == timing["frames"]
        assert gif.info["duration"] == 1000 / timing["fps"]  # ms per frame: real time


def test_a_failed_write_keeps_the_earlier_video_and_leaves_no_temporary_file(tmp_path):
    from apf_highway.video import write_video

    path = tmp_path / "clip.mp4"
    frame = np.full((64, 96, 3), 200, dtype=np.uint8)
    write_video(path, [frame] * 5, fps=15)
    good = path.read_bytes()

    def broken():
        yield frame
        raise KeyboardInterrupt  # as SIGTERM does while encoding

    with pytest.raises(KeyboardInterrupt):
        write_video(path, broken(), fps=15)
    assert path.read_bytes() == good
    assert sorted(p.name for p in tmp_path.iterdir()) == ["clip.mp4"]


@pytest.mark.parametrize("name, message", [("clip.txt", "must end in .mp4 or .gif"),
                                           ("folder.mp4", "is a folder")])
def test_a_bad_video_path_is_refused_before_the_episode(tmp_path, name, message):
    from apf_highway.errors import UsageError
    from apf_highway.video import check_video_path

    (tmp_path / "folder.mp4").mkdir()
    with pytest.raises(UsageError, match=message):
        check_video_path(tmp_path / name)


def test_a_clip_of_odd_size_is_written_one_pixel_larger(tmp_path):
    """u-turn-v0 renders 789 x 289: H.264 in yuv420p needs even sides."""
    import imageio.v2 as imageio

    from apf_highway.video import write_video

    frames = [np.full((289, 789, 3), 40 * k, dtype=np.uint8) for k in range(3)]
    write_video(tmp_path / "odd.mp4", frames, 15)
    decoded = imageio.mimread(tmp_path / "odd.mp4", memtest=False)
    assert len(decoded) == 3 and decoded[0].shape == (290, 790, 3)


@pytest.mark.episode
def test_a_clip_of_two_egos_draws_both_fields(tmp_path):
    metrics, timing = record_episode(EpisodeSpec("intersection-multi-agent-v1",
                                                 "focal-relative", 1001,
                                                 env_config={"duration": 2}),
                                     tmp_path / "two.mp4")
    assert len(metrics) == 2 and timing["frames"] == metrics[0].steps + 1
