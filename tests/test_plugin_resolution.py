"""Where a ``MODULE:FACTORY`` spec's module comes from (trials.sim.plugins): ``load_factory``,
which imports it, and ``plugin_file``, which names its file for a batch trial's id without
importing it. Both resolve a module as importlib does, before a ``name.py`` in the working
directory, and split a spec at its last colon (a Windows-like path has one of its own).
"""

from __future__ import annotations

import copy
import importlib.util
import json
import sys
from pathlib import Path

import pytest

from trials.sim.plugins import PluginError, load_factory, plugin_file

FACTORY = "def make(ctx=None):\n    return 'made by {}'\n"


def _write(path: Path, label: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(FACTORY.format(label))
    return path


def test_a_file_spec_is_split_at_its_last_colon(tmp_path: Path) -> None:
    """A file under a folder whose name holds a colon (``C:`` as on Windows) is loaded, and
    ``plugin_file`` names it: the factory is what follows the spec's last colon."""
    plugin = _write(tmp_path / "C:" / "ctrl.py", "colon")
    spec = f"{plugin}:make"
    assert load_factory(spec)() == "made by colon"
    assert plugin_file(spec) == plugin
    assert plugin_file("C:\\work\\ctrl.py:make") == Path("C:\\work\\ctrl.py")


def test_a_file_spec_loads_the_file_and_a_missing_file_is_named(tmp_path: Path) -> None:
    plugin = _write(tmp_path / "sub" / "my_ctrl.py", "file")
    assert load_factory(f"{plugin}:make")() == "made by file"
    with pytest.raises(PluginError, match=r"no such file .*nope\.py"):
        load_factory(f"{tmp_path}/nope.py:make")
    with pytest.raises(PluginError, match=r"no such file sub\\ctrl"):
        load_factory("sub\\ctrl:make")  # a backslash path names a file, not a module


def test_an_installed_module_comes_before_a_file_of_its_name_in_the_working_directory(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """With a ``json.py`` in the working directory, ``json:dumps`` is still the standard
    library's, and ``plugin_file`` names the file importlib finds for ``json``."""
    _write(tmp_path / "json.py", "a local json")
    monkeypatch.chdir(tmp_path)
    assert load_factory("json:dumps") is json.dumps
    assert plugin_file("json:dumps") == Path(importlib.util.find_spec("json").origin)
    assert load_factory("copy:deepcopy") is copy.deepcopy  # a module name ending in "py"


def test_a_module_not_installed_is_found_in_the_working_directory_by_its_dotted_path(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """``a.b.c:make`` with no package ``a`` installed is ``a/b/c.py`` in the working
    directory, however deep."""
    two = _write(tmp_path / "loomlab_lp_one" / "mod.py", "two levels")
    three = _write(tmp_path / "loomlab_lp_one" / "two" / "mod.py", "three levels")
    monkeypatch.chdir(tmp_path)
    assert load_factory("loomlab_lp_one.mod:make")() == "made by two levels"
    assert load_factory("loomlab_lp_one.two.mod:make")() == "made by three levels"
    assert plugin_file("loomlab_lp_one.mod:make") == two
    assert plugin_file("loomlab_lp_one.two.mod:make") == three
    assert plugin_file("loomlab_lp_none:make") is None


def test_a_missing_submodule_of_an_installed_package_is_not_taken_from_the_working_directory(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """``json.nope`` is a submodule importlib cannot find in the installed ``json`` package: a
    ``json/nope.py`` in the working directory is not it (the local file stands in only for a
    module whose top-level package is not installed)."""
    _write(tmp_path / "json" / "nope.py", "shadow")
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ModuleNotFoundError):
        importlib.import_module("json.nope")
    with pytest.raises(PluginError, match="no module named 'json.nope'"):
        load_factory("json.nope:make")
    assert plugin_file("json.nope:make") is None  # nor does a batch hash it as the trial's


def test_a_module_that_fails_to_import_is_one_error_naming_it(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A module raising while it is imported, installed or a file, is a PluginError naming the
    spec, the module and the exception (not the exception itself); a file's module is then
    not left in ``sys.modules``."""
    (tmp_path / "loomlab_lp_broken.py").write_text("raise RuntimeError('no gains set')\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, "loomlab_lp_broken", raising=False)
    with pytest.raises(PluginError, match=r"loomlab_lp_broken:make: importing "
                                          r"'loomlab_lp_broken' failed \(RuntimeError: no gains"):
        load_factory("loomlab_lp_broken:make")
    before = set(sys.modules)
    with pytest.raises(PluginError, match=r"importing .*loomlab_lp_broken\.py failed "
                                          r"\(RuntimeError: no gains set\)"):
        load_factory(f"{tmp_path / 'loomlab_lp_broken.py'}:make")
    assert set(sys.modules) == before  # the failed module is not left registered


def test_plugin_file_names_no_file_for_what_has_none() -> None:
    """A built-in module, a spec without a module and a setting that is no spec have no
    plug-in file (and do not raise: a batch names the files of every trial it plans)."""
    assert importlib.util.find_spec("sys").origin == "built-in"
    assert plugin_file("sys:exit") is None
    assert plugin_file(":make") is None
    assert plugin_file("..relative:make") is None
    assert plugin_file("truth") is None
    assert plugin_file(json.dumps) is None


DATACLASS_PLUGIN = '''
from __future__ import annotations

from dataclasses import dataclass


@dataclass
class Gains:
    k: float = 0.25


def make(ctx=None):
    return Gains()
'''


def test_a_plugin_file_may_define_a_dataclass(tmp_path: Path,
                                              monkeypatch: pytest.MonkeyPatch) -> None:
    """A module loaded from its file, by path or from the working directory, is registered
    as an import registers it: ``dataclasses`` looks a class's module up in ``sys.modules``
    (with ``from __future__ import annotations``), so a dataclass in a plug-in works."""
    path = tmp_path / "loomlab_lp_gains.py"
    path.write_text(DATACLASS_PLUGIN)
    assert load_factory(f"{path}:make")().k == 0.25
    monkeypatch.chdir(tmp_path)
    assert load_factory("loomlab_lp_gains:make")().k == 0.25
