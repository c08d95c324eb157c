"""Sub-commands of ``srl-plan``: one module each, with ``add_arguments`` and ``run``."""
