"""The one config mechanism: from_dict / to_dict / overrides / changes_of, type errors naming the dotted key."""

from dataclasses import dataclass, field

import pytest

from warp_quad.utils.config import (
    ConfigError,
    apply_overrides,
    changes_of,
    from_dict,
    parse_overrides,
    require,
    to_dict,
)
from warp_quad.utils.devices import canonical_device, check_device


@dataclass
class Inner:
    rate: float = 1.0
    sizes: list[int] = field(default_factory=lambda: [2])
    pair: tuple = (0.0, 1.0)
    label: str | None = None

    def __post_init__(self):
        require(self.rate > 0, f"inner.rate must be > 0, got {self.rate!r}")


@dataclass
class Outer:
    count: int = 1
    flag: bool = False
    inner: Inner = field(default_factory=Inner)


def test_from_dict_coerces_by_field_type_and_round_trips():
    cfg = from_dict(Outer, {"count": 3, "inner": {"rate": 2, "sizes": (4, 5), "pair": [1, 2]}})
    assert cfg.inner.rate == 2.0 and isinstance(cfg.inner.rate, float)
    assert cfg.inner.sizes == [4, 5] and cfg.inner.pair == (1, 2)
    assert from_dict(Outer, to_dict(cfg)) == cfg
    assert to_dict(cfg)["inner"]["pair"] == [1, 2]  # tuples become lists, for YAML


@pytest.mark.parametrize(
    "data, message",
    [
        ({"cont": 1}, "unknown key 'cont' for Outer; allowed: count, flag, inner"),
        ({"inner": {"rat": 1}}, "unknown key 'inner.rat' for Inner"),
        ({"count": "many"}, "count must be of type int"),
        ({"count": True}, "count must be of type int"),
        ({"flag": "yes"}, "flag must be true or false"),
        ({"inner": {"sizes": [1, "x"]}}, r"inner.sizes\[1\] must be of type int"),
        ({"inner": 3}, "inner must be a mapping of Inner fields"),
        ({"inner": {"rate": -1}}, "inner.rate must be > 0"),
    ],
)
def test_bad_values_name_the_dotted_key(data, message):
    with pytest.raises(ConfigError, match=message):
        from_dict(Outer, data)


def test_overrides_merge_into_a_copy():
    base = from_dict(Outer, {"inner": {"sizes": [7]}})
    changed = apply_overrides(base, ["inner.rate=0.5", "count=4"])
    assert (changed.count, changed.inner.rate, changed.inner.sizes) == (4, 0.5, [7])
    assert base.count == 1 and base.inner.rate == 1.0
    assert parse_overrides(["a.b=[1, 2]", "a.c=false", "d="]) == {"a": {"b": [1, 2], "c": False}, "d": ""}
    with pytest.raises(ConfigError, match="config file 'x.yaml': unknown key 'inner.rat'"):
        apply_overrides(base, {"inner": {"rat": 1}}, source="config file 'x.yaml'")
    with pytest.raises(ConfigError, match="conflicts"):
        parse_overrides(["a=1", "a.b=2"])


def test_changes_of_holds_only_what_was_set():
    assert changes_of(Outer, {}) == {} and changes_of(Outer, {"count": None, "inner": {}}) == {}
    some = changes_of(Outer, {"inner": {"rate": 3, "pair": (1, "2e0")}, "flag": True})
    assert some == {"flag": True, "inner": {"rate": 3.0, "pair": [1, 2.0]}}  # coerced, plain (YAML) values
    assert from_dict(Outer, some) == Outer(flag=True, inner=Inner(rate=3.0, pair=(1, 2.0)))
    with pytest.raises(ConfigError, match="unknown key 'inner.speed'"):
        changes_of(Outer, {"inner": {"speed": 1}})
    with pytest.raises(ConfigError, match="inner.rate must be of type float"):
        changes_of(Outer, {"inner": {"rate": "fast"}})
    with pytest.raises(ConfigError, match="inner must be a mapping of Inner fields"):
        changes_of(Outer, {"inner": 3})


def test_device_names_and_availability():
    assert canonical_device("cuda") == "cuda:0" and canonical_device("cpu") == "cpu"
    for bad in ("tpu", "cuda:x", 3, None):
        with pytest.raises(ConfigError, match="use 'cpu', 'cuda' or 'cuda:N'"):
            canonical_device(bad)
    assert check_device("cpu") == "cpu"
    with pytest.raises(ConfigError, match="unknown device 'cuda:99': this machine has cpu"):
        check_device("cuda:99")
