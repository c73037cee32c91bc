"""The project's error types: the mistakes a user can fix, and everything else.

Every error that bad input causes (a scenario file or value, a demonstrations
or model file, a command-line option, an output path, a trajectory over the
robot's limits) is a :class:`UserError`, raised where that input enters, with
a one-line message naming the file or field and what to do. The ``tpdrake``
command line turns exactly these into exit status 2 and that one line; any
other exception is a bug in tpdrake and ends with exit status 1 and its
traceback (``tpdrake.cli.main``).

The subclasses live with the code that raises them and keep ``ValueError`` as
a second base, so ``except ValueError`` in older callers still catches them:

- :class:`tpdrake.config.ScenarioError`: a scenario name, file or value,
  including its robot and object models (checked on the Drake side by
  :func:`tpdrake.drake.checks.check_scenario_models`);
- :class:`tpdrake.numerics.demonstrations.DemonstrationError`: a demonstrations file,
  or demonstrations that cannot be planned (``PlanningError``);
- :class:`tpdrake.numerics.model_file.ModelFileError`: a model file;
- :class:`tpdrake.campaign.run.CampaignError`: a campaign that cannot run as asked;
- :class:`tpdrake.numerics.exploration.ExplorationError`: settings under which a
  strategy cannot propose a query (an extended test region that cannot be
  sampled becomes a ``CampaignError``);
- :class:`tpdrake.numerics.gmm.FitError`: a mixture that cannot be fitted to the data
  given (degenerate, or more components than datapoints), with the settings
  to change;
- :class:`tpdrake.numerics.regions.RegionError`: a task-parameter region that
  cannot be built from the data or settings given;
- :class:`UsageError`: a command-line option or an output path;
- :class:`tpdrake.drake.export.LimitError`: a trajectory for the real arm over the
  robot's limits.

This module imports nothing, so every module (numerics included) can use it.
"""


class UserError(Exception):
    """Input that tpdrake cannot use; the message names the file or field and what to do."""


class UsageError(UserError, ValueError):
    """Bad command-line input: an option's value or an output path."""
