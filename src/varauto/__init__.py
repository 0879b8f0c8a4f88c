"""varauto: variable autonomy by reinforcement learning with user commands.

Layers, each a subpackage, imports pointing down the list only (MODEL.md §1):
``maps`` -> ``control`` -> ``supervisor`` -> ``smdp`` -> ``learning`` -> ``commands``
-> ``experiments`` -> ``interfaces``.
"""

from __future__ import annotations

__version__ = "0.1.0"
