"""varauto: variable autonomy by reinforcement learning with user commands.

Layers, each a subpackage, imports pointing down the list only (docs/model.md §1):
``maps`` -> ``rendering`` -> ``control`` -> ``supervisor`` -> ``smdp`` -> ``learning``
-> ``commands`` -> ``experiments`` -> ``benchmarks`` -> ``interfaces``; the one exception,
``benchmarks.web`` importing ``interfaces.web``, is checked by ``tests/test_layers.py``.
"""

from __future__ import annotations

__version__ = "0.1.0"


def _register_envs() -> None:
    """Register ``varauto/Navigation-v0`` with Gymnasium (the entry point is imported lazily)."""
    import gymnasium
    from gymnasium.envs.registration import WrapperSpec

    if "varauto/Navigation-v0" not in gymnasium.registry:
        gymnasium.register(
            id="varauto/Navigation-v0",
            entry_point="varauto.smdp.env:NavigationEnv",
            max_episode_steps=100,  # varauto.smdp.env.MAX_DECISIONS: decisions per episode
            additional_wrappers=(
                WrapperSpec("ActionMasks", "varauto.smdp.env:ActionMasks", {}),
            ),
        )


_register_envs()
