"""Random bad input into make_env, reset and step: only adpkit errors come out (the contract of
tests/test_fuzz.py, for adpkit.gym)."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

gymnasium = pytest.importorskip("gymnasium", reason="gymnasium (the 'gym' extra) is not installed")

from adpkit import QuadraticCost  # noqa: E402
from adpkit.errors import AdpkitError  # noqa: E402
from adpkit.gym import UniformSampler, make_env  # noqa: E402
from adpkit.systems.converse_hjb import ConverseHJBSystem  # noqa: E402
from adpkit.systems.jagannathan import online_example1  # noqa: E402

FUZZ = settings(max_examples=25, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow])

BAD = st.one_of(
    st.sampled_from([None, "1.0", b"x", 1 + 2j, True, [1.0, [2.0]], [], object(), math.nan,
                     math.inf, -math.inf, 1e300, -1e300, 5e-324, 0, -1, 10**400, {"a": 1}]),
    st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=4),
    st.builds(lambda s: np.full(s, np.nan), st.sampled_from([(1,), (2,), (1, 1), (3, 2)])),
    st.builds(np.zeros, st.sampled_from([(0,), (2,), (1, 1), (2, 2)])),
)


def _call(fn, *args, **kwargs):
    """Run fn; an AdpkitError is fine, any other exception fails the test."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            with np.errstate(all="ignore"):
                return fn(*args, **kwargs)
    except AdpkitError:
        return None
    except Exception as exc:  # noqa: BLE001 - the point of the test
        pytest.fail(f"raw {type(exc).__name__} (not an AdpkitError): {exc}; "
                    f"args={args!r:.300} kwargs={kwargs!r:.300}")


ARGS = ("horizon", "dt", "action_bound", "state_bound", "method", "optimum")


@FUZZ
@given(name=st.sampled_from(ARGS), value=BAD, ct=st.booleans())
def test_make_env(name, value, ct):
    system = ConverseHJBSystem() if ct else online_example1()
    kwargs = {"horizon": 5, "dt": 0.05} if ct else {"horizon": 5}
    kwargs[name] = value
    _call(make_env, system, QuadraticCost(np.eye(2), 1.0), UniformSampler([-1, -1], [1, 1]),
          **kwargs)


@FUZZ
@given(action=BAD)
def test_step(action):
    env = gymnasium.make("adpkit/DierksOnlineExample1-v0").unwrapped
    env.reset(seed=0)
    out = _call(env.step, action)
    if out is not None:  # accepted: a finite observation inside the contract
        assert np.all(np.isfinite(out[0])) and math.isfinite(out[1])


@FUZZ
@given(state=BAD, key=st.sampled_from(["state", "x0", 0]))
def test_reset(state, key):
    env = gymnasium.make("adpkit/DierksOnlineExample1-v0").unwrapped
    _call(env.reset, options={key: state})


@FUZZ
@given(sample=BAD)
def test_sampler_output(sample):
    _call(make_env, online_example1(), QuadraticCost(np.eye(2), 1.0), lambda rng: sample, 5)
