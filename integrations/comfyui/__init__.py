"""treemesh's ComfyUI custom nodes (nodes.py): put this folder into ComfyUI/custom_nodes/
(a copy or a link, named e.g. treemesh) in a ComfyUI whose Python can `import treemesh` and
whose PATH has the `treemesh` command (README.md beside this file)."""
from .nodes import NODE_CLASS_MAPPINGS, NODE_DISPLAY_NAME_MAPPINGS

__all__ = ["NODE_CLASS_MAPPINGS", "NODE_DISPLAY_NAME_MAPPINGS"]
