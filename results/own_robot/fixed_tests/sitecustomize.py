"""A measurement aid: test queries from a query GMM of a fixed size, whatever the method's.

``exploration.query_components`` sizes the GMM that both the exploration and a
campaign's test queries are drawn from, so two campaigns that differ in it are
scored on different test distributions. With this folder on ``PYTHONPATH``
and ``TPDRAKE_TEST_QUERY_COMPONENTS=N`` set, every process of a campaign (the
spawned workers too: Python imports ``sitecustomize`` at start-up) draws its
test queries from an N-component GMM, and the learner keeps the scenario's
setting, so the two campaigns are scored on the same test queries::

    env PYTHONPATH=results/own_robot/fixed_tests TPDRAKE_TEST_QUERY_COMPONENTS=1 \\
        tpdrake evaluate ...
"""

import os

_COMPONENTS = os.environ.get("TPDRAKE_TEST_QUERY_COMPONENTS")

if _COMPONENTS:
    import dataclasses

    import tpdrake.campaign.run as _run

    _draw = _run.draw_test_queries

    def _draw_fixed(scenario, demo_task_params, count, rng, reachable=None):
        exploration = dataclasses.replace(scenario.exploration, query_components=int(_COMPONENTS))
        return _draw(
            scenario.replace(exploration=exploration), demo_task_params, count, rng, reachable
        )

    _run.draw_test_queries = _draw_fixed
