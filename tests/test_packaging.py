"""The package as a user installs it: a wheel, not the source tree (its scenes are package data)."""

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]


@pytest.mark.episode
def test_an_installed_wheel_runs_the_paper_and_an_episode(tmp_path):
    pip = [sys.executable, "-m", "pip", "--disable-pip-version-check", "--quiet"]
    subprocess.run([*pip, "wheel", "--no-deps", "--no-build-isolation", "-w", str(tmp_path),
                    str(ROOT)], check=True, cwd=tmp_path)
    wheel = next(tmp_path.glob("apf_highway-*.whl"))
    site = tmp_path / "site"
    subprocess.run([*pip, "install", "--no-deps", "--target", str(site), str(wheel)], check=True)
    env = {"PATH": "/usr/bin:/bin", "PYTHONPATH": str(site), "HOME": str(tmp_path)}

    def run(*args):  # from a folder outside the source tree, the wheel's copy first on the path
        return subprocess.run([sys.executable, *args], env=env, cwd=tmp_path, text=True,
                              capture_output=True, timeout=600)

    where = run("-c", "import apf_highway; print(apf_highway.__file__)")
    assert where.stdout.strip().startswith(str(site)), where.stderr
    paper = run("-m", "apf_highway.cli", "paper", "--out", str(tmp_path / "paper"))
    assert paper.returncode == 0, paper.stderr
    assert (tmp_path / "paper" / "fig6.png").exists()
    episode = run("-m", "apf_highway.cli", "episode", "--env", "highway-fast-v0", "--seed",
                  "2013", "--env-set", "duration=5", "--json")
    assert episode.returncode == 0, episode.stderr
    assert '"crashed": false' in episode.stdout
