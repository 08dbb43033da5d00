"""The benchmark figures name every group (fast)."""

from apf_highway import plotting


def group(controller, density):
    return {"controller": controller, "env": "highway-v0", "density": density, "params": "{}",
            "collision_rate": 0.02, "collision_ci_low": 0.0, "collision_ci_high": 0.07,
            "mean_speed_mps": 25.0, "mean_speed_ci_low": 24.5, "mean_speed_ci_high": 25.5}


def test_speed_vs_safety_names_each_group_in_a_legend_with_a_marker_per_condition():
    summary = [group(c, d) for d in (1.0, 2.0) for c in ("circular", "focal-relative")]
    fig = plotting.speed_vs_safety(summary)
    ax = fig.axes[0]
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels == ["circular highway d=1", "focal-relative highway d=1",
                      "circular highway d=2", "focal-relative highway d=2"]
    markers = [c.lines[0].get_marker() for c in ax.containers]
    assert markers[0] == markers[1] != markers[2] == markers[3]
    assert not ax.texts  # no labels written at the points


def test_a_tuned_setting_is_labelled_short_and_two_settings_apart():
    import json

    few = json.dumps({"env.duration": 25, "field.kv": 0.123456})
    assert plotting.params_label(few) == "duration=25, kv=0.123"
    tuned = {f"field.k{i:02d}": i / 3 for i in range(12)}
    other = {**tuned, "field.k11": 9.0}
    one, two = plotting.params_label(json.dumps(tuned)), plotting.params_label(json.dumps(other))
    assert one.startswith("k00=0, k01=0.333 +10 more [") and len(one) < 40
    assert one != two
