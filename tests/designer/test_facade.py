"""The package facade: every public name resolves to the object its module defines.

Reference: the defining module itself (``designer._LAZY`` names it); a missing facade name was
an AttributeError for library users (issue 16).
"""

import importlib

import pytest

import designer


@pytest.mark.parametrize("name", sorted(designer._LAZY))
def test_every_facade_name_is_its_modules_object(name):
    module = importlib.import_module(designer._LAZY[name])
    assert getattr(designer, name) is getattr(module, name)
    assert name in designer.__all__


def test_the_whole_design_and_the_polytope_synthesis_are_on_the_facade():
    for name in ("run_design", "load_config", "DesignConfig", "write_design", "synthesize_polytope",
                 "Objective", "Polytope", "Region", "Controller"):
        assert hasattr(designer, name), name


def test_an_unknown_name_is_an_attribute_error():
    with pytest.raises(AttributeError):
        designer.no_such_name  # noqa: B018
