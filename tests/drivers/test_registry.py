"""Driver specs: built-in names and package.module:Class, with one-line errors."""
import pytest

from adverse_ros.drivers.registry import make_driver
from adverse_ros.errors import ConfigError


@pytest.mark.parametrize("spec, message", [
    ("nope", "unknown driver"),
    ("os:path", "is not a class"),
    ("os.path:join", "is not a class"),
    ("examples.drivers:Missing", "cannot load driver"),
    ("no_such_module_here:X", "cannot load driver"),
    ("fractions:Fraction", "has no act"),
    ("tests.drivers.test_registry:Exploding", "could not be created: RuntimeError: boom"),
])
def test_bad_driver_specs_are_config_errors(spec, message):
    with pytest.raises(ConfigError, match=message):
        make_driver(spec)


class Exploding:
    def __init__(self):
        raise RuntimeError("boom")


def test_a_class_driver_gets_its_spec_as_name():
    d = make_driver("examples.drivers:GentleRight")
    assert callable(d.act) and d.name
