"""rendering: JSON-able scenes and their matplotlib renderer.

:func:`~varauto.rendering.scene.map_scene` builds the scene (no plotting import);
:func:`varauto.rendering.png.render_png` draws it (imports matplotlib when you import it).
"""

from __future__ import annotations

from varauto.rendering.scene import SCENE_VERSION, decode_mask, encode_mask, map_scene

__all__ = ["SCENE_VERSION", "decode_mask", "encode_mask", "map_scene"]
