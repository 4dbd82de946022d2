"""rcforce_gym.agents.bounds: what no policy can beat in the from-scratch residual's space, held to the env."""

import numpy as np
import pytest

from rcforce_gym import actions, control
from rcforce_gym.agents import BoundedReactionCompensation, ReactionCompensation
from rcforce_gym.agents.analytic import BOUNDED_ENV_KWARGS, ENV_KWARGS
from rcforce_gym.agents.base import Policy
from rcforce_gym.agents.bounds import PushBrake, any_policy_bound, regulation_walls
from rcforce_gym.protocol.splits import HELD_OUT_SEED
from rcforce_gym.running.rollout import BatchMember, evaluate, evaluate_batch

NOMINAL = {"start_x": 1.0, "wall_position": 1.2, "stiffness": 150.0, "force_target": 20.0, "contact_level": 0.1}


class FullPush(Policy):
    """v_x = +s throughout: the fastest approach the bound's argument allows."""

    action_mode = "residual"

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        o = np.asarray(observation)
        a = np.zeros(o.shape[:-1] + (2,), dtype=np.float32)
        a[..., 0] = 1.0
        return a, state


def _model_push(v_max, x0=1.2, depths=(0.1 / 150, 20.0 / 150), dt=1e-6):
    """Times (s) at which ka ẍ = kp (1.5 − x) − kv ẋ + v_max from x = 1 m at rest reaches x0 + each depth."""
    g = control.PositionGains()
    x, v, t, out = 1.0, 0.0, 0.0, []
    for depth in depths:
        while x < x0 + depth:  # semi-implicit Euler at 1 µs: an independent integration of the bound's model
            v += dt * (g.kp * (1.5 - x) - g.kv * v + v_max) / g.ka
            x += dt * v
            t += dt
        out.append(t)
    return out


def test_the_env_approaches_the_wall_as_the_bounds_model_says():
    """The bound's premise: the servo makes the normal motion ka ẍ = kp (xd − x) − kv ẋ + v_x.  Under
    a full push the env's tip senses contact and rises from the contact depth to fd (25 ms) within
    1 ms and 1 % of that model (the 1 ms torque hold makes it 0.3 ms early, 0.05 ms faster)."""
    env_kwargs = {"task": "regulation", **BOUNDED_ENV_KWARGS, "residual_scale": 100.0}
    record = evaluate(FullPush(), env_kwargs, [0])[0].record
    t, x = record["time"], record["position"][:, 0]
    first = slice(0, int(np.argmax(x > 1.2 + 20.0 / 150)) + 1)  # up to the first reach of fd
    env_contact, env_fd = np.interp([1.2 + 0.1 / 150, 1.2 + 20.0 / 150], x[first], t[first])
    model_contact, model_fd = _model_push(100.0)
    assert abs(env_contact - model_contact) < 1e-3
    assert abs((env_fd - env_contact) - (model_fd - model_contact)) < 0.01 * (model_fd - model_contact)


@pytest.mark.slow  # 8 s on the ideal arm's 50 held-out episodes: the slow tier keeps the default suite under 3 min
def test_no_policy_beats_the_bound_episode_by_episode():
    """RC's law clipped to 100 N (three gain sets, every 1 and 5 ms) and RC at its full range: each
    episode's RMS force error on the nominal wall and on 8 held-out randomized walls is at or above its bound."""
    g = control.PositionGains()
    laws = [(control.PAPER_KFP, control.PAPER_KFV, control.PAPER_KFI)]
    laws += [
        tuple(actions.action_to_pole_gains(np.array([a0, 1.0, -0.3]), 150.0, g.ka, g.kv, g.kp)) for a0 in (0.0, 1.0)
    ]
    seeds = list(range(HELD_OUT_SEED, HELD_OUT_SEED + 8))
    walls = regulation_walls(True, seeds)
    for randomize, wall, episode_seeds in ((False, NOMINAL, [0]), (True, walls, seeds)):
        for scale, skip in ((100.0, 1), (100.0, 5)):
            bound = np.atleast_1d(any_policy_bound(v_max=scale, duration=2.0, **wall))
            kwargs = {
                "task": "regulation",
                "randomize": randomize,
                **BOUNDED_ENV_KWARGS,
                "residual_scale": scale,
                "frame_skip": skip,
            }
            members = [
                BatchMember(lambda env, gains=gains: BoundedReactionCompensation(env, *gains), episode_seeds)
                for gains in laws
            ]
            for results in evaluate_batch(kwargs, members, nthread=1):
                rms = np.array([r.metrics["rms_force_error_N"] for r in results])
                assert np.all(rms >= bound), (scale, skip, rms, bound)
        rc = evaluate(ReactionCompensation, {"task": "regulation", "randomize": randomize, **ENV_KWARGS}, episode_seeds)
        rms = np.array([r.metrics["rms_force_error_N"] for r in rc])
        assert np.all(rms >= any_policy_bound(v_max=3.0e4, duration=2.0, **wall))


@pytest.mark.integration
def test_in_the_from_scratch_residual_space_no_policy_meets_the_nominal_or_randomized_target():
    """The replacing configurations' targets against the bound at s = 100 N (any policy, any decision rate): nominal
    regulation at most 1.5× RC (1.23 N; bound 1.28 N, 1.24 N even with 10 % more push for the
    model's error), and below RC's mean on the 50 held-out randomized walls (0.495 N; bound 0.586 N)."""
    rc_nominal = evaluate(ReactionCompensation, {"task": "regulation", **ENV_KWARGS}, [0])[0].metrics
    rc_nominal = rc_nominal["rms_force_error_N"]
    assert any_policy_bound(v_max=110.0, duration=2.0, **NOMINAL) > 1.5 * rc_nominal
    seeds = list(range(HELD_OUT_SEED, HELD_OUT_SEED + 50))
    rc_kwargs = {"task": "regulation", "randomize": True, **ENV_KWARGS}
    rc = evaluate_batch(rc_kwargs, [BatchMember(ReactionCompensation, seeds)])[0]
    rc_mean = np.mean([r.metrics["rms_force_error_N"] for r in rc])
    assert np.mean(any_policy_bound(v_max=100.0, duration=2.0, **regulation_walls(True, seeds))) > rc_mean
    # and the bound is no wall of its own: at 2000 N it is far below what RC reaches
    assert any_policy_bound(v_max=2000.0, duration=2.0, **NOMINAL) < 0.6 * rc_nominal


def test_an_oracle_that_knows_the_wall_comes_within_7_percent_of_the_bound():
    """The bound is near what a policy can reach, not a loose floor: PushBrake (full push to 45 mm
    into the nominal wall, full brake, then PI; told the wall) scores 1.35 N against the bound's
    1.28 N in the 100 N space, where RC's law clipped to it stays at 1.94 N or more."""
    env_kwargs = {"task": "regulation", **BOUNDED_ENV_KWARGS, "residual_scale": 100.0}
    m = evaluate(PushBrake(), env_kwargs, [0])[0].metrics
    bound = any_policy_bound(v_max=100.0, duration=2.0, **NOMINAL)
    assert bound <= m["rms_force_error_N"] < 1.07 * bound
    assert not m["terminated"] and abs(m["steady_state_error_N"]) < 0.01
    with pytest.raises(ValueError, match="switch_depth"):
        PushBrake(switch_depth=-0.01)


def test_the_bound_names_bad_arguments():
    with pytest.raises(ValueError, match="v_max"):
        any_policy_bound(v_max=0.0, duration=2.0, **NOMINAL)
    with pytest.raises(ValueError, match="critically damped"):
        any_policy_bound(v_max=100.0, duration=2.0, gains=control.PositionGains(kv=10.0), **NOMINAL)
    with pytest.raises(ValueError, match="does not reach fd"):
        any_policy_bound(v_max=100.0, duration=0.05, **NOMINAL)
