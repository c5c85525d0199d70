"""robosand: material removal rate (MRR) control for a teleoperated robotic sander.

The physics follows C. Devine, "Material Removal Rate Control for a Teleoperated
Robotic Sander" (M.S. thesis, University of Washington, 2018). SI units inside.

Heavy dependencies (matplotlib, python-control, pinocchio, ...) are imported lazily
by the modules and commands that need them, so ``import robosand`` stays cheap.
"""

__version__ = "0.1.0"
