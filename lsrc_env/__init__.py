"""lsrc_env: scout-rover cooperation for planetary exploration.

A legged scout measures regolith strength with every footstep; Gaussian-process kriging
turns the measurements into strength, uncertainty and fitness maps; locomotion models turn
the maps into traversal-risk maps for RHex-class and wheeled rovers; planners take rovers
to science targets; rovers move as the *true* field lets them.

Pipeline (one subpackage per stage): ``terrain`` -> ``sensing`` -> ``mapping`` -> ``risk``
-> ``science`` -> ``planning`` -> environment (``scout_rover_v0``).
"""

__version__ = "0.1.0"
