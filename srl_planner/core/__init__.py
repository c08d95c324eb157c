"""The vocabulary every layer shares, free of numerical libraries at import time.

* :mod:`.errors`: the :class:`~.errors.SrlError` tree.
* :mod:`.params`: the design parameters (``robots/srl_2dof.toml``).
* :mod:`.resources`: where the packaged data lives.
* :mod:`.phases`: phase kinds, ordering rules and bounds.
* :mod:`.controllers`: the force controllers a task may select.
* :mod:`.limits`: limit families, violations, verdicts and the limit table of a plan.
* :mod:`.interrupt`: a Ctrl-C that a library swallows, raised again at the next checkpoint.
"""
