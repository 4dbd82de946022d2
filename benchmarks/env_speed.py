"""Steps per second of ContactForce-v0's three faces, beside Gymnasium's Reacher-v5, in one process.

Everything is measured in this process on this machine, so the ratios are the figures to compare:

- the single env (``gymnasium.make``) in each action mode, frame skip 1 (and 10);
- the native vector env at N = 1, 16, 64, 256 with 1 and 2 threads (aggregate env steps/s);
- Gymnasium's ``SyncVectorEnv`` over N single envs;
- the SB3 adapter at N = 64;
- the physics ceiling: MuJoCo's batch stepping alone (one RK4 step with the current-state stages);
- memory per env at N = 1024.

    python benchmarks/env_speed.py [--seconds 2] [--out benchmarks/results/speed] [--check]

Prints a table and writes speed.json (with the ratios to Reacher-v5 and the machine's kind) and
speed.png (steps/s against N).  ``--check`` compares the ratios with those recorded for this kind of
machine in benchmarks/speed_reference.json and exits 1 where one fell more than 20 % below it (the
slow regression test runs it); ``--record`` writes this run's ratios there.
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import platform
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import rcforce_gym  # noqa: F401
from rcforce_gym.physics import ArmWallPhysics
from rcforce_gym.sb3 import ContactForceSB3VecEnv
from rcforce_gym.vector import ContactForceVectorEnv

SIZES = (1, 16, 64, 256)


#: slices of each measurement: the fastest is the figure (a shared machine only ever slows a slice down)
SLICES = 5


def _timed(step, seconds: float, batch: int = 1) -> float:
    """Steps/s of ``step()`` (each call = ``batch`` env steps): the fastest of :data:`SLICES` slices of
    ``seconds`` / SLICES each, as ``timeit`` takes the best of its repeats."""
    for _ in range(5):
        step()
    best = 0.0
    for _ in range(SLICES):
        n, start = 0, time.perf_counter()
        while True:
            for _ in range(20):
                step()
            n += 20
            elapsed = time.perf_counter() - start
            if elapsed >= seconds / SLICES:
                best = max(best, n * batch / elapsed)
                break
    return best


def single_env(env: gym.Env, seconds: float, scale: float = 0.1) -> float:
    env.reset(seed=0)
    env.action_space.seed(0)
    actions = [env.action_space.sample() * scale for _ in range(512)]
    k = [0]

    def step():
        _, _, terminated, truncated, _ = env.step(actions[k[0] % 512])
        k[0] += 1
        if terminated or truncated:
            env.reset()

    return _timed(step, seconds)


def vector_env(envs, seconds: float, n_act: int) -> float:
    """Aggregate env steps/s of a vector env, Gymnasium's or SB3's (both autoreset inside)."""
    if isinstance(envs, gym.vector.VectorEnv):
        envs.reset(seed=0)
    else:  # SB3's VecEnv.reset takes no seed
        envs.reset()
    actions = np.random.default_rng(0).uniform(-0.1, 0.1, (512, envs.num_envs, n_act)).astype(np.float32)
    k = [0]

    def step():
        envs.step(actions[k[0] % 512])
        k[0] += 1

    return _timed(step, seconds, envs.num_envs)


def physics_ceiling(n: int, nthread: int, seconds: float) -> float:
    """Sim-steps/s of the batch stepping alone (RK4 at 1 ms plus the current-state stages)."""
    p = ArmWallPhysics(n, nthread=nthread)
    p.set_state(None, np.tile([0.0, 1.5], (n, 1)), np.zeros((n, 2)))
    torque = np.zeros((n, 2))
    return _timed(lambda: p.step(torque), seconds, n)


def rss_mib() -> float:
    with open("/proc/self/statm") as fh:
        return int(fh.read().split()[1]) * 4096 / 2**20


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=2.0, help="seconds per measurement (default: %(default)s)")
    ap.add_argument("--out", default="benchmarks/results/speed", help="output folder (default: %(default)s)")
    ap.add_argument("--check", action="store_true", help="fail where a ratio fell > 20 %% below the recorded one")
    ap.add_argument("--record", action="store_true", help="record this run's ratios for this kind of machine")
    args = ap.parse_args(argv)
    sec = args.seconds
    res: dict = {"reacher_v5": single_env(gym.make("Reacher-v5"), sec, scale=1.0)}
    reacher = res["reacher_v5"]
    print(f"Reacher-v5: {reacher:9.0f} steps/s (the reference of every ratio below)")

    res["single"] = {}
    for mode in ("residual", "gains", "torque"):
        for frame_skip in (1, 10):
            sps = single_env(gym.make("ContactForce-v0", action_mode=mode, frame_skip=frame_skip), sec)
            res["single"][f"{mode}_fs{frame_skip}"] = sps
            print(
                f"single env {mode:8s} frame_skip {frame_skip:2d}: {sps:9.0f} steps/s = {sps / reacher:6.2f} x Reacher-v5"
                f" ({sps * frame_skip:8.0f} control steps/s)"
            )

    res["vector"] = {}
    for nthread in (1, 2):
        for n in SIZES:
            envs = ContactForceVectorEnv(n, nthread=nthread)
            sps = vector_env(envs, sec, 2)
            envs.close()
            res["vector"][f"n{n}_t{nthread}"] = sps
            print(
                f"vector env N = {n:4d}, {nthread} thread(s): {sps:9.0f} env steps/s = {sps / reacher:6.2f} x Reacher-v5"
            )

    res["sync"] = {}
    for n in (16, 64):
        envs = gym.vector.SyncVectorEnv([lambda: gym.make("ContactForce-v0") for _ in range(n)])
        sps = vector_env(envs, sec, 2)
        envs.close()
        res["sync"][f"n{n}"] = sps
        native = res["vector"][f"n{n}_t2"]
        print(
            f"SyncVectorEnv over {n:3d} single envs: {sps:9.0f} env steps/s = {sps / reacher:6.2f} x Reacher-v5; "
            f"the native vector env is {native / sps:5.1f} x faster"
        )

    venv = ContactForceSB3VecEnv(64)
    res["sb3_n64"] = vector_env(venv, sec, 2)
    print(f"SB3 adapter N = 64: {res['sb3_n64']:9.0f} env steps/s = {res['sb3_n64'] / reacher:6.2f} x Reacher-v5")

    res["ceiling"] = {f"t{t}": physics_ceiling(256, t, sec) for t in (1, 2)}
    for t, sps in res["ceiling"].items():
        print(
            f"physics ceiling (MuJoCo batch stepping alone, N = 256, {t[1:]} thread(s)): {sps:9.0f} sim steps/s "
            f"= {sps / reacher:6.2f} x Reacher-v5"
        )

    gc.collect()
    before = rss_mib()
    envs = ContactForceVectorEnv(1024)
    envs.reset(seed=0)
    envs.step(np.zeros((1024, 2)))
    res["memory_per_env_kib_n1024"] = (rss_mib() - before) * 1024 / 1024
    print(f"memory at N = 1024: {res['memory_per_env_kib_n1024']:.1f} KiB per env")
    envs.close()

    res["machine"] = machine_kind()
    res["ratios"] = ratios(res)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "speed.json").write_text(json.dumps(res, indent=2))
    _plot(res, out / "speed.png")
    print(f"wrote {out / 'speed.json'}, {out / 'speed.png'}")
    recorded = json.loads(REFERENCE.read_text()) if REFERENCE.exists() else {}
    if args.record:
        recorded[res["machine"]] = res["ratios"]
        REFERENCE.write_text(json.dumps(recorded, indent=2, sort_keys=True) + "\n")
        print(f"recorded the ratios of {res['machine']} in {REFERENCE}")
    if args.check:
        fallen = regressions(res["ratios"], recorded.get(res["machine"]))
        if fallen:
            raise SystemExit("speed regression: " + "; ".join(fallen))
        print(f"every ratio within 20 % of {REFERENCE.name}'s for {res['machine']}")
    return res


#: the ratios recorded per kind of machine, the regression guard's reference
REFERENCE = Path(__file__).resolve().parent / "speed_reference.json"
#: how far below its recorded value a ratio may fall before the guard fails
TOLERANCE = 0.2


def machine_kind() -> str:
    """The kind of machine (architecture and core count): ratios are compared within a kind only."""
    return f"{platform.machine()}-{os.cpu_count()}cpu"


def ratios(res: dict) -> dict[str, float]:
    """The figures the guard holds: each against a reference measured in the same process."""
    reacher = res["reacher_v5"]
    out = {
        f"single_{mode}_x_reacher": res["single"][f"{mode}_fs1"] / reacher for mode in ("residual", "gains", "torque")
    }
    # a figure on two threads is held against a reference on two threads: against single-threaded
    # Reacher-v5 it also measured how free the machine's second core was (8.0-10.7x within an hour)
    out["vector_n256_t1_x_reacher"] = res["vector"]["n256_t1"] / reacher
    out["vector_n256_t2_x_ceiling"] = res["vector"]["n256_t2"] / res["ceiling"]["t2"]
    out["sb3_n64_x_vector_n64_t2"] = res["sb3_n64"] / res["vector"]["n64_t2"]
    out["vector_n64_x_sync_n64"] = res["vector"]["n64_t2"] / res["sync"]["n64"]
    return out


def regressions(now: dict[str, float], recorded: dict[str, float] | None) -> list[str]:
    """The ratios that fell more than :data:`TOLERANCE` below the recorded ones (none recorded: none)."""
    if not recorded:
        return []
    return [f"{k} {now[k]:.2f} < {(1 - TOLERANCE) * v:.2f} (recorded {v:.2f})" for k, v in recorded.items()
            if k in now and now[k] < (1 - TOLERANCE) * v]  # fmt: skip


def _plot(res: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    reacher = res["reacher_v5"]
    fig, ax = plt.subplots(figsize=(7, 4.4))
    for nthread, style in ((1, "o--"), (2, "o-")):
        ax.plot(
            SIZES,
            [res["vector"][f"n{n}_t{nthread}"] / reacher for n in SIZES],
            style,
            label=f"native vector env, {nthread} thread(s)",
        )
    ax.plot(
        [16, 64],
        [res["sync"][f"n{n}"] / reacher for n in (16, 64)],
        "s:",
        color="0.4",
        label="SyncVectorEnv over single envs",
    )
    ax.axhline(res["single"]["residual_fs1"] / reacher, color="tab:green", lw=1, label="single env (residual)")
    ax.axhline(res["ceiling"]["t2"] / reacher, color="k", lw=0.8, ls="-.", label="physics ceiling, 2 threads")
    ax.axhline(1.0, color="tab:red", lw=0.8, label="Reacher-v5")
    ax.set(
        xscale="log",
        yscale="log",
        xlabel="envs N",
        ylabel="env steps/s ÷ Reacher-v5 steps/s",
        title="ContactForce-v0 throughput (frame skip 1, this machine)",
    )
    ax.set_xticks(SIZES, [str(n) for n in SIZES])
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    main()
