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
    assert len(python_blocks()) == 1


@pytest.mark.episode
def test_the_readme_example_drives_an_episode(capsys):
    namespace: dict = {}
    exec(compile(python_blocks()[0], str(README), "exec"), namespace)
    env = namespace["env"]
    assert env.unwrapped.time > 0  # the loop ran to the episode's end
    assert not env.unwrapped.vehicle.crashed
    assert capsys.readouterr().out.startswith("crashed: False")
    env.close()
