"""The paper's mathematics, free of Drake and of the scenario schema.

Gaussian mixtures and their EM fits, Gaussian mixture regression, the DS-GMR
trajectory model, the task model of step 3 and its selection, the elitist
regression, the exploration strategies, task-parameter regions and the
demonstrations' data type. Everything here takes plain arrays and small
frozen settings; nothing imports :mod:`tpdrake.config`, Drake or plotting.
"""
