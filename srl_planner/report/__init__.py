"""Reports of a plan: summary, report folder and plots.

The readable summary (:mod:`.summary`), the report folder (:mod:`.writing`) and the plots
(:mod:`.plots`, the one place that sets the matplotlib backend).
"""

from .plots import plot_contact_force, plot_coverage, plot_joint_torques, plot_wearer_load, pyplot
from .summary import summary
from .writing import limit_names, write_report

__all__ = [
    "summary",
    "write_report",
    "limit_names",
    "plot_joint_torques",
    "plot_contact_force",
    "plot_wearer_load",
    "plot_coverage",
    "pyplot",
]
