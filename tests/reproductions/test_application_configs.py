"""The application experiments' Configs nest the controllers' Options (issue 8): one source of
truth for the gains, reached by dotted ``--set`` keys and validated by the Options."""

import dataclasses

import pytest

from adpkit.applications.engine_controller import EngineControllerOptions
from adpkit.applications.formation import NNFormationOptions
from adpkit.applications.nn_robot_controller import NNRobotControllerOptions
from adpkit.errors import InvalidParameterError, UnknownOptionError
from adpkit.reproductions import get_experiment

NESTED = [
    ("vance2008_lean_engine", "controller", EngineControllerOptions, "alpha_1", "0.02", 0.02),
    ("shih2008_egr", "controller", EngineControllerOptions, "beta", "0.1", 0.1),
    ("brenner2011_robot_formation", "nn", NNFormationOptions, "alpha", "0.07", 0.07),
    ("brenner2011_robot_formation", "tracker", None, "alpha_d", "0.02", 0.02),
    ("lewis1996_nn_robot_arm", "controller", NNRobotControllerOptions, "Kv", "30", 30.0),
]


@pytest.mark.parametrize(("name", "group", "cls", "key", "text", "value"), NESTED)
def test_dotted_set_reaches_the_nested_options(name, group, cls, key, text, value):
    exp = get_experiment(name)
    default = exp.make_config()
    if cls is not None:
        assert isinstance(getattr(default, group), cls)
    config = exp.make_config(quick=True, overrides={f"{group}.{key}": text})
    assert getattr(getattr(config, group), key) == value
    # only that field moved; the quick-mode values still apply
    assert getattr(config, group) == dataclasses.replace(getattr(default, group), **{key: value})
    assert dataclasses.replace(config, **{group: getattr(default, group)}) == \
        exp.make_config(quick=True)


def test_the_experiments_keep_their_gains_in_one_place():
    assert get_experiment("vance2008_lean_engine").make_config().controller == \
        EngineControllerOptions(alpha_1=0.01)
    assert get_experiment("shih2008_egr").make_config().controller == EngineControllerOptions()
    b = get_experiment("brenner2011_robot_formation").make_config()
    assert b.nn == NNFormationOptions(noise_variance=1e-6)
    assert b.tracker.noise_variance == 1e-6
    for name in ("vance2008_lean_engine", "shih2008_egr"):
        assert not hasattr(get_experiment(name).make_config(), "alpha_1")


def test_bad_nested_values_name_the_field():
    exp = get_experiment("vance2008_lean_engine")
    with pytest.raises(InvalidParameterError, match="alpha_1"):
        exp.make_config(overrides={"controller.alpha_1": "2.5"})
    with pytest.raises(UnknownOptionError, match="controller.alpha_1"):
        exp.make_config(overrides={"controller.alpha_9": "0.1"})
    with pytest.raises(UnknownOptionError, match="group of settings"):
        get_experiment("lewis1996_nn_robot_arm").make_config(overrides={"controller": "1"})
