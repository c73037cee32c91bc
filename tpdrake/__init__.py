"""tpdrake: movement skills learned from demonstration and self-guided exploration, in Drake.

The method of Bruno, Calinon & Caldwell (2014), "Learning adaptive movements
from demonstration and self-guided exploration".

The package's folders are its layers, each importing only from those below
(docs/architecture.md; tests/test_layering.py checks it):

- base modules: :mod:`tpdrake.errors`, :mod:`tpdrake.files`, :mod:`tpdrake.resources`;
- :mod:`tpdrake.numerics`: the paper's mathematics (GMM, EM, GMR, DS-GMR, the
  task model, exploration strategies), no Drake and no scenario schema;
- :mod:`tpdrake.config`: the scenario schema, validation, loading, ``--set``;
- :mod:`tpdrake.learner`: the three steps over an Executor protocol, no Drake;
- :mod:`tpdrake.drake`: robots, diagrams, the DS-GMR LeafSystem, the executor,
  teachers, reachability, export, recordings;
- :mod:`tpdrake.campaign`: runs, pools and Dask, the results folder,
  comparison, summaries and plots;
- :mod:`tpdrake.cli`: the ``tpdrake`` command, importing each layer lazily.
"""

__version__ = "0.1.0"
