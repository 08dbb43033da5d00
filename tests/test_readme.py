"""The README's Python example runs as written."""

import re
from pathlib import Path

import pytest

README = Path(__file__).parents[1] / "README.md"


def python_blocks() -> list[str]:
    return re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)


def test_the_readme_is_a_users_page():
    text = README.read_text()
    assert len(text.splitlines()) <= 200
    assert len(python_blocks()) == 2  # driving the env; a driver of one's own


@pytest.mark.episode
def test_the_readme_example_drives_an_episode(capsys):
    namespace: dict = {}
    exec(compile(python_blocks()[0], str(README), "exec"), namespace)
    env = namespace["env"]
    assert env.unwrapped.time > 0  # the loop ran to the episode's end
    assert not env.unwrapped.vehicle.crashed
    assert capsys.readouterr().out.startswith("crashed: False")
    env.close()


@pytest.mark.episode
def test_the_readme_driver_is_benched_beside_the_apf_from_its_own_folder(tmp_path):
    """The README's driver, written to my_driver.py in a folder of its own, and its bench command
    as written, on two seeds: the console script finds it in the working folder."""
    import shlex
    import subprocess
    import sys

    (tmp_path / "my_driver.py").write_text(python_blocks()[1])
    line = next(line.strip() for line in README.read_text().splitlines()
                if "my_driver:Cruise" in line and line.strip().startswith("apf-highway bench"))
    args = shlex.split(line)
    args[args.index("--seeds") + 1] = "1000:1002"
    args[args.index("--out") + 1] = str(tmp_path / "mine")
    script = Path(sys.executable).parent / "apf-highway"
    result = subprocess.run([str(script), *args[1:], "--quiet"], cwd=tmp_path,
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    compared = (tmp_path / "mine" / "compare.csv").read_text()
    assert "my_driver:Cruise,focal-relative,highway-fast-v0" in compared
