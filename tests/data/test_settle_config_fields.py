"""SettleConfig is the YAML face of SettleSettings: same defaults, every field passed on."""

import dataclasses

from s2hgrasp.data.config import SettleConfig
from s2hgrasp.scenes.settle import SettleSettings


def test_defaults_are_the_simulation_defaults():
    assert SettleConfig().settings() == SettleSettings()


def test_every_settable_field_reaches_the_simulation():
    for field in dataclasses.fields(SettleConfig):
        if field.name == "poses":
            continue
        value = getattr(SettleConfig(), field.name)
        changed = dataclasses.replace(SettleConfig(), **{field.name: value * 2})
        assert getattr(changed.settings(), field.name) == value * 2, field.name
