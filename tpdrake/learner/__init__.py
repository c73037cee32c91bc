"""The three steps of the paper over an :class:`Executor` (paper II-B).

1. Demonstrations -> task vectors; elitist regression on them (step-1 predictor).
2. Exploration: a query strategy (:mod:`tpdrake.numerics.exploration`; the paper's
   samples the demonstrated distribution) proposes task parameters, the
   learner regresses a trajectory, *executes* it, measures what it
   achieved, adds ``[x[t], x*[p]]`` to the dataset and tells the strategy
   (step-2 predictor = elitist regression on the grown dataset).
3. A GMM over all task vectors with GMR (step-3 predictor); its K* fixed
   or chosen from the data (``task_model.n_components: auto``).

For learning curves, :func:`learn` remembers the dataset size at given trial
counts (:class:`Checkpoint`); :meth:`LearningResult.predictors_at` rebuilds
the step-2 and step-3 predictors of a checkpoint from the first rows of the
dataset (the final checkpoint returns ``step2`` and ``step3`` themselves).

The learner knows nothing of Drake: trials go through the ``Executor``
protocol, whose ``execute`` returns a :class:`TrialOutcome` (the measurement,
laid out by the scenario's :class:`~tpdrake.numerics.layout.TaskLayout`, and
the executor's diagnostics, handed on in :attr:`Trial.diagnostics`).
:class:`IdealExecutor` runs the spring-damper exactly in numpy for tasks whose
positions are the measured tip (the reaching task).

The learner is also where a :class:`~tpdrake.config.Scenario` meets the
numerics, which never read one. Its modules:

- :mod:`~tpdrake.learner.protocols`: TrialOutcome, Executor, Predictor, Trial;
- :mod:`~tpdrake.learner.adapters`: the scenario's sections turned into the
  numerics' arguments (spring-damper, timing, exploration context, query
  mixture, encoding, task-model settings);
- :mod:`~tpdrake.learner.predictors`: the elitist predictor and the step-3 fit;
- :mod:`~tpdrake.learner.steps`: :func:`learn`, its result and checkpoints;
- :mod:`~tpdrake.learner.ideal`: :class:`IdealExecutor`.

The package exports their public names, so ``from tpdrake.learner import
learn`` is the way in.
"""

from tpdrake.learner.adapters import (
    encode,
    exploration_context,
    fit_query_mixture,
    fit_task_model_for,
    reaching_demonstrations,
    scenario_strategy,
    scenario_timed_like,
    scenario_with_timing,
    spring_damper_for,
    start_position,
)
from tpdrake.learner.ideal import (
    IdealExecutor,
)
from tpdrake.learner.predictors import (
    ElitistPredictor,
    fit_step3,
    make_elitist,
)
from tpdrake.learner.protocols import (
    Executor,
    Predictor,
    Trial,
    TrialOutcome,
)
from tpdrake.learner.steps import (
    Checkpoint,
    LearningResult,
    checkpoint_counts,
    evaluate_predictor,
    learn,
    replay_demonstrations,
)

__all__ = [
    "Checkpoint",
    "ElitistPredictor",
    "Executor",
    "IdealExecutor",
    "LearningResult",
    "Predictor",
    "Trial",
    "TrialOutcome",
    "checkpoint_counts",
    "encode",
    "evaluate_predictor",
    "exploration_context",
    "fit_query_mixture",
    "fit_step3",
    "fit_task_model_for",
    "learn",
    "make_elitist",
    "reaching_demonstrations",
    "replay_demonstrations",
    "scenario_strategy",
    "scenario_timed_like",
    "scenario_with_timing",
    "spring_damper_for",
    "start_position",
]
