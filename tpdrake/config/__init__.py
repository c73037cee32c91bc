"""The scenario: its schema, validation, loading and ``--set`` overrides.

A scenario (``diagrams/*.yaml``) describes one experiment: the robot and its
scene, the demonstrations, the method's settings and the evaluation. The
schema embeds the numerics' own settings and validates its choices against
the numerics' registries, so this layer sits above :mod:`tpdrake.numerics`.
"""
