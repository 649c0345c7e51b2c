"""Train a stable-baselines3 agent (SAC or PPO) on ``AUVStabilize-v0``.

The training loop is stable-baselines3's; what this module adds is the project's setup:

- hyperparameters from rl-zoo3 YAML files keyed by env id
  (``auv_gym/rl/hyperparams/<algo>.yml``, read and validated by :mod:`auv_gym.rl.hparams`:
  every mistake is a ``ValueError`` naming the key, raised before anything is built);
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

Outputs never mix runs: the run writes into a fresh staging folder beside ``out``
(:func:`auv_gym.outputs.staged_dir`) that replaces the previous outputs only when the run
has finished; a bad hyperparameter file, Ctrl-C or a crash leaves the previous run as it
was, and no empty folder. ``metadata.json`` is written last and describes the files beside
it (their names, and for the models their sha256 and their statistics' sha256, which
:func:`auv_gym.rl.policy.load_sb3_policy` checks). A model trained with an
``action_margin`` is saved on the env's action box (:func:`auv_gym.rl.sb3_policies.
fold_action_margin`), so plain ``SAC.load(path, env=env)`` works.

Output directory layout (``out``)::

    best_model.zip   best_model_vecnormalize.pkl   (best deterministic evaluation)
    last_model.zip   last_model_vecnormalize.pkl   (end of training)
    evaluations.npz  (EvalCallback's: timesteps, results, ep_lengths)
    train.rrd        (learning curves: train/episode_return, train/eval_mean_return, ...)
    metadata.json
    .auv_gym-output.json (the staging manifest)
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

from auv_gym.rl.hparams import (  # noqa: F401  (re-exported)
    ALGOS,
    ENV_ID,
    HYPERPARAMS_DIR,
    RUN_KEYS,
    check_hyperparams,
    check_int,
    load_hyperparams,
)
from auv_gym.rl.policy import VECNORM_SUFFIX, describe_models, vecnormalize_path

#: Offset of the eval env's seed from the training seed.
EVAL_SEED_OFFSET = 10_000
#: Most rows of the eval env: up to this many evaluation episodes run in one pass of the
#: batched env (each ``predict`` serves all rows; 20 episodes in one 300-step pass instead
#: of two, see TUNING.md).
EVAL_ROWS = 32
#: The model files of a run (described in metadata.json's "models").
MODEL_FILES = ("best_model.zip", "last_model.zip")
#: Packages whose versions metadata.json records.
VERSION_PACKAGES = ("numpy", "torch", "stable-baselines3", "gymnasium", "numba", "auv_gym")


def linear_schedule(value: Any, name: str) -> Any:
    """A number, or ``"lin_X"`` (zoo style): X decayed linearly to 0 over training, as
    stable-baselines3's ``LinearSchedule(X, 0, 1)`` (a class, so a saved model holds no
    pickled function)."""
    if isinstance(value, str):
        if not value.startswith("lin_"):
            raise ValueError(f"hyperparams: {name} must be a number or 'lin_<value>', "
                             f"got {value!r}")
        from stable_baselines3.common.utils import LinearSchedule

        try:
            start = float(value[4:])
        except ValueError:
            raise ValueError(f"hyperparams: {name}: bad schedule {value!r}") from None
        return LinearSchedule(start, 0.0, 1.0)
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


def package_versions() -> dict[str, str]:
    """Versions of Python and of :data:`VERSION_PACKAGES` (``"missing"`` if absent)."""
    out = {"python": platform.python_version()}
    for name in VERSION_PACKAGES:
        try:
            out[name] = importlib_metadata.version(name)
        except importlib_metadata.PackageNotFoundError:
            out[name] = "missing"
    return out


def make_vec_env(n_envs: int, seed: int, env_kwargs: dict[str, Any],
                 normalize: dict[str, Any] | None, gamma: float, training: bool = True,
                 action_margin: float = 0.0, env_id: str = ENV_ID,
                 randomize: bool = False, belief: bool = False) -> Any:
    """The SB3 adapter over the native vector env, in VecMonitor (and VecNormalize).

    With ``randomize`` the rows are ``n_envs`` :class:`~auv_gym.envs.randomize.
    DomainRandomizedEnv` in SB3's ``DummyVecEnv`` instead (each row draws its own vehicle,
    noise, current and initial box at every episode; ``env_kwargs`` may then hold none of
    the drawn keys, so the noise scenario's keywords are dropped). With ``belief`` (and
    ``obs_mode="sensors"`` in ``env_kwargs``) each row observes its filter's belief
    (:func:`auv_gym.rl.belief.wrap_vec_belief`)."""
    from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor, VecNormalize

    from auv_gym.envs.sb3 import AUVStabilizeSB3VecEnv

    if randomize:
        from auv_gym.envs.randomize import DRAWN_KEYS, DomainRandomizedEnv

        fixed = {k: v for k, v in env_kwargs.items() if k not in DRAWN_KEYS}
        inner: Any = DummyVecEnv([lambda: DomainRandomizedEnv(env_id, **fixed)] * n_envs)
        inner.seed(seed)
    else:
        inner = AUVStabilizeSB3VecEnv(n_envs, seed=seed, env_id=env_id, **env_kwargs)
    if belief:
        if randomize:
            raise ValueError("obs 'belief' cannot be combined with randomize (the filter "
                             "uses the nominal vehicle and noise)")
        from auv_gym.rl.belief import wrap_vec_belief

        inner = wrap_vec_belief(inner)
    base = widen_actions(inner, action_margin)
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


def save_statistics(vn: Any, path: str | os.PathLike[str], action_space: Any) -> None:
    """Save a live ``VecNormalize`` with ``action_space`` as its box (the env's, not the
    widened one: ``VecNormalize.load(path, venv)`` keeps the box it was pickled with)."""
    old = vn.action_space
    vn.action_space = action_space
    try:
        vn.save(str(path))
    finally:
        vn.action_space = old


def _callbacks(eval_env: Any, out: Path, eval_freq_calls: int, n_eval_episodes: int,
               eval_seed: int, total: int, progress: bool, rec: Any,
               env_box: Any) -> list[Any]:
    """EvalCallback (reseeded, saving VecNormalize with the best model), progress, Rerun."""
    from stable_baselines3.common.callbacks import BaseCallback, EvalCallback

    from auv_gym.rl.sb3_policies import sync_rest_observation

    class SaveVecNormalize(BaseCallback):
        """Called on a new best: save the training VecNormalize beside best_model.zip."""

        def _on_step(self) -> bool:
            vn = self.model.get_vec_normalize_env()
            if vn is not None:
                save_statistics(vn, vecnormalize_path(out / "best_model.zip"), env_box)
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


class HyperparamsError(ValueError):
    """The hyperparameters (or the algorithm's constructor) refused the run's settings."""


def _fold_saved(path: Path, cls: Any, margin: float, env_box: Any) -> None:
    """Re-save a model that EvalCallback saved on the widened box, on the env's box."""
    from auv_gym.rl.safe_load import safe_custom_objects
    from auv_gym.rl.sb3_policies import fold_action_margin

    custom, _ = safe_custom_objects(path)
    model = cls.load(str(path), device="cpu", custom_objects=custom)
    fold_action_margin(model, margin)
    model.save(str(path))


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
    task: str = ENV_ID,
    obs: str = "state",
    randomize: bool = False,
    actuation: str = "wrench",
) -> TrainResult:
    """Train ``algo`` on a task of the suite and write the run into ``out`` (staged).

    Args:
        algo: ``"sac"`` or ``"ppo"``.
        timesteps: total environment steps (default: the YAML's ``n_timesteps``).
        seed: seeds everything (model, training env; the eval env uses
            ``seed + EVAL_SEED_OFFSET``).
        noise: a ``--noise`` value of ``auv-gym evaluate`` (``paper-high``, ``rough-sea``,
            ``force-proportional``, ``correlated``, ...).
        out: output directory (default ``results/runs/<algo>-<seed>``); replaced whole when
            the run has finished, untouched if it fails.
        hyperparams: the entry to use (default :func:`load_hyperparams(algo)`).
        overrides: keys replacing those of ``hyperparams`` (e.g. a smaller net for tests).
        eval_freq: timesteps between evaluations (default the YAML's; 0 disables them).
        n_eval_episodes: episodes per evaluation (default the YAML's).
        progress: show a tqdm progress bar on stderr.
        log_curves: write the learning curves to ``out/train.rrd``.
        torch_threads: ``torch.set_num_threads`` for the run.
        command: the command line recorded in metadata.json.
        task: the env id (a key of :data:`auv_gym.envs.tasks.TASKS`); the hyperparameter
            file's entry of that id is used.
        obs: ``"state"`` or ``"sensors"`` (the env's ``obs_mode``), or ``"belief"``: the
            sensors env observed through LQG's filter (:mod:`auv_gym.rl.belief`).
        actuation: the env's actuation (``wrench``, ``thrusters``, ``torpedo``).
        randomize: train under domain randomization (:mod:`auv_gym.envs.randomize`:
            vehicle ±20 %, noise preset and scale, OU current, initial box; ``noise`` is
            then not used for training); the evaluations stay on the nominal env of
            ``noise``.

    Returns:
        A :class:`TrainResult`.

    Raises:
        HyperparamsError: a bad hyperparameter (``"hyperparams: <key>: ..."``), raised
            before any folder is created.
        auv_gym.outputs.OutputError: ``out`` may not be written (before anything runs).
        ValueError: other bad arguments (naming them).
    """
    import torch
    from gymnasium import spaces
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.utils import set_random_seed

    from auv_gym.evaluation import env_kwargs_for_noise
    from auv_gym.outputs import check_replaceable, staged_dir
    from auv_gym.rl.sb3_policies import fold_action_margin

    if algo not in ALGOS:
        raise ValueError(f"algo must be one of {ALGOS}, got {algo!r}")
    seed = check_int("seed", seed, 0)
    torch_threads = check_int("torch_threads", torch_threads, 1)
    from auv_gym.envs.tasks import TASKS

    if task not in TASKS:
        raise ValueError(f"unknown task {task!r}; known: {', '.join(TASKS)}")
    if obs not in ("state", "sensors", "belief"):
        raise ValueError(f"obs must be 'state', 'sensors' or 'belief', got {obs!r}")
    from auv_gym.envs.actuation import ACTUATIONS

    if actuation not in ACTUATIONS:
        raise ValueError(f"actuation must be one of {', '.join(ACTUATIONS)}, "
                         f"got {actuation!r}")
    env_kwargs = env_kwargs_for_noise(noise)
    if obs != "state":
        env_kwargs["obs_mode"] = "sensors"
    if actuation != "wrench":
        env_kwargs["actuation"] = actuation
    belief = obs == "belief"
    hp = (dict(hyperparams) if hyperparams is not None
          else load_hyperparams(algo, env_id=task))
    hp.update(overrides or {})
    if timesteps is not None:
        hp["n_timesteps"] = timesteps
    if eval_freq is not None:
        hp["eval_freq"] = eval_freq
    if n_eval_episodes is not None:
        hp["n_eval_episodes"] = n_eval_episodes
    try:
        cfg = check_hyperparams(algo, hp)
    except ValueError as e:
        raise HyperparamsError(str(e)) from None
    total, n_envs, normalize = cfg["n_timesteps"], cfg["n_envs"], cfg["normalize"]
    freq, n_eval, margin = cfg["eval_freq"], cfg["n_eval_episodes"], cfg["action_margin"]
    policy, algo_kwargs = cfg["policy"], cfg["algo_kwargs"]
    gamma = float(algo_kwargs.get("gamma", 0.99))
    out_dir = Path(out) if out is not None else Path("results") / "runs" / f"{algo}-{seed}"
    check_replaceable(out_dir)

    prev_threads = torch.get_num_threads()
    torch.set_num_threads(torch_threads)
    set_random_seed(seed)
    random.seed(seed)
    train_env = make_vec_env(n_envs, seed, env_kwargs, normalize, gamma, training=True,
                             action_margin=margin, env_id=task, randomize=randomize,
                             belief=belief)
    env_box = spaces.Box(-1.0, 1.0, shape=train_env.action_space.shape, dtype=np.float32)
    eval_env = None
    if freq > 0:
        eval_env = make_vec_env(min(n_eval, EVAL_ROWS), seed + EVAL_SEED_OFFSET, env_kwargs,
                                normalize, gamma, training=False, action_margin=margin,
                                env_id=task, belief=belief)
    cls = SAC if algo == "sac" else PPO
    curves = None
    try:
        try:  # the constructor's own checks, before any folder exists
            model = cls(policy, train_env, seed=seed, device="cpu", verbose=0, **algo_kwargs)
        except (TypeError, ValueError, AssertionError) as e:
            msg = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
            raise HyperparamsError(f"hyperparams: {cls.__name__} refused them: {msg}") from None
        info = {"command": command if command is not None else " ".join(sys.argv)}
        with staged_dir(out_dir, info=info) as stage:
            curves = (_Curves(stage / "train.rrd", f"{algo} seed {seed}") if log_curves
                      else None)
            t0 = time.perf_counter()
            cbs = _callbacks(eval_env, stage, max(1, freq // n_envs), n_eval,
                             seed + EVAL_SEED_OFFSET, total, progress, curves, env_box)
            model.learn(total_timesteps=total, callback=cbs)
            wall = time.perf_counter() - t0
            if curves is not None:
                curves.close()
                curves = None
            fold_action_margin(model, margin)
            model.save(str(stage / "last_model.zip"))
            if normalize is not None:
                save_statistics(train_env, vecnormalize_path(stage / "last_model.zip"),
                                env_box)
            if margin and (stage / "best_model.zip").is_file():
                _fold_saved(stage / "best_model.zip", cls, margin, env_box)
            meta = _metadata(stage, algo, noise, env_kwargs, seed, model, total, n_envs, hp,
                             normalize, freq, n_eval, info["command"], torch_threads, wall)
            meta["env_id"], meta["obs"], meta["actuation"] = task, obs, actuation
            if randomize:
                from dataclasses import asdict

                from auv_gym.envs.randomize import Ranges

                meta["randomization"] = {k: (list(v) if isinstance(v, tuple) else v)
                                         for k, v in asdict(Ranges()).items()}
            (stage / "metadata.json").write_text(json.dumps(meta, indent=2) + "\n")
    finally:
        if curves is not None:
            curves.close()
        train_env.close()
        if eval_env is not None:
            eval_env.close()
        torch.set_num_threads(prev_threads)
    best = out_dir / "best_model.zip"
    return TrainResult(out_dir, best if best.is_file() else None, out_dir / "last_model.zip",
                       meta, model, train_env if normalize is not None else None)


def _metadata(stage: Path, algo: str, noise: str, env_kwargs: dict[str, Any], seed: int,
              model: Any, total: int, n_envs: int, hp: dict[str, Any],
              normalize: dict[str, Any] | None, freq: int, n_eval: int, command: str,
              torch_threads: int, wall: float) -> dict[str, Any]:
    """metadata.json: how the run was made, and the files beside it (with hashes)."""
    evals = None
    if (stage / "evaluations.npz").is_file() and freq > 0:
        with np.load(stage / "evaluations.npz") as z:
            res = z["results"].mean(axis=1)
            evals = {"timesteps": z["timesteps"].tolist(), "mean_return": res.tolist(),
                     "best_timestep": int(z["timesteps"][int(np.argmax(res))]),
                     "best_mean_return": float(res.max())}
    files = sorted(str(q.relative_to(stage)) for q in stage.rglob("*")
                   if q.is_file() and not q.name.startswith("."))
    return {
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
        "command": command,
        "torch_threads": torch_threads,
        "wall_time_s": round(wall, 2),
        "versions": package_versions(),
        "machine": {"platform": platform.platform(), "processor": platform.machine(),
                    "cpu_count": os.cpu_count()},
        "files": [*files, "metadata.json"],
        "models": describe_models(stage, list(MODEL_FILES)),
    }


def export_model(run_dir: str | os.PathLike[str], dest: str | os.PathLike[str], *,
                 which: str = "best", command: str | None = None) -> dict[str, Any]:
    """Copy a run's model and statistics to ``dest.zip`` / ``dest_vecnormalize.pkl`` and
    record how it was made in ``dest.json`` (the run's metadata.json, plus what was copied
    and its ``"models"`` entry with the hashes the loader checks; the learning curves stay
    in the run's train.rrd: recordings are not committed).

    Args:
        run_dir: a :func:`train` output directory.
        dest: destination path without suffix, e.g. ``auv_gym/rl/models/sac_auvstabilize``.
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
    meta.pop("files", None)  # the run folder's; the exported files are these:
    meta["models"] = describe_models(d.parent, [d.name + ".zip"])
    meta["exported"] = {"from": str(src), "which": which, "files": files,
                        "export_command": command}
    if which == "best" and meta.get("eval"):
        meta["exported"]["timestep"] = meta["eval"].get("best_timestep")
    d.with_name(d.name + ".json").write_text(json.dumps(meta, indent=2) + "\n")
    return meta
