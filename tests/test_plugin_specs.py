"""``module:factory`` spec parsing (trials.sim.plugins.load_factory), against the standard
library so no plugin file is needed."""

from __future__ import annotations

import os.path

import pytest

from trials.sim.plugins import PluginError, load_factory


@pytest.mark.parametrize("spec", ["os.path:", ":join", "os.path", "", None])
def test_a_spec_without_both_halves_is_refused_as_malformed(spec) -> None:
    with pytest.raises(PluginError, match="expected MODULE:FACTORY"):
        load_factory(spec)


def test_a_nested_factory_is_found_and_a_missing_or_plain_attribute_refused() -> None:
    assert load_factory("os:path.join") is os.path.join
    assert load_factory("os.path:join") is os.path.join
    with pytest.raises(PluginError, match="has no attribute 'path.nope'"):
        load_factory("os:path.nope")
    with pytest.raises(PluginError, match="'sep' is not callable"):
        load_factory("os:sep")
