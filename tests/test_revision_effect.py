"""apf_highway/tools/revision_effect.py pairs each controller with itself across two runs."""

from experiment_scripts import load


def _row(controller, seed, speed, crashed):
    return {"controller": controller, "env": "highway-v0", "density": "1.0", "params": "{}",
            "seed": str(seed), "mean_speed_mps": str(speed), "crashed": str(crashed)}


def test_each_controller_is_compared_with_itself_seed_by_seed():
    old = [_row("a", s, 20.0 + s, 0) for s in range(6)] + [_row("b", s, 10.0, 0) for s in range(6)]
    new = [_row("a", s, 21.0 + s, int(s == 0)) for s in range(6)]  # +1 m/s on every seed
    new += [_row("b", s, 10.0, 0) for s in range(4)]  # fewer seeds: only the shared ones pair
    out = {(c["controller"], c["metric"]): c for c in load("revision_effect").revision_effect(
        old, new, ("mean_speed_mps", "crashed"))}
    assert out["a", "mean_speed_mps"]["mean_diff"] == 1.0 and out["a", "mean_speed_mps"]["n"] == 6
    assert (out["a", "crashed"]["only_controller"], out["a", "crashed"]["only_baseline"]) == (1, 0)
    assert out["b", "mean_speed_mps"]["n"] == 4 and out["b", "mean_speed_mps"]["mean_diff"] == 0


def test_rows_of_a_settings_run_pair_with_the_defaults_only_when_asked():
    old = [_row("a", s, 20.0, 0) for s in range(5)]
    new = [{**_row("a", s, 19.0, 0), "params": '{"following.a_max_mps2":2.3}'} for s in range(5)]
    module = load("revision_effect")
    assert module.revision_effect(old, new, ("mean_speed_mps",)) == []  # nothing pairs
    out = module.revision_effect(old, new, ("mean_speed_mps",), any_params=True)
    assert len(out) == 1 and out[0]["mean_diff"] == -1.0 and out[0]["n"] == 5
