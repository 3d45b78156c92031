"""DexMachina's curriculum: the gain-decay schedule of its virtual object controllers.

Source: ``MandiZhao/dexmachina`` at commit 8fb84deab7cd2578ee040faeb8e0072d33ecc9f3,
``dexmachina/envs/curriculum.py`` (``get_curriculum_cfg`` lines 7–50, ``Curriculum`` 54–440), fed
by ``dexmachina/envs/base_env.py`` ``reset_idx`` (lines 884–900: per reset, each reward key's
episode sum divided by the max episode length and averaged over the envs reset, and the achieved
length ``int(0.5 · previous + 0.5 · mean progressed length)``). Re-written here, pure state
(numpy only): no simulator, no torch.

A PD controller drives the object towards the demo (``eadex.assist``); its gains start at
``kp_init, kv_init, force_range_init`` on all 7 object DoFs and are lowered, step by step, once
the policy's rewards say it copes: at epoch e (:meth:`ObjectCurriculum.update`, once per epoch,
``Curriculum.set_curriculum``) gains change only when

* ``e >= wait_epochs`` (L188),
* every reward key's window (the last ``deque_len`` progress records) is full, its mean is
  ``>= rew_thresholds[key]`` and, unless ``skip_grad``, ``|mean(np.gradient(window))| <=
  grad_threshold`` (L193–208, L350–358),
* at least ``cooldown`` = 40 epochs passed since the last change (L210, hard-coded there),
* the window of achieved lengths is full and its mean ``>= max_episode_length - 2`` (L214–221);

(schedule ``"fixed"`` checks only the wait, L191). Then either the gains are **dialled back**
— when the window-mean achieved length is below ``dialback_ep_len`` and more than
``dialback_min_epochs`` passed since the last change: the gains before the last decay times
``dialback_ratios`` (L224–249) — or decayed by the schedule: ``"exp"`` multiplies kp, kv, fr by
``upper_ratios`` and zeroes all once kp < 0.05 or fr < 0.01 (L251–260); ``"uniform"`` keeps an
upper and a lower bound (upper ×= ``upper_ratios``; lower ×= ``lower_ratios`` ("fast") or
= upper · ``lower_ratios`` ("slow"); zeroed like "exp", the lower bound alone when its kp < 0.1;
L262–290) and samples every env's gains per DoF uniformly between them (L315–337); ``"fixed"``
decays every ``interval`` epochs after the wait (L136–183). After a change the windows are
cleared (L425–437). Past ``zero_epoch`` every decayed gain (``decay_terms``) is zero (L393–401);
with a ``gain_mode`` that decays kp only, kv and fr keep their values, as in the source.

Where this differs from the source (each on purpose):

* The hard stop past ``zero_epoch`` sets the decayed gains to zero and **returns them**; the source
  zeroes its bookkeeping but returns before ``reset_object_gains``, so its simulator kept the old
  gains (L393–401 vs L425–428).
* A dial-back needs a previous decay to return to; the source would index an empty history
  (L238) — there the dial-back is skipped.
* ``fixed_mode="lin"`` is refused: its second stage uses ``mid_gains`` before assignment (L172).
* Genesis-only parts are left out: ``decay_solimp`` (contact softness) and ``decay_rew`` (reward
  weights ×0.95 once the gains are zero — EaDex's annealer owns the weights).
* Sampling uses a seeded ``numpy`` generator (the source: ``torch.rand`` after
  ``torch.manual_seed(seed)``), so draws differ from the source's numbers, not in distribution.

Progress records: the source appends one per ``reset_idx`` call (with thousands of envs, several
per epoch). :class:`CurriculumSignals` takes one value or a sequence per epoch (one per reset batch);
``deque_len`` counts records, not epochs. EaDex's trainer (:mod:`eadex.train`) feeds one record per
control step at which whole episodes ended (:class:`eadex.vecenv.RolloutStats`), with the weighted
reward terms as the source sums them; :func:`eadex.train_config.curriculum_schedule` scales the
example's epoch counts to a run's budget.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

#: the reward keys DexMachina's curriculum knows (curriculum.py L111), in its order (rewards.py
#: ``get_reward_keys``: task, imi, con, bc — each only when its weight is > 0)
REWARD_KEYS: tuple[str, ...] = ("task", "imi", "con", "bc")
GAIN_TERMS: tuple[str, ...] = ("kp", "kv", "fr")
#: object DoFs a gain array has columns for (base x, y, z, rx, ry, rz, articulation)
NUM_DOFS = 7


def _ratios(kp: float, kv: float, fr: float) -> dict[str, float]:
    return {"kp": kp, "kv": kv, "fr": fr}


@dataclass(frozen=True)
class CurriculumConfig:
    """DexMachina's ``get_curriculum_cfg`` defaults (curriculum.py L8–46) plus the constants its
    code hard-codes (``cooldown`` L210, ``length_margin`` L219, ``zero_kp``/``zero_fr`` L256/L280,
    ``zero_lower_kp`` L286, ``length_ema`` base_env.py L888). :meth:`train_rl_example` gives the
    settings of the repository's example training command.

    Attributes:
        kp_init, kv_init, force_range_init: initial gains on all 7 object DoFs (N/m or N·m/rad, N·s/m
            or N·m·s/rad, N or N·m).
        wait_epochs: no change before this epoch. schedule: ``exp``, ``uniform`` or ``fixed``.
        deque_len: window length in progress records (one per reset batch). interval: epochs between
            ``fixed`` decays. fixed_mode: ``exp`` or ``uniform`` sampling of the ``fixed`` schedule.
        deque_freq: keep every n-th reward record. grad_threshold: max |mean gradient| of a reward window.
        gain_mode: ``all``, or the first of kp, kv, fr it names (the only gain that decays).
        uniform_mode: ``fast`` (lower bound x= ratio) or ``slow`` (lower = upper x ratio).
        upper_ratios, lower_ratios: per-decay factors of the upper / lower gain bounds (kp, kv, fr).
        seed: seed of the per-env gain sampling. rew_thresholds: window-mean reward per key (task,
            imi, con, bc) that every decay needs. resample_every_epoch: resample the gains every n
            epochs (-1: only on a change). skip_grad: ignore the reward-gradient condition.
        zero_epoch: past this epoch every decayed gain (``decay_terms``) is zero (the hard stop).
        dialback_ep_len: below this window-mean episode length a change dials the gains back.
        dialback_min_epochs: epochs since the last change a dial-back needs.
        dialback_ratios: factors on the gains before the last decay at a dial-back.
        cooldown: epochs between two changes. length_margin: how far below the max episode length
            the window-mean length may stay. zero_kp, zero_fr: below these the gains become zero.
        zero_lower_kp: below this the lower bound becomes zero. length_ema: weight of the previous
            achieved length in its running average.
    """

    kp_init: float = 1000.0
    kv_init: float = 10.0
    force_range_init: float = 50.0
    wait_epochs: int = 2000
    schedule: str = "exp"
    deque_len: int = 100
    interval: int = 500
    fixed_mode: str = "exp"
    deque_freq: int = 1
    grad_threshold: float = 1e-4
    gain_mode: str = "all"
    uniform_mode: str = "fast"
    upper_ratios: dict[str, float] = field(default_factory=lambda: _ratios(0.5, 0.9, 0.95))
    lower_ratios: dict[str, float] = field(default_factory=lambda: _ratios(0.5, 0.8, 0.9))
    seed: int = 42
    rew_thresholds: dict[str, float] = field(
        default_factory=lambda: {"task": 0.5, "con": 0.05, "imi": 0.05, "bc": 0.05}
    )
    resample_every_epoch: int = -1
    skip_grad: bool = False
    zero_epoch: int = 30000
    dialback_ep_len: float = 50.0
    dialback_min_epochs: int = 500
    dialback_ratios: dict[str, float] = field(default_factory=lambda: _ratios(0.98, 0.98, 0.98))
    cooldown: int = 40
    length_margin: float = 2.0
    zero_kp: float = 0.05
    zero_fr: float = 0.01
    zero_lower_kp: float = 0.1
    length_ema: float = 0.5

    def __post_init__(self) -> None:
        def bad(name: str, why: str) -> ValueError:
            return ValueError(f"CurriculumConfig.{name} {why}, got {getattr(self, name)!r}")

        if self.schedule not in ("fixed", "exp", "uniform"):
            raise bad("schedule", "must be 'fixed', 'exp' or 'uniform'")
        if self.fixed_mode not in ("exp", "uniform"):
            raise bad("fixed_mode", "must be 'exp' or 'uniform' ('lin' is broken in the source, L172)")
        if self.uniform_mode not in ("fast", "slow"):
            raise bad("uniform_mode", "must be 'fast' or 'slow'")
        if self.gain_mode != "all" and not any(t in self.gain_mode for t in GAIN_TERMS):
            raise bad("gain_mode", "must be 'all' or name kp, kv or fr")
        for name in ("deque_len", "interval", "deque_freq"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < (2 if name == "deque_len" else 1):
                raise bad(name, "must be an int >= 2" if name == "deque_len" else "must be an int >= 1")
        for name in ("upper_ratios", "lower_ratios", "dialback_ratios"):
            d = getattr(self, name)
            if not all(math.isfinite(float(d.get(t, 1.0))) and d.get(t, 1.0) >= 0 for t in GAIN_TERMS):
                raise bad(name, "must map kp, kv, fr to finite ratios >= 0")
        if any(k not in REWARD_KEYS for k in self.rew_thresholds):
            raise bad("rew_thresholds", f"keys must be among {REWARD_KEYS}")
        if min(self.kp_init, self.kv_init, self.force_range_init) < 0:
            raise ValueError("CurriculumConfig: initial gains must be >= 0")

    @property
    def decay_terms(self) -> tuple[str, ...]:
        """The gains the schedule lowers, parsed as the source does (L70–80: ``"all"``, else the
        first of kp, kv, fr named in ``gain_mode`` — so ``"kpkv"`` decays kp only)."""
        if self.gain_mode == "all":
            return GAIN_TERMS
        return (next(t for t in GAIN_TERMS if t in self.gain_mode),)

    @classmethod
    def train_rl_example(cls, max_epochs: int = 5000) -> CurriculumConfig:
        """The curriculum of ``examples/train_rl.sh`` (same commit) over ``constructors.py``'s
        argparse defaults (L315–346): kp 80, kv 5, fr 50, ``uniform``/``slow``, wait 100, ratios
        upper (0.9, 0.9, 1) lower (0.8, 0.8, 1), thresholds (task 0.6, con/imi/bc 0.01), window 30,
        ``skip_grad``, dial-back below 80 steps with ratios (0.98, 1, 1), hard stop at
        ``max_epochs - 1000`` (``--num_zero_epoch`` default, L162)."""
        return cls(
            kp_init=80.0,
            kv_init=5.0,
            force_range_init=50.0,
            wait_epochs=100,
            schedule="uniform",
            deque_len=30,
            interval=500,
            fixed_mode="uniform",
            deque_freq=1,
            grad_threshold=0.001,
            gain_mode="all",
            uniform_mode="slow",
            upper_ratios=_ratios(0.9, 0.9, 1.0),
            lower_ratios=_ratios(0.8, 0.8, 1.0),
            rew_thresholds={"task": 0.6, "con": 0.01, "imi": 0.01, "bc": 0.01},
            resample_every_epoch=-1,
            skip_grad=True,
            zero_epoch=max(int(max_epochs) - 1000, 0),
            dialback_ep_len=80.0,
            dialback_min_epochs=500,
            dialback_ratios=_ratios(0.98, 1.0, 1.0),
        )


@dataclass(frozen=True)
class CurriculumSignals:
    """What one epoch reports.

    Attributes:
        epoch: e, ints >= 0 in strictly increasing order.
        rewards: per reward key, the episode reward sum divided by the max episode length, averaged
            over the episodes that ended (base_env.py L884–899); one value, or a sequence with one
            value per reset batch. Only keys the curriculum was built with.
        episode_length: the progressed length (control steps) of those episodes, one value or one
            per reset batch (same count as each reward sequence). Empty: no episode ended.
    """

    epoch: int
    rewards: Mapping[str, float | Sequence[float]]
    episode_length: float | Sequence[float]


@dataclass(frozen=True)
class CurriculumGains:
    """Per-env, per-DoF gains (N, 7) (columns: base x, y, z, rx, ry, rz, articulation): kp (N/m
    or N·m/rad), kv (N·s/m or N·m·s/rad), force_range (N or N·m)."""

    kp: np.ndarray
    kv: np.ndarray
    force_range: np.ndarray


def _seq(x: float | Sequence[float]) -> list[float]:
    return [float(v) for v in (x if isinstance(x, Sequence | np.ndarray) else [x])]


class ObjectCurriculum:
    """DexMachina's ``Curriculum`` over ``num_envs`` envs (module docstring); :meth:`update` once per epoch.

    Attributes:
        gains: the current (upper) gains {"kp", "kv", "fr"}. lower: the lower bounds ("uniform").
        last_conditions: what the last :meth:`update` checked (for logging, ``curriculum_cond_*``).
        num_decays, num_dialbacks: changes so far. history: one dict per change.
    """

    def __init__(
        self,
        config: CurriculumConfig,
        num_envs: int,
        max_episode_length: int,
        reward_keys: Sequence[str] = REWARD_KEYS,
    ) -> None:
        keys = tuple(reward_keys)
        if not keys or any(k not in REWARD_KEYS for k in keys) or len(set(keys)) != len(keys):
            raise ValueError(f"reward_keys must be distinct keys among {REWARD_KEYS}, got {keys}")
        self.config = config
        self.num_envs = int(num_envs)
        self.max_episode_length = int(max_episode_length)
        self.reward_keys = keys
        init = _ratios(config.kp_init, config.kv_init, config.force_range_init)
        self.gains = dict(init)
        self.lower = dict(init)
        shape = (self.num_envs, NUM_DOFS)
        self._arrays = {t: np.full(shape, init[t]) for t in GAIN_TERMS}
        self._rng = np.random.default_rng(config.seed)
        self._rew: dict[str, deque[float]] = {k: deque(maxlen=config.deque_len) for k in keys}
        self._grads = {k: 1.0 for k in keys}
        self._lens: deque[float] = deque(maxlen=config.deque_len)
        self._appends = 0
        self._achieved = 0
        self.since_change = 0
        self.since_zero = 0
        self._before_last: dict[str, dict[str, float]] | None = None  # the source's gain_history[-1]
        self.last_epoch: int | None = None
        self.num_decays = 0
        self.num_dialbacks = 0
        self.history: list[dict[str, Any]] = []
        self.last_conditions: dict[str, bool] = {}

    # ------------------------------------------------------------------ signals
    def record(self, rewards: Mapping[str, float], progressed_length: float) -> None:
        """One progress record (the source's ``reset_idx`` → ``update_progress``, L292–300)."""
        unknown = [k for k in rewards if k not in self._rew]
        if unknown:
            raise KeyError(f"reward keys {unknown} not in this curriculum's {self.reward_keys}")
        vals = {k: float(v) for k, v in rewards.items()}
        if not all(math.isfinite(v) for v in [*vals.values(), float(progressed_length)]):
            raise ValueError("ObjectCurriculum.record: non-finite reward or length")
        c = self.config
        self._achieved = int(self._achieved * c.length_ema + float(progressed_length) * (1.0 - c.length_ema))
        self._appends += 1
        if self._appends % c.deque_freq == 0:
            for k, v in vals.items():
                self._rew[k].append(v)
            self._appends = 0
        self._lens.append(float(self._achieved))

    def _window_mean(self, d: deque[float]) -> float | None:
        return float(np.mean(d)) if len(d) == self.config.deque_len else None

    def conditions(self, epoch: int) -> dict[str, bool]:
        """What decides a change at ``epoch`` (source ``determine_decay`` / ``determine_dialback``)."""
        c = self.config
        out = {"wait": epoch >= c.wait_epochs}
        for k in self.reward_keys:
            mean = self._window_mean(self._rew[k])
            out[f"reward_{k}"] = mean is not None and mean >= c.rew_thresholds.get(k, 0.01)
            out[f"grad_{k}"] = c.skip_grad or abs(self._grads[k]) <= c.grad_threshold
        out["cooldown"] = self.since_change >= c.cooldown
        length = self._window_mean(self._lens)
        out["episode_length"] = length is not None and length >= self.max_episode_length - c.length_margin
        if c.schedule == "fixed":
            out["stable"] = out["wait"]
        else:
            out["stable"] = all(out.values())
        out["short_episodes"] = length is not None and length < c.dialback_ep_len
        out["dialback"] = (
            out["short_episodes"] and self.since_change > c.dialback_min_epochs and self._before_last is not None
        )
        out["zero_gains"] = all(self.gains[t] <= 0.0 for t in c.decay_terms)
        out["hard_stop"] = epoch > c.zero_epoch
        return out

    def update(self, signals: CurriculumSignals) -> CurriculumGains:
        """Record the epoch's progress, then run the source's ``set_curriculum`` (L379–440);
        returns the per-env gains to use from now on (``last_conditions`` holds what was checked)."""
        e = int(signals.epoch)
        if e < 0 or (self.last_epoch is not None and e <= self.last_epoch):
            raise ValueError(f"ObjectCurriculum.update: epoch {e} must be >= 0 and after {self.last_epoch}")
        lengths = _seq(signals.episode_length)
        per_key = {k: _seq(v) for k, v in signals.rewards.items()}
        unknown = [k for k in per_key if k not in self._rew]
        if unknown:
            raise KeyError(f"reward keys {unknown} not in this curriculum's {self.reward_keys}")
        if any(len(v) != len(lengths) for v in per_key.values()):
            raise ValueError("CurriculumSignals: each reward key needs one value per episode_length value")
        for i, length in enumerate(lengths):
            self.record({k: v[i] for k, v in per_key.items()}, length)
        self.last_epoch = e
        c = self.config
        for k, d in self._rew.items():  # update_reward_grads (L353–358)
            if len(d) == c.deque_len:
                self._grads[k] = float(np.gradient(np.asarray(d)).mean())
        self.since_change += 1
        cond = self.conditions(e)
        self.last_conditions = cond
        terms = c.decay_terms
        if cond["zero_gains"]:
            self.since_zero += 1
        if cond["hard_stop"]:
            if not cond["zero_gains"]:
                for t in terms:
                    self.gains[t] = self.lower[t] = 0.0
                self._resample()
                self._event(e, "hard_stop")
            return self.current()
        if cond["zero_gains"] or not cond["stable"]:
            return self.current()
        changed = False
        if cond["dialback"] and self._before_last is not None:
            up, low = self._before_last["gains"], self._before_last["lower"]
            for t in terms:
                r = c.dialback_ratios.get(t, 1.0)
                up[t] *= r
                low[t] *= r
            self.gains, self.lower = dict(up), dict(low)
            self.num_dialbacks += 1
            changed = True
            self._event(e, "dialback")
        else:
            self._before_last = {"gains": dict(self.gains), "lower": dict(self.lower)}
            changed = self._decay(e)
            if changed:
                self.num_decays += 1
                self._event(e, "decay")
        if changed:
            self._resample()
            for k in self._rew:
                self._rew[k].clear()
                self._grads[k] = 1.0
            self._lens.clear()
            self._appends = 0
            self.since_change = 0
        elif c.resample_every_epoch > 0 and e % c.resample_every_epoch == 0:
            self._resample()
        return self.current()

    # ------------------------------------------------------------------ schedules
    def _uniform_sampling(self) -> bool:
        c = self.config
        return c.schedule == "uniform" or c.fixed_mode == "uniform"  # as the source tests it (L304, L317)

    def _lower_bounds(self) -> None:
        c = self.config
        for t in c.decay_terms:
            r = c.lower_ratios.get(t, 0.8)
            self.lower[t] = self.lower[t] * r if c.uniform_mode == "fast" else self.gains[t] * r

    def _decay(self, epoch: int) -> bool:
        """One decay step of the schedule; False when the schedule skips this epoch."""
        c = self.config
        terms = c.decay_terms
        if c.schedule == "fixed":  # set_fixed_decay, L136-156
            if epoch % c.interval != 0 or epoch == 0:
                return False
            for t in terms:
                self.gains[t] *= c.upper_ratios.get(t, 0.9)
            if c.fixed_mode == "uniform":
                self._lower_bounds()
        elif c.schedule == "exp":  # set_auto_exp_decay, L251-260
            new = {t: v * c.upper_ratios[t] for t, v in self.gains.items()}
            if new["kp"] < c.zero_kp or new["fr"] < c.zero_fr:
                new = {t: 0.0 for t in new}
            for t in terms:
                self.gains[t] = new[t]
        else:  # set_auto_uniform_decay, L262-290
            for t in terms:
                self.gains[t] *= c.upper_ratios[t]
            self._lower_bounds()
            if ("kp" in terms and self.gains["kp"] < c.zero_kp) or ("fr" in terms and self.gains["fr"] < c.zero_fr):
                for t in terms:
                    self.gains[t] = self.lower[t] = 0.0
            if "kp" in terms and self.lower["kp"] < c.zero_lower_kp:
                for t in terms:
                    self.lower[t] = 0.0
        return True

    def _resample(self) -> None:
        """The per-env gain arrays from the current gains (source ``reset_object_gains``, L315–337)."""
        terms = self.config.decay_terms
        shape = (self.num_envs, NUM_DOFS)
        if self._uniform_sampling() and not any(self.gains[t] == 0 for t in terms):
            for t in terms:
                lo, hi = self.lower[t], self.gains[t]
                self._arrays[t] = self._rng.random(shape) * (hi - lo) + lo
        else:
            zero = self._uniform_sampling()  # the source zeroes every decayed gain once one is zero
            for t in terms:
                self._arrays[t] = np.full(shape, 0.0 if zero else self.gains[t])

    def _event(self, epoch: int, kind: str) -> None:
        self.history.append({"epoch": epoch, "kind": kind, **{t: self.gains[t] for t in GAIN_TERMS}})

    # ------------------------------------------------------------------ outputs
    def current(self) -> CurriculumGains:
        """The per-env gains now in force (copies)."""
        a = self._arrays
        return CurriculumGains(a["kp"].copy(), a["kv"].copy(), a["fr"].copy())

    def log(self) -> dict[str, float]:
        """Scalars worth logging each epoch: the gains (upper and lower), epochs since the last change,
        the window means (NaN until full) and the last conditions as 0/1 (``cond_*``)."""
        out: dict[str, float] = {t: float(self.gains[t]) for t in GAIN_TERMS}
        out.update({f"{t}_lower": float(self.lower[t]) for t in GAIN_TERMS})
        out["since_change"] = float(self.since_change)
        for k, d in self._rew.items():
            m = self._window_mean(d)
            out[f"mean_{k}"] = math.nan if m is None else m
        m = self._window_mean(self._lens)
        out["mean_length"] = math.nan if m is None else m
        out.update({f"cond_{k}": float(v) for k, v in self.last_conditions.items()})
        return out

    # ------------------------------------------------------------------ checkpoints
    def state_dict(self) -> dict[str, Any]:
        """Full state as plain Python types (config included, for checking)."""
        return {
            "config": asdict(self.config),
            "num_envs": self.num_envs,
            "max_episode_length": self.max_episode_length,
            "reward_keys": list(self.reward_keys),
            "gains": dict(self.gains),
            "lower": dict(self.lower),
            "arrays": {t: a.tolist() for t, a in self._arrays.items()},
            "rng": self._rng.bit_generator.state,
            "rewards": {k: list(d) for k, d in self._rew.items()},
            "grads": dict(self._grads),
            "lengths": list(self._lens),
            "appends": self._appends,
            "achieved": self._achieved,
            "since_change": self.since_change,
            "since_zero": self.since_zero,
            "before_last": None if self._before_last is None else {k: dict(v) for k, v in self._before_last.items()},
            "last_epoch": self.last_epoch,
            "num_decays": self.num_decays,
            "num_dialbacks": self.num_dialbacks,
            "history": [dict(h) for h in self.history],
            "last_conditions": dict(self.last_conditions),
        }

    def load_state_dict(self, state: dict[str, Any], strict: bool = True) -> None:
        """Restore :meth:`state_dict`; with ``strict`` the config, batch, episode length and keys must match."""
        mine = {
            "config": asdict(self.config),
            "num_envs": self.num_envs,
            "max_episode_length": self.max_episode_length,
            "reward_keys": list(self.reward_keys),
        }
        if strict:
            diff = sorted(k for k, v in mine.items() if state.get(k) != v)
            if diff:
                raise ValueError(f"ObjectCurriculum.load_state_dict: saved state differs in {diff}")
        n = self.config.deque_len
        self.gains = {t: float(state["gains"][t]) for t in GAIN_TERMS}
        self.lower = {t: float(state["lower"][t]) for t in GAIN_TERMS}
        self._arrays = {
            t: np.array(state["arrays"][t], dtype=np.float64).reshape(self.num_envs, NUM_DOFS) for t in GAIN_TERMS
        }
        self._rng = np.random.default_rng()
        self._rng.bit_generator.state = state["rng"]
        self._rew = {k: deque((float(x) for x in state["rewards"][k]), maxlen=n) for k in self.reward_keys}
        self._grads = {k: float(state["grads"][k]) for k in self.reward_keys}
        self._lens = deque((float(x) for x in state["lengths"]), maxlen=n)
        self._appends = int(state["appends"])
        self._achieved = int(state["achieved"])
        self.since_change = int(state["since_change"])
        self.since_zero = int(state["since_zero"])
        bl = state["before_last"]
        self._before_last = None if bl is None else {k: {t: float(x) for t, x in v.items()} for k, v in bl.items()}
        self.last_epoch = None if state["last_epoch"] is None else int(state["last_epoch"])
        self.num_decays = int(state["num_decays"])
        self.num_dialbacks = int(state["num_dialbacks"])
        self.history = [dict(h) for h in state["history"]]
        self.last_conditions = {k: bool(v) for k, v in state["last_conditions"].items()}
