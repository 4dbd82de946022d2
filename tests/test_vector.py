"""The native vector env and the SB3 adapter: the single env's episodes, Gymnasium's and SB3's semantics."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import rcforce_gym  # noqa: F401
from rcforce_gym.env import ContactForceEnv
from rcforce_gym.sb3 import ContactForceSB3VecEnv
from rcforce_gym.vector import ContactForceVectorEnv

KWARGS = dict(
    randomize={
        "wall_position": (1.1, 1.25),
        "wall_stiffness": (50.0, 600.0),
        "force_noise_std": (0.0, 0.1),
        "force_bias": (-0.02, 0.02),
        "start_offset": 0.05,
    },
    frame_skip=4,
    action_mode="torque",
)


def _actions(n, steps, seed=0):
    return np.random.default_rng(seed).uniform(-0.3, 0.3, (steps, n, 2))


def test_make_vec_uses_the_native_vector_env():
    envs = gym.make_vec("ContactForce-v0", num_envs=3, vectorization_mode="vector_entry_point", action_mode="gains")
    assert isinstance(envs.unwrapped, ContactForceVectorEnv) and envs.num_envs == 3
    assert envs.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    obs, _info = envs.reset(seed=0)
    assert obs.shape == (3, 25) and envs.single_action_space.shape == (3,)
    envs.close()


@pytest.mark.integration
@pytest.mark.parametrize("nthread", [1, 2])
def test_env_i_replays_the_single_env_with_seed_s_plus_i_over_several_episodes(nthread):
    """Bit for bit, including autoresets (each env's generator continues) and sensor noise."""
    n, seed, steps = 4, 11, 1300  # 2 s episodes at frame_skip 4: three episodes each, some ending early
    kwargs = dict(KWARGS, force_limit=60.0)
    venv = ContactForceVectorEnv(n, nthread=nthread, **kwargs)
    actions = _actions(n, steps)
    vobs, _ = venv.reset(seed=seed)
    vec = [vobs]
    flags = []
    for k in range(steps):
        obs, rew, te, tr, _ = venv.step(actions[k])
        vec.append(obs)
        flags.append((rew, te, tr))
    ends = 0
    for i in range(n):
        env = ContactForceEnv(**kwargs)
        obs, _ = env.reset(seed=seed + i)
        assert np.array_equal(obs, vec[0][i])
        needs_reset = False
        for k in range(steps):
            rew, te, tr = flags[k]
            if needs_reset:  # the vector env's autoreset step: the new episode's first observation
                obs, _ = env.reset()
                assert np.array_equal(obs, vec[k + 1][i]) and rew[i] == 0.0 and not te[i] and not tr[i]
                needs_reset = False
                continue
            obs, r, t1, t2, _ = env.step(actions[k, i])
            assert np.array_equal(obs, vec[k + 1][i]) and r == rew[i] and (t1, t2) == (te[i], tr[i]), (i, k)
            needs_reset = t1 or t2
            ends += needs_reset
    assert ends >= 2 * n
    venv.close()


def test_decide_at_contact_replays_the_single_env_while_envs_stop_at_different_control_steps():
    """With decide_at_contact each env's contact step ends at its own impact, so within one vector
    step envs execute different numbers of control steps: each env still replays the single env bit
    for bit, its delayed, filtered sensor included (each delay line advances with its own env)."""
    n, seed, steps = 4, 5, 420  # 2 s regulation at frame_skip 5, two episodes each
    kwargs = dict(
        action_mode="gains",
        frame_skip=5,
        decide_at_contact=True,
        sensor_delay=2,
        force_filter_hz=200.0,
        randomize={
            "wall_position": (1.1, 1.25),
            "wall_stiffness": (50.0, 600.0),
            "force_noise_std": (0.0, 0.1),
            "force_bias": (-0.02, 0.02),
            "start_offset": 0.05,
        },
    )
    venv = ContactForceVectorEnv(n, **kwargs)
    actions = np.random.default_rng(0).uniform(-1.0, 1.0, (steps, n, 3))
    vobs, _ = venv.reset(seed=seed)
    vec, flags, counts = [vobs], [], []
    for k in range(steps):
        obs, rew, te, tr, info = venv.step(actions[k])
        vec.append(obs)
        flags.append((rew, te, tr))
        counts.append(info["substep_count"])
    counts = np.array(counts)
    assert (counts < 5).any() and len({tuple(np.flatnonzero(c < 5)) for c in counts if (c < 5).any()}) > 1
    for i in range(n):
        env = ContactForceEnv(**kwargs)
        obs, _ = env.reset(seed=seed + i)
        needs_reset = False
        for k in range(steps):
            rew, te, tr = flags[k]
            if needs_reset:
                obs, _ = env.reset()
                assert np.array_equal(obs, vec[k + 1][i])
                needs_reset = False
                continue
            obs, r, t1, t2, info = env.step(actions[k, i])
            assert np.array_equal(obs, vec[k + 1][i]) and r == rew[i] and (t1, t2) == (te[i], tr[i]), (i, k)
            assert len(info["substeps"]) == counts[k, i]
            needs_reset = t1 or t2
    venv.close()


def test_infos_are_dicts_of_arrays_with_masks_and_substeps():
    venv = ContactForceVectorEnv(3, frame_skip=5, task="tracking")
    _obs, info = venv.reset(seed=0)
    assert info["force"].shape == (3, 2) and info["_force"].all() and not info["_contact_time"].any()
    for _ in range(40):
        _obs, _r, _te, _tr, info = venv.step(np.zeros((3, 2)))
    assert info["_contact_time"].all() and np.all(info["contact_time"] > 0)
    assert info["substeps"]["force_true"].shape == (3, 5, 2) and info["substep_count"].tolist() == [5, 5, 5]
    np.testing.assert_array_equal(info["substeps"]["time"][:, -1], info["time"])
    assert {f"reward_{k}" for k in ("force", "position", "torque", "termination")} <= set(info)


def test_reset_mask_and_per_env_options():
    venv = ContactForceVectorEnv(3)
    obs, info = venv.reset(seed=0, options={"wall_stiffness": [100.0, 200.0, 300.0], "force_target": 15.0})
    np.testing.assert_array_equal(info["wall_stiffness"], [100.0, 200.0, 300.0])
    np.testing.assert_array_equal(info["force_target"], [15.0, 15.0, 15.0])
    for _ in range(10):
        venv.step(np.zeros((3, 2)))
    before = venv.core.now["obs"].copy()
    obs, info = venv.reset(options={"reset_mask": np.array([False, True, False])})
    assert np.array_equal(obs[[0, 2]], before[[0, 2]]) and not np.array_equal(obs[1], before[1])
    assert venv.core.step_count.tolist() == [10, 0, 10]
    with pytest.raises(ValueError, match="wall_stiffness"):
        venv.reset(options={"wall_stiffness": [100.0, -1.0, 300.0]})
    with pytest.raises(ValueError, match="unknown"):
        venv.reset(options={"gravity": 1.0})


def test_disabled_autoreset_freezes_ended_envs():
    venv = ContactForceVectorEnv(2, autoreset_mode=AutoresetMode.DISABLED, frame_skip=100)
    venv.reset(seed=0)
    for _ in range(20):
        obs, _r, _te, tr, _info = venv.step(np.zeros((2, 2)))
    assert tr.all()
    obs2, r2, te2, tr2, _ = venv.step(np.zeros((2, 2)))
    assert np.array_equal(obs, obs2) and not r2.any() and not (te2 | tr2).any()


def test_a_nan_action_names_its_env_and_changes_no_state():
    venv = ContactForceVectorEnv(4)
    venv.reset(seed=0)
    venv.step(np.zeros((4, 2)))
    before = (venv.core.now.copy(), venv.core.ep.copy(), venv.core.physics.batch.state.copy())
    actions = np.zeros((4, 2))
    actions[2, 1] = np.nan
    with pytest.raises(ValueError, match=r"envs \[2\]"):
        venv.step(actions)
    after = (venv.core.now, venv.core.ep, venv.core.physics.batch.state)
    assert all(a.tobytes() == b.tobytes() for a, b in zip(before, after))
    with pytest.raises(ValueError, match="shape"):
        venv.step(np.zeros((3, 2)))


def test_sb3_adapter_replays_the_single_env_and_resets_in_the_same_step():
    n, steps = 3, 700
    venv = ContactForceSB3VecEnv(n, **KWARGS)
    venv.seed(5)
    obs = [venv.reset()]
    dones, infos = [], []
    actions = _actions(n, steps, seed=1)
    for k in range(steps):
        o, _r, d, info = venv.step(actions[k])
        obs.append(o)
        dones.append(d)
        infos.append(info)
    assert any(d.any() for d in dones)
    for i in range(n):
        env = ContactForceEnv(**KWARGS)
        o, _ = env.reset(seed=5 + i)
        assert np.array_equal(o, obs[0][i])
        for k in range(steps):
            o, _r, te, tr, _ = env.step(actions[k, i])
            assert dones[k][i] == (te or tr)
            if te or tr:
                assert np.array_equal(infos[k][i]["terminal_observation"], o)
                assert infos[k][i]["TimeLimit.truncated"] == (tr and not te)
                o, _ = env.reset()
            assert np.array_equal(o, obs[k + 1][i]), (i, k)


@pytest.mark.integration
def test_sb3_algorithms_train_through_the_adapter_with_vecnormalize(tmp_path):
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    for algo, kwargs in (
        (PPO, dict(n_steps=32, batch_size=32, n_epochs=1)),
        (SAC, dict(learning_starts=20, batch_size=16, buffer_size=500)),
    ):
        venv = VecNormalize(VecMonitor(ContactForceSB3VecEnv(4, action_mode="gains", frame_skip=10)))
        model = algo("MlpPolicy", venv, seed=0, device="cpu", policy_kwargs={"net_arch": [16]}, **kwargs)
        model.learn(200)
        obs = venv.reset()
        action, _ = model.predict(obs, deterministic=True)
        assert action.shape == (4, 3) and np.all(np.isfinite(obs))
        model.save(tmp_path / f"{algo.__name__}.zip")
        venv.close()


class _SwitchAtContact:
    """A gains law for free space and another once contact is sensed (the observation's contact flag)."""

    action_mode = "gains"

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        obs = np.asarray(obs, dtype=np.float32)
        fast, slow = np.array([1.0, 1.0, -0.3], np.float32), np.array([0.0, 0.0, 0.0], np.float32)
        a = np.where(obs[..., 24:25] > 0.5, slow, fast)
        return a, None


def test_the_batched_rollout_records_every_control_step_when_steps_end_at_the_impact():
    """evaluate_batch (one vector env) and evaluate (single envs) give the same records and metrics
    when contact steps are shorter (decide_at_contact) and the policy switches laws at contact."""
    from rcforce_gym.running.rollout import BatchMember, evaluate, evaluate_batch

    kw = dict(
        action_mode="gains",
        frame_skip=5,
        decide_at_contact=True,
        task="regulation",
        sensor_delay=1,
        randomize={"wall_position": (1.1, 1.25), "wall_stiffness": (50.0, 600.0), "start_offset": 0.05},
    )
    seeds = [0, 1, 2, 3, 4]
    single = evaluate(_SwitchAtContact(), kw, seeds)
    batch = evaluate_batch(kw, [BatchMember(_SwitchAtContact(), seeds)])[0]
    for a, b in zip(single, batch, strict=True):
        assert a.record["time"].shape == (2001,) and a.metrics["contact_time_s"] is not None
        for key, value in a.record.items():
            assert np.array_equal(value, b.record[key]), (a.seed, key)
        assert a.metrics == b.metrics and a.episode_return == b.episode_return


def test_the_batched_rollout_records_a_rated_arms_torque_limit_and_none_for_ideal_drives():
    """The batched rollout's record maker (rcforce_gym.running.recording) gives the single env's records on the
    rated arm (per-joint torque limits in the record) and none on the paper's ideal drives."""
    from rcforce_gym.actuator import has_torque_limit
    from rcforce_gym.protocol.scenarios import RATED_ARM
    from rcforce_gym.running.rollout import BatchMember, evaluate, evaluate_batch

    assert has_torque_limit(np.array([87.0, 87.0])) and not has_torque_limit(np.array([np.inf, np.inf]))
    assert has_torque_limit(np.array([[87.0, 87.0], [np.inf, np.inf]])).tolist() == [True, False]
    for arm, limit in (({**RATED_ARM}, [87.0, 87.0]), ({}, None)):
        kw = dict(action_mode="gains", frame_skip=5, task="regulation", **arm)
        single = evaluate(_SwitchAtContact(), kw, [0, 1])
        batch = evaluate_batch(kw, [BatchMember(_SwitchAtContact(), [0, 1])])[0]
        for a, b in zip(single, batch, strict=True):
            assert (None if b.record["torque_limit"] is None else b.record["torque_limit"].tolist()) == limit
            for key, value in a.record.items():
                assert np.array_equal(value, b.record[key]), (arm, a.seed, key)
            assert a.metrics == b.metrics and a.episode_return == b.episode_return
