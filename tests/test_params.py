"""Parameter dataclasses: validation, overrides, suggestions."""

import math

import pytest

from apf_highway.errors import UsageError
from apf_highway.params import FieldParams, Params, all_keys, parse_assignment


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
    p = Params().with_overrides({"field.kv": "0.2", "controller.lane_change": "false"})
    assert p.field.kv == 0.2 and p.controller.lane_change is False
    assert Params().field.kv != 0.2  # the original is untouched (frozen)
    with pytest.raises(UsageError, match="not a number"):
        Params().with_overrides({"field.kv": "abc"})
    with pytest.raises(UsageError, match="out of range"):
        Params().with_overrides({"field.kv": "-1"})


def test_emergency_braking_below_the_braking_limit_is_refused():
    with pytest.raises(UsageError, match="b_emergency_mps2 >= b_max_mps2"):
        Params().with_overrides({"controller.b_emergency_mps2": 4})
    at_b_max = Params().with_overrides({"controller.b_emergency_mps2": 5})
    assert at_b_max.controller.b_emergency_mps2 == 5  # equal: no emergency braking


def test_unknown_key_suggests_close_match():
    with pytest.raises(UsageError, match=r"did you mean field\.kv\?"):
        Params().with_overrides({"field.kvv": 1})
    with pytest.raises(UsageError, match="valid keys"):
        Params().with_overrides({"nothing.like.it": 1})


def test_parse_assignment():
    assert parse_assignment("field.kv=0.2") == ("field.kv", "0.2")
    with pytest.raises(UsageError):
        parse_assignment("field.kv")
    assert "field.kv" in all_keys() and "controller.v_des_mps" in all_keys()
