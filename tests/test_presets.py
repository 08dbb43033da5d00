"""Presets (`--params tuned`): each shape's packaged tuned values, stored as values, paired as
one setting."""

import json

import pytest

from apf_highway.bench import Experiment, load_experiment
from apf_highway.cli import episode_spec
from apf_highway.compare import paired_comparisons
from apf_highway.fields import SHAPES
from apf_highway.params import Params, load_params_file
from apf_highway.presets import preset_values, setting_label
from apf_highway.store import canonical_params


@pytest.mark.parametrize("shape", SHAPES)
def test_every_shape_has_its_tuned_values_as_its_study_found_them(shape):
    from pathlib import Path

    values = preset_values("tuned", shape)
    study = Path(__file__).parent.parent / "docs" / "tune" / shape / "params.toml"
    assert len(values) >= 10 and values == load_params_file(study)
    Params().with_overrides(values)  # every value inside its bounds


def test_a_driver_without_a_file_takes_nothing_from_a_preset():
    assert preset_values("tuned", "idm-mobil") == {}


def test_a_preset_run_stores_each_shapes_own_values_as_a_file_of_them_would(tmp_path):
    shapes = ("focal-relative", "circular")
    exp, _ = load_experiment(None, {"controllers": ",".join(shapes), "seeds": "0:1",
                                    "preset": "tuned", "set": {"field.k_rep": "0.9"}})
    specs = dict(exp.specs())
    for shape in shapes:
        (key, spec), = [(k, s) for k, s in specs.items() if k[0] == shape]
        tuned = preset_values("tuned", shape)
        assert spec.params == Params().with_overrides({**tuned, "field.k_rep": 0.9})
        (tmp_path / "own.toml").write_text("\n".join(
            f'"{k}" = {json.dumps(v)}' for k, v in tuned.items()))
        from_file, _ = load_experiment(None, {"controllers": shape, "seeds": "0:1", "set": {
            **load_params_file(tmp_path / "own.toml"), "field.k_rep": "0.9"}})
        assert [k for k, _ in from_file.specs()] == [key]  # the same stored episode
    assert exp.fingerprint() != Experiment(controllers=shapes, seeds=(0,),
                                           fixed={"field.k_rep": "0.9"}).fingerprint()


def test_an_experiment_file_names_a_preset_as_params(tmp_path):
    (tmp_path / "exp.toml").write_text('params = "tuned"\ncontrollers = "centred-ellipse"\n'
                                       'seeds = "0:1"\n')
    exp, _ = load_experiment(str(tmp_path / "exp.toml"), {})
    (_, spec), = exp.specs()
    assert spec.params == Params().with_overrides(preset_values("tuned", "centred-ellipse"))


def test_episode_takes_the_controllers_own_preset_values():
    spec = episode_spec("highway-fast-v0", "focal-obstacle", 3, ["field.kv=0.5"],
                        params_file="tuned")
    tuned = preset_values("tuned", "focal-obstacle")
    assert spec.params == Params().with_overrides({**tuned, "field.kv": 0.5})


def test_shapes_each_at_its_preset_pair_by_seed_and_other_settings_do_not():
    def row(controller, values, seed, score):
        return {"controller": controller, "env": "merge-v0", "density": 0.0, "seed": seed,
                "params": canonical_params({**values, "env.duration": 20}), "score": score}

    tuned = {c: preset_values("tuned", c) for c in ("focal-relative", "centred-ellipse")}
    rows = [row(c, v, s, s * (c == "focal-relative")) for c, v in tuned.items()
            for s in range(4)]
    label = setting_label("focal-relative", rows[0]["params"])
    assert json.loads(label) == {"preset": "tuned", "env.duration": 20}
    (scored,) = [r for r in paired_comparisons(rows) if r["metric"] == "score"]
    assert (scored["n"], scored["mean_diff"], scored["params"]) == (4, 1.5, label)
    # a value set over the preset stays in the label; the hand defaults are their own setting
    over = {**tuned["focal-relative"], "field.kv": 0.3}
    assert json.loads(setting_label("focal-relative", canonical_params(over))) == {
        "preset": "tuned", "field.kv": 0.3}
    hand = [row("focal-relative", {}, s, 1.0) for s in range(4)]
    assert not paired_comparisons(hand + rows[4:])


def test_tune_refuses_the_preset_it_would_search(tmp_path, capsys):
    from apf_highway.cli import main

    out = tmp_path / "study"
    assert main(["tune", "--controller", "circular", "--trials", "1", "--params", "tuned",
                 "--out", str(out)]) == 2
    assert "tune searches the values that --params tuned" in capsys.readouterr().err
    assert not out.exists()
