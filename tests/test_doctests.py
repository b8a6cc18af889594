"""The examples in the package's docstrings run, as written (the API reference shows them)."""

import doctest
import importlib
import pkgutil

import pytest

import cbpp_opt

MODULES = sorted(m.name for m in pkgutil.walk_packages(cbpp_opt.__path__, "cbpp_opt."))


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples_run(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert result.failed == 0
