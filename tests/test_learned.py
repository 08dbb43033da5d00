"""The learned baseline `sb3-dqn`: its numpy network acts as the trained torch policy did, and it
drives only the envs it was trained for."""

import json

import numpy as np
import pytest

from apf_highway.cli import main
from apf_highway.driver import Driver
from apf_highway.learned import DQN_ENVS, NETWORKS, LearnedDQN, load_weights

FILES = sorted(set(NETWORKS.values()))


@pytest.mark.parametrize("name", FILES)
def test_the_numpy_network_picks_the_torch_policys_actions_on_its_recorded_observations(name):
    arrays = load_weights(name)
    driver = LearnedDQN(arrays)
    assert isinstance(driver, Driver)
    picked = [driver.act(obs) for obs in arrays["observations"]]
    assert len(picked) >= 20 and picked == list(arrays["actions"])


@pytest.mark.parametrize("name", FILES)
def test_the_numpy_network_is_the_torch_network_where_torch_is_installed(name):
    torch = pytest.importorskip("torch")
    arrays = load_weights(name)
    layers = []
    for k in range(3):
        linear = torch.nn.Linear(*arrays[f"w{k}"].shape[::-1])
        linear.weight.data = torch.from_numpy(arrays[f"w{k}"])
        linear.bias.data = torch.from_numpy(arrays[f"b{k}"])
        layers += [linear, torch.nn.ReLU()] if k < 2 else [linear]
    net = torch.nn.Sequential(*layers)
    obs = arrays["observations"]
    with torch.no_grad():
        q_torch = net(torch.from_numpy(obs.reshape(len(obs), -1))).numpy()
    q_numpy = np.array([LearnedDQN(arrays).q_values(o) for o in obs])
    np.testing.assert_allclose(q_numpy, q_torch, rtol=1e-4, atol=1e-4)


def test_it_is_refused_on_an_env_it_was_not_trained_for(capsys, tmp_path):
    assert main(["bench", "--env", "merge-v0", "--controllers", "sb3-dqn", "--seeds", "0:1",
                 "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (f"apf-highway: error: sb3-dqn drives {', '.join(DQN_ENVS)} only (the "
                   "roads, observations and actions it was trained on), not merge-v0")
    assert not (tmp_path / "o").exists()


@pytest.mark.episode
@pytest.mark.parametrize("env", ["highway-fast-v0", "intersection-v0"])
def test_it_drives_an_episode_on_its_own_observation_and_actions(capsys, env):
    assert main(["episode", "--env", env, "--controller", "sb3-dqn", "--seed", "2000",
                 "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["controller"] == "sb3-dqn" and data["steps"] >= 1


def test_each_env_gets_its_own_network():
    highway, crossing = LearnedDQN(), LearnedDQN()
    highway.env_config("highway-v0")
    crossing.env_config("intersection-v0")
    assert highway.layers[0][0].shape[1] == 5 * 5 and crossing.layers[0][0].shape[1] == 15 * 7
