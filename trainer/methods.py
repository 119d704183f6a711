"""Reward methods and label sources by name: the one place a ``--method`` is turned into code,
with the paper's per-method defaults (§4, appendix A)."""

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

from oni_core.clocks import CLOCKS, DEFAULT_CLOCK
from oni_core.tasks import TASKS
from trainer.annotator.options import ANNOTATOR_OPTIONS, annotator_config, sink_path
from trainer.labels import Feedback, LabelSource, ScriptedLabelSource
from trainer.options import Option
from trainer.rewards.base import IntrinsicReward
from trainer.rewards.none import NoIntrinsicReward
from trainer.rewards.normalisation import NORMALISATIONS as RANKING_NORMALISATIONS
from trainer.rewards.retrieval import RetrievalReward
from trainer.rewards.sampling import DEFAULT_SAMPLING as DEFAULT_CLASSIFICATION_SAMPLING
from trainer.rewards.sampling import SAMPLINGS as CLASSIFICATION_SAMPLINGS
from trainer.rewards.thread_priority import PRIORITIES

if TYPE_CHECKING:
    import torch


def reward_model_device(cfg: Any) -> "torch.device":
    """The policy's device, as Sample Factory resolves ``--device`` for its learner: a reward
    model trains and scores beside the policy (on the GPU under ``--device gpu``)."""
    from sample_factory.algo.utils.shared_buffers import policy_device

    return policy_device(cfg, 0)


def rm_floor(cfg: Any, device: "torch.device") -> float:
    """--rm-floor, or its default: 1 step per APPO update on a GPU (the paper's continuous
    cadence; a step costs the CPU little there), 0.5 on the CPU (trainer/rewards/pace.py)."""
    return _on_device(cfg.oni_rm_floor, device, cpu=0.5, gpu=1.0)


def rm_cpu_share(cfg: Any, device: "torch.device") -> float:
    """--rm-cpu-share, or its default: 1 on a GPU (the feedback thread only launches kernels
    there), 0.5 on the CPU. On the CPU the thread trains on idle cycles, whose compute is free
    but whose memory traffic slows the rollout workers: by turns, training on all of them cost a
    classification run 4% of its FPS, resting as long as it trains 1-2% in the same repeats, at
    0.52 reward-model steps per APPO update, about the paper's rate before its 25k switch
    (docs/benchmarks.md)."""
    return _on_device(cfg.oni_rm_cpu_share, device, cpu=0.5, gpu=1.0)


def _on_device(value: float | None, device: "torch.device", cpu: float, gpu: float) -> float:
    """An option's value, or its default where the reward model trains."""
    if value is not None:
        return float(value)
    return gpu if device.type == "cuda" else cpu


def _reward_model_kwargs(cfg: Any) -> dict[str, Any]:
    """What both online reward models take from the run's config: the 25k rule and who pays."""
    device = reward_model_device(cfg)
    return {
        "continuous_after": cfg.oni_continuous_after,
        "cpu_share": rm_cpu_share(cfg, device),
        "priority": cfg.oni_rm_priority,
        "floor": rm_floor(cfg, device),
        "device": device,
    }


def _classification(cfg: Any) -> IntrinsicReward:
    from trainer.rewards.classification import ClassificationReward

    return ClassificationReward(
        eta=cfg.oni_eta,
        threshold=cfg.oni_threshold,
        sampling=cfg.oni_class_sampling,
        **_reward_model_kwargs(cfg),
    )


def _ranking(cfg: Any) -> IntrinsicReward:
    from trainer.rewards.ranking import RankingReward

    return RankingReward(
        nu_quantile=cfg.oni_nu_quantile,
        norm=cfg.oni_ranking_norm,
        **_reward_model_kwargs(cfg),
    )


def _motif(cfg: Any) -> IntrinsicReward:
    from trainer.rewards.motif import MotifReward

    return MotifReward(cfg.oni_motif_model, nu_quantile=cfg.oni_nu_quantile)


def _ellm_bow(cfg: Any) -> IntrinsicReward:
    from trainer.rewards.ellm_bow import EllmBowReward

    return EllmBowReward(goal=cfg.oni_llm_goal)


@dataclass(frozen=True)
class MethodSpec:
    """A reward method, declared once: the trainer's ``--method``, the backend's ``MethodName``,
    the prompt kind a run pins, /api/defaults and the launch form's fields all read it."""

    name: str
    factory: Callable[[Any], IntrinsicReward]  # imports its torch models only when chosen
    # What it needs from the LLM during RL: single-caption labels, preference pairs, or nothing.
    feedback: Feedback | None
    # β for (Score, the sparse tasks and the reward-free agent), paper appendix A.
    beta: tuple[float, float]
    prompt: Literal["label", "pair"] = "label"  # the kind of prompt version its runs pin
    # The options (REWARD_OPTIONS, by name) it reads; a method that asks the LLM also reads the
    # launchable annotator options (ANNOTATOR_OPTIONS), so those are not repeated here.
    knobs: tuple[str, ...] = ()
    llm_modes: tuple[str, ...] = ("generate", "score")  # the annotation modes its labels allow
    launchable: bool = True  # offered by POST /api/runs and the launch form

    @property
    def reads(self) -> tuple[str, ...]:
        """The options a run of it reads: the launchable env ones, its knobs, and the launchable
        LLM ones if it asks the LLM (the launch form shows these)."""
        env = tuple(o.name for o in TASK_OPTIONS if o.launchable)
        llm = tuple(o.name for o in ANNOTATOR_OPTIONS if o.launchable) if self.feedback else ()
        return (*env, *self.knobs, *llm)


# The reward model's schedule (trainer/rewards/pace.py), read by both online reward models.
_REWARD_MODEL = ("continuous_after", "rm_cpu_share", "rm_priority", "rm_floor")
METHOD_SPECS = {
    spec.name: spec
    for spec in (
        MethodSpec("none", lambda cfg: NoIntrinsicReward(), None, (0.0, 0.0)),
        MethodSpec("retrieval", lambda cfg: RetrievalReward(), "labels", (0.1, 0.5),
                   knobs=("label_subsample",)),
        MethodSpec("classification", _classification, "labels", (0.1, 0.4),
                   knobs=("eta", "threshold", "class_sampling", "label_subsample",
                          *_REWARD_MODEL)),
        # Ranking learns from preferences between two captions, which only generate answers.
        MethodSpec("ranking", _ranking, "pairs", (0.05, 0.05), prompt="pair",
                   knobs=("nu_quantile", "ranking_norm", *_REWARD_MODEL),
                   llm_modes=("generate",)),
        # Motif's pairs were labelled before RL (`oni motif train`); its β is not given in the
        # paper: ranking's, whose reward equation and scale it shares.
        MethodSpec("motif", _motif, None, (0.05, 0.05), prompt="pair", knobs=("nu_quantile",)),
        MethodSpec("ellm_bow", _ellm_bow, None, (0.1, 0.1)),  # its β is ours
    )
}  # fmt: skip
# Views of the registry by fact, for the code that needs one.
LAUNCHABLE_METHODS = tuple(name for name, spec in METHOD_SPECS.items() if spec.launchable)
METHODS: dict[str, Callable[[Any], IntrinsicReward]] = {
    name: spec.factory for name, spec in METHOD_SPECS.items()
}
FEEDBACK: dict[str, Feedback | None] = {name: spec.feedback for name, spec in METHOD_SPECS.items()}
PAPER_BETA = {name: spec.beta for name, spec in METHOD_SPECS.items()}


def prompt_kind(method: str) -> Literal["label", "pair"]:
    """The prompt version a method's runs pin: ranking (and Motif, whose pairs were labelled
    before RL) learn from preferences between two captions, the rest from one."""
    return METHOD_SPECS[method].prompt


def is_reward_free(task: str, ext_coeff: float | None) -> bool:
    """The paper's reward-free agent: the Score task with extrinsic coefficient 0."""
    return task == "score" and ext_coeff == 0


def paper_beta(method: str, task: str, ext_coeff: float | None = None) -> float:
    """The paper's β: Score's on Score, the sparse tasks' on those and on reward-free runs.

    ``ext_coeff`` is the run's extrinsic coefficient (None: the task's own); 0 on Score is the
    reward-free setting, whose β the paper gives with the sparse tasks' (0.4 classification, 0.5
    retrieval; ranking's is 0.05 everywhere).
    """
    score, sparse = PAPER_BETA[method]
    return score if task == "score" and not is_reward_free(task, ext_coeff) else sparse


def applied_beta(beta: float | None, method: str, task: str, ext_coeff: float | None) -> float:
    """The β a run trains with: ``beta`` when given, else the paper's for its setting."""
    return paper_beta(method, task, ext_coeff) if beta is None else beta


def _llm_source(cfg: Any, feedback: Feedback) -> LabelSource:
    # Imported here: the annotator process machinery is only needed by runs that use it.
    from trainer.annotator.process import AnnotatorLabelSource

    annotate: Literal["labels", "pairs"] = "pairs" if feedback == "pairs" else "labels"
    config = dataclasses.replace(annotator_config(cfg), annotate=annotate)
    return AnnotatorLabelSource(config, sink_path(cfg))


LABEL_SOURCES: dict[str, Callable[[Any, Feedback], LabelSource]] = {
    "llm": _llm_source,
    "scripted": lambda cfg, feedback: ScriptedLabelSource(
        feedback, pairs_per_offer=cfg.oni_llm_pairs_per_batch
    ),
}

TASK_OPTIONS = (
    Option("task", str, "score", "NetHack task", tuple(sorted(TASKS))),
    Option("max_episode_steps", int, None, "end episodes after this many steps (task default)"),
    Option("nethack_clock", str, DEFAULT_CLOCK, "the day NetHack's clock shows (moon phase, "
           "Friday the 13th): a fixed day of each kind, or host (the real date, as the authors "
           "ran; a seed then plays differently on different days)", CLOCKS, launchable=True,
           title="NetHack's clock"),
)  # fmt: skip

REWARD_OPTIONS = (
    Option("method", str, "none", "intrinsic reward method", tuple(sorted(METHODS))),
    Option("beta", float, None, "intrinsic reward coefficient (the paper's for method and task)"),
    Option("ext_coeff", float, None, "extrinsic coefficient (task default; 0 on score: the "
           "reward-free agent, whose beta is the sparse tasks')"),
    Option("count_exponent", float, 3.0, "z of the episodic normalisation r / N(c)^z", cli=False),
    Option("label_source", str, "llm", "llm: the annotator and an LLM server; scripted: a fixed "
           "rule, for tests", ("none", *LABEL_SOURCES)),
    # Per-run knobs (launchable): the paper's ablations and the reward model's schedule, which a
    # sweep varies run by run. Not launchable: count_exponent (a constant of the method) and
    # motif_model (a RunCreate field of its own, checked to exist on the host).
    Option("eta", float, 0.5, "classification threshold", launchable=True,
           title="η (classification threshold)", gt=0, lt=1),
    Option("threshold", bool, True, "classification: reward P(y=1|c) itself instead of "
           "1[P > eta]", launchable=True, title="Threshold at η (off: reward P(y=1|c))"),
    Option("class_sampling", str, DEFAULT_CLASSIFICATION_SAMPLING, "classification: how a "
           "training batch is drawn: mixed (half of it uniformly over the labelled captions, half "
           "by each caption's occurrences in the experience), captions (all of it uniformly, the "
           "authors'), occurrences (all of it by occurrence)",
           tuple(CLASSIFICATION_SAMPLINGS), launchable=True, title="Training batches drawn over"),
    Option("nu_quantile", float, 0.5, "ranking: reward z above this standard-normal quantile "
           "(0.5: nu = 0); motif: above this quantile of z over the model's unique training "
           "captions (Motif's --eps_threshold_quantile; 0.01 ... 0.99, 0: no threshold)",
           launchable=True, title="ν quantile (reward threshold)", gt=0, lt=1),
    Option("ranking_norm", str, "experience", "ranking: whose scores mu and sigma are taken of: "
           "experience (the paying model's, over every caption occurrence scored so far) or "
           "running (every score paid so far, the authors' code)", RANKING_NORMALISATIONS,
           launchable=True, title="Normalisation statistics"),
    Option("motif_model", Path, None, "motif: the reward model written by `oni motif train` "
           "(required for --method motif)", metavar="MODEL.pt"),
    Option("continuous_after", int, 25_000, "labels after which the reward model trains "
           "continuously rather than on arrivals (paper §3.1)", launchable=True,
           title="Continuous training after (labels)", ge=0, le=1_000_000_000),
    Option("rm_cpu_share", float, None, "most of one core the reward-model feedback thread "
           "may use (1: no rest between its sessions; default 0.5 on the CPU, 1 on a GPU)",
           launchable=True,
           title="Reward-model CPU share", gt=0, le=1),
    Option("rm_priority", str, "idle", "scheduling of the reward-model feedback thread, which "
           "runs the paper's schedule: idle (only spare cycles), low (nice 19), normal, paper "
           "(normal until the 25k switch, then nice 19)", PRIORITIES, launchable=True,
           title="Reward-model thread priority"),
    Option("rm_floor", float, None, "fewest reward-model steps per APPO update (never more than "
           "the paper's schedule), taken at normal priority when the feedback thread's cycles do "
           "not deliver them (default 1 on a GPU, 0.5 on the CPU; 0: no floor)", launchable=True,
           title="Reward-model steps per update, at least", ge=0, le=1000),
    Option("label_subsample", float, 1.0, "fraction of LLM labels kept (the paper's 0.1 / 0.01 "
           "ablation, §5): which captions keep theirs depends on the caption and the seed",
           launchable=True, title="Labels kept (fraction)", gt=0, le=1),
)  # fmt: skip

# The options a launch may set per run (POST /api/runs, the launch form), in the form's order.
LAUNCH_OPTIONS = tuple(
    o for o in (*TASK_OPTIONS, *REWARD_OPTIONS, *ANNOTATOR_OPTIONS) if o.launchable
)


def make_method(cfg: Any) -> IntrinsicReward:
    return METHODS[cfg.oni_method](cfg)


def make_label_source(cfg: Any) -> LabelSource | None:
    feedback = FEEDBACK[cfg.oni_method]
    if feedback is None or cfg.oni_label_source == "none":
        return None
    return LABEL_SOURCES[cfg.oni_label_source](cfg, feedback)
