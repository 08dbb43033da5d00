"""apf_highway.tools.route_trace: the ego and its nearest cars in the path frame, frame by frame."""

import sys

import pytest
from experiment_scripts import load


def _trace(monkeypatch, capsys, *args) -> tuple[int, str, str]:
    monkeypatch.setattr(sys, "argv", ["route_trace.py", *args])
    code = load("route_trace").main()
    captured = capsys.readouterr()
    return code, captured.out, captured.err


@pytest.mark.episode
def test_a_short_roundabout_episode_is_traced_frame_by_frame(monkeypatch, capsys):
    code, out, _ = _trace(monkeypatch, capsys, "--seed", "2000", "--env-set", "duration=2",
                          "--from", "1", "--cars", "1")
    lines = out.strip().splitlines()
    assert code == 0 and lines[-1].startswith("crashed False")
    frames = lines[:-1]  # 15 Hz from t = 1 s to the end at 2 s
    assert 14 <= len(frames) <= 16 and all(f.startswith("t ") for f in frames)
    assert float(frames[0].split()[1]) >= 1.0 and frames[0].count("[") == 1


@pytest.mark.parametrize("args, message", [
    (["--env", "highway-v0"], "has no route"),
    (["--controller", "idm-mobil"], "drives no route"),
    (["--set", "speed"], "is not key=value"),
])
def test_bad_input_gets_one_line_and_exit_2(monkeypatch, capsys, args, message):
    code, _, err = _trace(monkeypatch, capsys, *args)
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1
