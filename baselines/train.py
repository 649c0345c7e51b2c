"""Train a stable-baselines3 agent (SAC or PPO) on ``AUVStabilize-v0``.

The training loop is stable-baselines3's; what this module adds is the project's setup:

- hyperparameters from zoo-style YAML keyed by env id (``baselines/hyperparams/<algo>.yml``,
  :func:`load_hyperparams`);
- the native batched env through its SB3 adapter
  (:class:`~auv_gym.envs.sb3.AUVStabilizeSB3VecEnv`), wrapped in ``VecMonitor`` and, if the
  YAML asks, ``VecNormalize``;
- a periodic deterministic evaluation (:class:`ReseededEvalCallback`, an ``EvalCallback``
  that reseeds its eval env before every evaluation, so every evaluation runs the *same*
  episodes and "best" compares like with like);
- the best and last models saved with their ``VecNormalize`` statistics, the evaluations
  (``evaluations.npz``), the learning curves as a Rerun recording (``train.rrd``, through
  :mod:`auv_gym.rerun_log`) and ``metadata.json`` (seed, command, package versions, wall
  time, timesteps, hyperparameters);
- a tqdm progress bar (SB3's own needs ``rich``, which the project does not install).

Reproducibility: :func:`train` fixes torch to ``torch_threads`` threads (default 1: with
small MLPs one thread is as fast and its reductions are bitwise repeatable), seeds Python,
numpy and torch (``set_random_seed``), the model and the env, so the same seed and command
give the same parameters on the same machine (tested on a short run). The evaluations do
not touch the training random streams.

Output directory layout (``out``)::

    best_model.zip   best_model_vecnormalize.pkl   (best deterministic evaluation)
    last_model.zip   last_model_vecnormalize.pkl   (end of training)
    evaluations.npz  (EvalCallback's: timesteps, results, ep_lengths)
    train.rrd        (learning curves: train/episode_return, train/eval_mean_return, ...)
    metadata.json
"""

from __future__ import annotations

import json
import os
import platform
import random
import sys
import time
from dataclasses import dataclass
from importlib import metadata as importlib_metadata
from pathlib import Path
from typing import Any

import numpy as np
import yaml

ENV_ID = "AUVStabilize-v0"
ALGOS = ("sac", "ppo")
HYPERPARAMS_DIR = Path(__file__).resolve().parent / "hyperparams"
#: Keys of a hyperparameter entry that configure the run, not the algorithm's constructor.
RUN_KEYS = ("n_timesteps", "n_envs", "normalize", "eval_freq", "n_eval_episodes",
            "action_margin")
#: Hyperparameters that may be zoo-style linear schedules, ``"lin_<initial value>"``.
SCHEDULE_KEYS = ("learning_rate", "clip_range")
#: activation_fn names accepted in policy_kwargs.
ACTIVATIONS = ("relu", "tanh", "elu", "leaky_relu", "silu")
#: Offset of the eval env's seed from the training seed.
EVAL_SEED_OFFSET = 10_000
#: Suffix of the VecNormalize statistics saved beside a model ``<stem>.zip``.
VECNORM_SUFFIX = "_vecnormalize.pkl"
#: The files a run writes into its output directory (a rerun replaces them).
OUTPUT_FILES = ("best_model.zip", "best_model" + VECNORM_SUFFIX, "last_model.zip",
                "last_model" + VECNORM_SUFFIX, "evaluations.npz", "train.rrd",
                "train.rrd.partial", "metadata.json")
#: Packages whose versions metadata.json records.
VERSION_PACKAGES = ("numpy", "torch", "stable-baselines3", "gymnasium", "numba", "auv_gym")


def load_hyperparams(algo: str, env_id: str = ENV_ID, path: str | os.PathLike[str] | None = None
                     ) -> dict[str, Any]:
    """The hyperparameters of ``algo`` for ``env_id`` from a zoo-style YAML file.

    Args:
        algo: ``"sac"`` or ``"ppo"``.
        env_id: the top-level key of the YAML file.
        path: YAML file (default ``baselines/hyperparams/<algo>.yml``).

    Returns:
        A new dict (the entry of ``env_id``).

    Raises:
        ValueError: unknown algo, missing file or env id, or a malformed entry.
    """
    if algo not in ALGOS:
        raise ValueError(f"algo must be one of {ALGOS}, got {algo!r}")
    p = Path(path) if path is not None else HYPERPARAMS_DIR / f"{algo}.yml"
    if not p.is_file():
        raise ValueError(f"hyperparams: no such file {p}")
    with p.open() as f:
        data = yaml.safe_load(f)
    if not isinstance(data, dict) or env_id not in data:
        raise ValueError(f"hyperparams: {p} has no entry for {env_id!r}")
    entry = data[env_id]
    if not isinstance(entry, dict):
        raise ValueError(f"hyperparams: the entry {env_id!r} of {p} must be a mapping")
    return dict(entry)


def _policy_kwargs(raw: Any) -> dict[str, Any]:
    """YAML policy_kwargs → SB3 kwargs (``activation_fn`` given by name)."""
    import torch

    if raw is None:
        return {}
    if not isinstance(raw, dict):
        raise ValueError(f"hyperparams: policy_kwargs must be a mapping, got {raw!r}")
    kw = dict(raw)
    act = kw.get("activation_fn")
    if act is not None:
        table = {"relu": torch.nn.ReLU, "tanh": torch.nn.Tanh, "elu": torch.nn.ELU,
                 "leaky_relu": torch.nn.LeakyReLU, "silu": torch.nn.SiLU}
        if act not in table:
            raise ValueError(f"hyperparams: activation_fn must be one of {ACTIVATIONS}, "
                             f"got {act!r}")
        kw["activation_fn"] = table[act]
    return kw


def linear_schedule(value: Any, name: str) -> Any:
    """A number, or ``"lin_X"`` (zoo style): X decayed linearly to 0 over training."""
    if isinstance(value, str):
        if not value.startswith("lin_"):
            raise ValueError(f"hyperparams: {name} must be a number or 'lin_<value>', "
                             f"got {value!r}")
        try:
            start = float(value[4:])
        except ValueError:
            raise ValueError(f"hyperparams: {name}: bad schedule {value!r}") from None

        def schedule(progress_remaining: float) -> float:
            return progress_remaining * start

        return schedule
    return value


def widen_actions(venv: Any, margin: float) -> Any:
    """The agent's view of the env with its action box widened to ±(1 + margin).

    The env clips actions to [-1, 1] (and its reward penalizes the clipped action), so
    this changes nothing in the task; it lets a squashed policy (SAC's tanh) reach the
    actuator limits exactly with a finite pre-activation, which a bang-bang-like optimal
    control from far away needs. ``margin = 0`` returns ``venv`` unchanged.
    """
    from gymnasium import spaces
    from stable_baselines3.common.vec_env import VecEnvWrapper

    if not (isinstance(margin, int | float) and 0 <= margin < 10):
        raise ValueError(f"hyperparams: action_margin must be in [0, 10), got {margin!r}")
    if margin == 0:
        return venv
    low = venv.action_space.low * (1.0 + margin)
    high = venv.action_space.high * (1.0 + margin)

    class WidenedActions(VecEnvWrapper):
        def __init__(self, v: Any) -> None:
            super().__init__(v, action_space=spaces.Box(low, high, dtype=np.float32))

        def reset(self) -> Any:
            return self.venv.reset()

        def step_wait(self) -> Any:
            return self.venv.step_wait()

    return WidenedActions(venv)


def _policy_class(spec: Any) -> Any:
    """``"MlpPolicy"`` (an SB3 alias) as is, or ``"module:Class"`` imported."""
    if not isinstance(spec, str):
        raise ValueError(f"hyperparams: policy must be a string, got {spec!r}")
    if ":" not in spec:
        return spec
    import importlib

    module, _, name = spec.partition(":")
    try:
        return getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError) as e:
        raise ValueError(f"hyperparams: policy {spec!r} cannot be imported ({e})") from None


def package_versions() -> dict[str, str]:
    """Versions of Python and of :data:`VERSION_PACKAGES` (``"missing"`` if absent)."""
    out = {"python": platform.python_version()}
    for name in VERSION_PACKAGES:
        try:
            out[name] = importlib_metadata.version(name)
        except importlib_metadata.PackageNotFoundError:
            out[name] = "missing"
    return out


def vecnormalize_path(model_path: str | os.PathLike[str]) -> Path:
    """Where the VecNormalize statistics of ``<stem>.zip`` live: ``<stem>_vecnormalize.pkl``."""
    p = Path(model_path)
    stem = p.name[:-4] if p.name.endswith(".zip") else p.name
    return p.with_name(stem + VECNORM_SUFFIX)


def make_vec_env(n_envs: int, seed: int, env_kwargs: dict[str, Any],
                 normalize: dict[str, Any] | None, gamma: float, training: bool = True,
                 action_margin: float = 0.0) -> Any:
    """The SB3 adapter over the native vector env, in VecMonitor (and VecNormalize)."""
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from auv_gym.envs.sb3 import AUVStabilizeSB3VecEnv

    base = widen_actions(AUVStabilizeSB3VecEnv(n_envs, seed=seed, **env_kwargs), action_margin)
    venv: Any = VecMonitor(base)
    if normalize is not None:
        kw = {"norm_obs": True, "norm_reward": False, "gamma": gamma, **normalize}
        if not training:
            kw["norm_reward"] = False
        venv = VecNormalize(venv, training=training, **kw)
    return venv


@dataclass
class TrainResult:
    """What :func:`train` produced.

    Attributes:
        out: the output directory.
        best_model: path of best_model.zip (None when no evaluation ran).
        last_model: path of last_model.zip.
        metadata: the dict written to metadata.json.
        model: the trained SB3 model (in memory, as saved in last_model.zip).
        vec_normalize: the training env's VecNormalize (closed; its statistics are those
            saved beside last_model.zip), or None.
    """

    out: Path
    best_model: Path | None
    last_model: Path
    metadata: dict[str, Any]
    model: Any = None
    vec_normalize: Any = None


def _callbacks(eval_env: Any, out: Path, eval_freq_calls: int, n_eval_episodes: int,
               eval_seed: int, total: int, progress: bool, rec: Any) -> list[Any]:
    """EvalCallback (reseeded, saving VecNormalize with the best model), progress, Rerun."""
    from stable_baselines3.common.callbacks import BaseCallback, EvalCallback

    from baselines.sb3_policies import sync_rest_observation

    class SaveVecNormalize(BaseCallback):
        """Called on a new best: save the training VecNormalize beside best_model.zip."""

        def _on_step(self) -> bool:
            vn = self.model.get_vec_normalize_env()
            if vn is not None:
                vn.save(str(vecnormalize_path(out / "best_model.zip")))
            return True

    class ReseededEvalCallback(EvalCallback):
        """EvalCallback whose eval env is reseeded before each evaluation (same episodes)."""

        def _on_step(self) -> bool:
            if self.eval_freq > 0 and self.n_calls % self.eval_freq == 0:
                self.eval_env.seed(eval_seed)
            ok = super()._on_step()
            if self.eval_freq > 0 and self.n_calls % self.eval_freq == 0 and rec is not None:
                rec.on_eval(self.num_timesteps, self.evaluations_results[-1])
            return ok

    class SyncRestObservation(BaseCallback):
        """Keep a centered actor's rest observation in step with VecNormalize."""

        def _on_training_start(self) -> None:
            sync_rest_observation(self.model)

        def _on_step(self) -> bool:
            sync_rest_observation(self.model)
            return True

    class CurveCallback(BaseCallback):
        """Collect the training episodes' returns (VecMonitor's infos) for the recording."""

        def _on_step(self) -> bool:
            for info in self.locals.get("infos", ()):
                ep = info.get("episode")
                if ep is not None:
                    rec.on_episode(self.num_timesteps, float(ep["r"]), int(ep["l"]))
            return True

    class TqdmCallback(BaseCallback):
        def _on_training_start(self) -> None:
            from tqdm.auto import tqdm

            self.bar = tqdm(total=total, unit="step", dynamic_ncols=True, file=sys.stderr)

        def _on_step(self) -> bool:
            self.bar.update(self.training_env.num_envs)
            return True

        def _on_training_end(self) -> None:
            self.bar.close()

    cbs: list[Any] = [SyncRestObservation()]
    if eval_env is not None:
        cbs.append(ReseededEvalCallback(
            eval_env, n_eval_episodes=n_eval_episodes, eval_freq=eval_freq_calls,
            deterministic=True, best_model_save_path=str(out),
            log_path=str(out), callback_on_new_best=SaveVecNormalize(), verbose=0,
        ))
    if rec is not None:
        cbs.append(CurveCallback())
    if progress:
        cbs.append(TqdmCallback())
    return cbs


class _Curves:
    """Learning curves, sent to a Rerun recording at every evaluation (columns, not points)."""

    def __init__(self, path: Path, name: str) -> None:
        from auv_gym.rerun_log import Recording

        self.rec = Recording(path, blueprint="training", recording_name=name)
        self._ep_t: list[int] = []
        self._ep_r: list[float] = []
        self._ep_l: list[int] = []
        self.n_eval = 0

    def on_episode(self, t: int, ret: float, length: int) -> None:
        self._ep_t.append(t)
        self._ep_r.append(ret)
        self._ep_l.append(length)

    def flush_episodes(self) -> None:
        from auv_gym.rerun_log import log_scalars

        if self._ep_t:
            t = np.asarray(self._ep_t, dtype=np.int64)
            log_scalars(self.rec, "train/episode_return", t, np.asarray(self._ep_r),
                        timeline="step", points=True)
            log_scalars(self.rec, "train/episode_length", t,
                        np.asarray(self._ep_l, dtype=np.float64), timeline="step", points=True)
            self._ep_t, self._ep_r, self._ep_l = [], [], []

    def on_eval(self, t: int, returns: list[float]) -> None:
        from auv_gym.rerun_log import log_scalars

        r = np.asarray(returns, dtype=np.float64)
        idx = np.array([t], dtype=np.int64)
        log_scalars(self.rec, "train/eval_mean_return", idx, np.array([r.mean()]),
                    timeline="step")
        log_scalars(self.rec, "train/eval_min_return", idx, np.array([r.min()]),
                    timeline="step")
        self.flush_episodes()
        self.rec.flush()
        self.n_eval += 1

    def close(self) -> None:
        self.flush_episodes()
        self.rec.close()


def _check_int(name: str, value: Any, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def train(
    algo: str,
    *,
    timesteps: int | None = None,
    seed: int = 0,
    noise: str = "paper-high",
    out: str | os.PathLike[str] | None = None,
    hyperparams: dict[str, Any] | None = None,
    overrides: dict[str, Any] | None = None,
    eval_freq: int | None = None,
    n_eval_episodes: int | None = None,
    progress: bool = True,
    log_curves: bool = True,
    torch_threads: int = 1,
    command: str | None = None,
) -> TrainResult:
    """Train ``algo`` on AUVStabilize-v0 and write the run into ``out``.

    Args:
        algo: ``"sac"`` or ``"ppo"``.
        timesteps: total environment steps (default: the YAML's ``n_timesteps``).
        seed: seeds everything (model, training env; the eval env uses
            ``seed + EVAL_SEED_OFFSET``).
        noise: a ``--noise`` value of ``auv-gym evaluate`` (``paper-high``, ``rough-sea``,
            ``force-proportional``, ``correlated``, ...).
        out: output directory (default ``results/runs/<algo>-<seed>``).
        hyperparams: the entry to use (default :func:`load_hyperparams(algo)`).
        overrides: keys replacing those of ``hyperparams`` (e.g. a smaller net for tests).
        eval_freq: timesteps between evaluations (default the YAML's; 0 disables them).
        n_eval_episodes: episodes per evaluation (default the YAML's).
        progress: show a tqdm progress bar on stderr.
        log_curves: write the learning curves to ``out/train.rrd``.
        torch_threads: ``torch.set_num_threads`` for the run.
        command: the command line recorded in metadata.json.

    Returns:
        A :class:`TrainResult`.

    Raises:
        ValueError: bad arguments (naming them).
    """
    import torch
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.utils import set_random_seed

    from auv_gym.commands.evaluate import env_kwargs_for_noise

    if algo not in ALGOS:
        raise ValueError(f"algo must be one of {ALGOS}, got {algo!r}")
    seed = _check_int("seed", seed, 0)
    torch_threads = _check_int("torch_threads", torch_threads, 1)
    env_kwargs = env_kwargs_for_noise(noise)
    hp = dict(hyperparams) if hyperparams is not None else load_hyperparams(algo)
    hp.update(overrides or {})
    total = _check_int("timesteps", hp.get("n_timesteps") if timesteps is None else timesteps, 1)
    n_envs = _check_int("n_envs", hp.get("n_envs", 1), 1)
    normalize = hp.get("normalize", False)
    if normalize is True:
        normalize = {}
    elif normalize is False or normalize is None:
        normalize = None
    elif not isinstance(normalize, dict):
        raise ValueError(f"hyperparams: normalize must be true, false or a mapping, "
                         f"got {normalize!r}")
    freq = _check_int("eval_freq", hp.get("eval_freq", 10_000) if eval_freq is None
                      else eval_freq, 0)
    n_eval = _check_int("n_eval_episodes", hp.get("n_eval_episodes", 10)
                        if n_eval_episodes is None else n_eval_episodes, 1)
    margin = hp.get("action_margin", 0.0)
    if isinstance(margin, bool) or not (isinstance(margin, int | float) and 0 <= margin < 10):
        raise ValueError(f"hyperparams: action_margin must be in [0, 10), got {margin!r}")
    algo_kwargs = {k: v for k, v in hp.items() if k not in RUN_KEYS}
    for key in SCHEDULE_KEYS:
        if key in algo_kwargs:
            algo_kwargs[key] = linear_schedule(algo_kwargs[key], key)
    policy = _policy_class(algo_kwargs.pop("policy", "MlpPolicy"))
    algo_kwargs["policy_kwargs"] = _policy_kwargs(algo_kwargs.get("policy_kwargs"))
    gamma = float(algo_kwargs.get("gamma", 0.99))
    out_dir = Path(out) if out is not None else Path("results") / "runs" / f"{algo}-{seed}"
    out_dir.mkdir(parents=True, exist_ok=True)
    for name in OUTPUT_FILES:  # a previous run's outputs would be mistaken for this one's
        (out_dir / name).unlink(missing_ok=True)

    prev_threads = torch.get_num_threads()
    torch.set_num_threads(torch_threads)
    set_random_seed(seed)
    random.seed(seed)
    train_env = make_vec_env(n_envs, seed, env_kwargs, normalize, gamma, training=True,
                             action_margin=margin)
    eval_env = None
    if freq > 0:
        eval_env = make_vec_env(min(n_eval, 10), seed + EVAL_SEED_OFFSET, env_kwargs,
                                normalize, gamma, training=False, action_margin=margin)
    cls = SAC if algo == "sac" else PPO
    curves = _Curves(out_dir / "train.rrd", f"{algo} seed {seed}") if log_curves else None
    t0 = time.perf_counter()
    try:
        model = cls(policy, train_env, seed=seed, device="cpu", verbose=0, **algo_kwargs)
        cbs = _callbacks(eval_env, out_dir, max(1, freq // n_envs), n_eval,
                         seed + EVAL_SEED_OFFSET, total, progress, curves)
        model.learn(total_timesteps=total, callback=cbs)
        wall = time.perf_counter() - t0
        last = out_dir / "last_model.zip"
        model.save(str(last))
        if normalize is not None:
            train_env.save(str(vecnormalize_path(last)))
    finally:
        if curves is not None:
            curves.close()
        train_env.close()
        if eval_env is not None:
            eval_env.close()
        torch.set_num_threads(prev_threads)
    best = out_dir / "best_model.zip"
    evals = None
    if (out_dir / "evaluations.npz").is_file() and freq > 0:
        with np.load(out_dir / "evaluations.npz") as z:
            res = z["results"].mean(axis=1)
            evals = {"timesteps": z["timesteps"].tolist(), "mean_return": res.tolist(),
                     "best_timestep": int(z["timesteps"][int(np.argmax(res))]),
                     "best_mean_return": float(res.max())}
    meta = {
        "algo": algo,
        "env_id": ENV_ID,
        "noise": noise,
        "env_kwargs": env_kwargs,
        "seed": seed,
        "timesteps": int(model.num_timesteps),
        "requested_timesteps": total,
        "n_envs": n_envs,
        "hyperparams": {k: v for k, v in hp.items()},
        "normalize": normalize,
        "eval": None if freq == 0 else {"freq": freq, "episodes": n_eval,
                                        "seed": seed + EVAL_SEED_OFFSET,
                                        "deterministic": True, **(evals or {})},
        "command": command if command is not None else " ".join(sys.argv),
        "torch_threads": torch_threads,
        "wall_time_s": round(wall, 2),
        "versions": package_versions(),
        "machine": {"platform": platform.platform(), "processor": platform.machine(),
                    "cpu_count": os.cpu_count()},
    }
    (out_dir / "metadata.json").write_text(json.dumps(meta, indent=2) + "\n")
    return TrainResult(out_dir, best if best.is_file() else None, last, meta, model,
                       train_env if normalize is not None else None)


def export_model(run_dir: str | os.PathLike[str], dest: str | os.PathLike[str], *,
                 which: str = "best", command: str | None = None) -> dict[str, Any]:
    """Copy a run's model and statistics to ``dest.zip`` / ``dest_vecnormalize.pkl`` and
    record how it was made in ``dest.json`` (the run's metadata.json, plus what was copied;
    the learning curves stay in the run's train.rrd: recordings are not committed).

    Args:
        run_dir: a :func:`train` output directory.
        dest: destination path without suffix, e.g. ``baselines/models/sac_auvstabilize``.
        which: ``"best"`` (best deterministic evaluation) or ``"last"``.
        command: the export command, recorded.

    Returns:
        The dict written to ``dest.json``.
    """
    import shutil

    if which not in ("best", "last"):
        raise ValueError(f"which must be 'best' or 'last', got {which!r}")
    run = Path(run_dir)
    src = run / f"{which}_model.zip"
    if not src.is_file():
        raise ValueError(f"{src}: no such model (did the run evaluate?)")
    meta = json.loads((run / "metadata.json").read_text())
    d = Path(str(dest).removesuffix(".zip"))
    d.parent.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(src, d.with_name(d.name + ".zip"))
    vn = vecnormalize_path(src)
    files = [d.name + ".zip"]
    if vn.is_file():
        shutil.copyfile(vn, d.with_name(d.name + VECNORM_SUFFIX))
        files.append(d.name + VECNORM_SUFFIX)
    meta["exported"] = {"from": str(src), "which": which, "files": files,
                        "export_command": command}
    if which == "best" and meta.get("eval"):
        meta["exported"]["timestep"] = meta["eval"].get("best_timestep")
    d.with_name(d.name + ".json").write_text(json.dumps(meta, indent=2) + "\n")
    return meta
