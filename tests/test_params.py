"""Parameter dataclasses: validation, overrides, suggestions."""

import dataclasses
import math

import pytest

from apf_highway.errors import UsageError
from apf_highway.params import (
    CONTROLLER_SECTIONS,
    ControllerParams,
    FieldParams,
    Params,
    all_keys,
    parse_assignment,
)


@pytest.mark.parametrize("kwargs, needle", [
    ({"b_m": -1.0}, "field.b_m"),
    ({"kv": -0.1}, "field.kv"),
    ({"rho0_m": math.nan}, "field.rho0_m"),
    ({"d_safe_m": 1.0, "b_m": 2.0}, "a >= b"),
    ({"kv": 1e308}, "field.kv"),  # finite but too large for the maths
    ({"k_rep": 1e308}, "field.k_rep"),
])
def test_invalid_field_values_name_the_field(kwargs, needle):
    with pytest.raises(UsageError, match=needle.replace(".", r"\.")):
        FieldParams(**kwargs)


def test_overrides_coerce_and_validate():
    p = Params().with_overrides({"field.kv": "0.2", "lanes.lane_change": "false"})
    assert p.field.kv == 0.2 and p.lanes.lane_change is False
    assert Params().field.kv != 0.2  # the original is untouched (frozen)
    with pytest.raises(UsageError, match="not a number"):
        Params().with_overrides({"field.kv": "abc"})
    with pytest.raises(UsageError, match="out of range"):
        Params().with_overrides({"field.kv": "-1"})


def test_emergency_braking_below_the_braking_limit_is_refused():
    with pytest.raises(UsageError, match="b_emergency_mps2 >= b_max_mps2"):
        Params().with_overrides({"following.b_emergency_mps2": 4})
    at_b_max = Params().with_overrides({"following.b_emergency_mps2": 5})
    assert at_b_max.following.b_emergency_mps2 == 5  # equal: no emergency braking


def test_unknown_key_suggests_close_match():
    with pytest.raises(UsageError, match=r"did you mean field\.kv\?"):
        Params().with_overrides({"field.kvv": 1})
    with pytest.raises(UsageError, match="valid keys"):
        Params().with_overrides({"nothing.like.it": 1})


def test_parse_assignment():
    assert parse_assignment("field.kv=0.2") == ("field.kv", "0.2")
    with pytest.raises(UsageError):
        parse_assignment("field.kv")
    assert "field.kv" in all_keys() and "following.v_des_mps" in all_keys()


@pytest.mark.parametrize("old, message", [
    ("controller.a_max_mps2", "'controller.a_max_mps2' is now 'following.a_max_mps2'"),
    ("controller.jerk_max_mps3", "is now 'comfort.jerk_max_mps3'"),
    ("controller.pass_speed_mps", "is now 'routes.pass_speed_mps'"),
    ("controller.gap_seek", "gone with gap seeking, .*revision 50dd13d"),
    ("controller.goal_search_horizon_s", "gone with the goal search"),
    ("routes.gap_accept", "gone with lane predictions, .*revision d2cf720"),
])
def test_an_old_key_names_its_new_one_or_the_revision_of_its_variant(old, message):
    with pytest.raises(UsageError, match=message):
        Params().with_overrides({old: 1})


def test_the_controller_sections_read_as_one_record():
    """Every field of the seven concerns is in the record the compiled step reads, once, with
    its section's value; a field name builds the same view as the sections do."""
    params = Params().with_overrides({"comfort.jerk_max_mps3": 3.5, "lanes.lane_change": False})
    record = params.controller.values
    names = record.dtype.names
    assert len(names) == len(set(names)) == sum(
        len(dataclasses.fields(cls)) for cls in CONTROLLER_SECTIONS.values())
    assert record["jerk_max_mps3"] == 3.5 and not record["lane_change"]
    assert params.controller.v_des_mps == params.following.v_des_mps == record["v_des_mps"]
    same = ControllerParams(jerk_max_mps3=3.5, lane_change=False)
    assert same == params.controller and same.record.tobytes() == params.controller.record.tobytes()
    with pytest.raises(TypeError, match="no field 'kv'"):
        ControllerParams(kv=0.2)


def test_every_params_shares_one_record_dtype_object_per_layout():
    """numba types a record argument fast only by the dtype object it first met, so every
    Params, overridden or not, hands the compiled step the same dtype objects."""
    base, changed = Params(), Params().with_overrides({"routes.commit": False, "field.kv": 0.2})
    assert not changed.controller.values["commit"] and changed.field.values["kv"] == 0.2
    for section in ("field", "road", "controller"):
        assert getattr(base, section).record.dtype is getattr(changed, section).record.dtype
