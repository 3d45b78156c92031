"""EaDex: bimanual dexterous manipulation of articulated objects from cheap human demonstrations.

Conventions at every public boundary: SI units (m, rad, s, kg, N), quaternions as wxyz,
world z-up, joint order = the hand config's order, leading batch dimension ``num_envs``.
"""

__version__ = "0.1.0"
