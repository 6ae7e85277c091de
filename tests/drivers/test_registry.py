"""Driver specs: built-in names and package.module:Class, with one-line errors."""
import pytest

from adverse_ros.contract import Control
from adverse_ros.drivers.base import Driver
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


class Nameless:
    def act(self, obs):
        return Control()


class Unnamed(Driver):                  # keeps the base class's placeholder name, "driver"
    def act(self, obs):
        return Control()


def test_a_class_driver_gets_its_spec_as_name():
    for cls in ("Nameless", "Unnamed"):
        spec = f"tests.drivers.test_registry:{cls}"
        d = make_driver(spec)
        assert type(d).__name__ == cls and d.name == spec
    # a class that names itself keeps its name
    assert make_driver("examples.drivers:GentleRight").name == "gentle_right"
