"""The config loader: defaults, YAML, overrides, inheritance and strict errors."""

import dataclasses
from pathlib import Path

import pytest

from s2hgrasp.config import ConfigError, check_one_of, load_config, save_config


@dataclasses.dataclass
class Inner:
    depth: int = 2
    rate: float = 0.1
    names: tuple[str, ...] = ("a",)


@dataclasses.dataclass
class Outer:
    name: str = "x"
    out: Path | None = None
    inner: Inner = dataclasses.field(default_factory=Inner)


def _tuned_inner() -> Inner:
    return Inner(depth=9, rate=0.5)


@dataclasses.dataclass
class Tuned:
    """A section whose default is not its class's defaults (a default_factory function)."""

    inner: Inner = dataclasses.field(default_factory=_tuned_inner)


def test_partial_section_keeps_the_fields_own_default(tmp_path):
    """Setting one key of a section keeps the section's other defaults: those of the field's
    default_factory (depth 9), not of the nested class (depth 2)."""
    cfg = load_config(Tuned, None, ["inner.rate=0.7"])
    assert cfg.inner == Inner(depth=9, rate=0.7)
    path = tmp_path / "t.yaml"
    path.write_text("inner:\n  names: [z]\n")
    assert load_config(Tuned, path).inner == Inner(depth=9, rate=0.5, names=("z",))
    assert load_config(Tuned).inner == _tuned_inner()


def test_a_partial_guidance_weights_override_keeps_the_tuned_weights():
    from s2hgrasp.guidance.config import default_energy_weights
    from s2hgrasp.sampling import SamplingConfig

    cfg = load_config(SamplingConfig, None, ["guidance.weights.repulsion=1.0"])
    want = dataclasses.replace(default_energy_weights(), repulsion=1.0)
    assert cfg.guidance.weights == want


def test_defaults_yaml_and_overrides(tmp_path):
    base = tmp_path / "base.yaml"
    base.write_text("name: base\ninner:\n  depth: 5\n")
    child = tmp_path / "child.yaml"
    child.write_text("_base_: base.yaml\ninner:\n  rate: 3\n")
    cfg = load_config(Outer, child, ["inner.names=[p, q]", "out=/tmp/z"])
    assert cfg.name == "base"
    assert cfg.inner.depth == 5
    assert cfg.inner.rate == 3.0 and isinstance(cfg.inner.rate, float)
    assert cfg.inner.names == ("p", "q")
    assert cfg.out == Path("/tmp/z")


@pytest.mark.parametrize(
    "override, message",
    [
        ("inner.dpth=3", "unknown config key inner.dpth"),
        ("inner.depth=2.5", "inner.depth: expected an integer"),
        ("name", "not of the form key=value"),
        ("inner.rate=fast", "inner.rate: expected a number"),
    ],
)
def test_bad_overrides_raise(override, message):
    with pytest.raises(ConfigError, match=message):
        load_config(Outer, None, [override])


def test_round_trip(tmp_path):
    cfg = load_config(Outer, None, ["inner.depth=7"])
    save_config(cfg, tmp_path / "c.yaml")
    assert load_config(Outer, tmp_path / "c.yaml") == cfg


def test_missing_file():
    with pytest.raises(ConfigError, match="does not exist"):
        load_config(Outer, "/nonexistent.yaml")


def test_check_one_of_names_the_setting_the_choices_and_the_value():
    check_one_of("mode", "b", ("a", "b"))  # a member: nothing raised
    with pytest.raises(ValueError) as err:
        check_one_of("guidance mode", "z", ("none", "guided"))
    assert str(err.value) == "guidance mode must be one of none, guided, got 'z'"
