"""Self-contained HTML animations, with no meshcat server.

meshcat's own static export asks its server for the scene. :class:`StaticRecorder` is a meshcat
window that keeps the scene itself: ``meshcat.Visualizer(window=StaticRecorder())`` accepts the
usual drawing calls, and :meth:`StaticRecorder.html` returns one HTML file with meshcat's viewer
script and every drawing command embedded, which opens in a browser from disk.
"""

from __future__ import annotations

import base64
from pathlib import Path

import meshcat
import umsgpack

_VIEWER_JS = Path(meshcat.__file__).resolve().parent / "viewer" / "dist" / "main.min.js"

_PAGE = """<!DOCTYPE html>
<html>
<head><meta charset="utf-8"><title>{title}</title>
<style>body {{ margin: 0; }} #meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}
</style></head>
<body>
<div id="meshcat-pane"></div>
<script>{viewer_js}</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
var commands = [{commands}];
(async function () {{
  for (const b64 of commands) {{
    const bytes = Uint8Array.from(atob(b64), c => c.charCodeAt(0));
    viewer.handle_command_bytearray(bytes);
  }}
  document.title = "{title} (loaded)";
}})();
</script>
</body>
</html>
"""


class StaticRecorder:
    """A meshcat "window" that records commands (last object/transform per path wins)."""

    def __init__(self):
        self._commands: dict[tuple[str, str], bytes] = {}
        self._properties: list[bytes] = []

    def send(self, command) -> None:
        data = command.lower()
        packed = umsgpack.packb(data)
        kind, path = data["type"], data["path"]
        if kind == "delete":
            self._commands = {k: b for k, b in self._commands.items() if not k[1].startswith(path)}
        elif kind == "set_property":
            self._properties.append(packed)
        else:
            if kind == "set_object":  # a new object replaces the old one's transform too
                self._commands.pop(("set_transform", path), None)
            self._commands.pop((kind, path), None)
            self._commands[(kind, path)] = packed

    def html(self, title: str = "cobot_uk") -> str:
        """The page: viewer script, then objects and transforms, properties, animations."""
        items = self._commands.items()
        ordered = [b for (kind, _), b in items if kind != "set_animation"]
        ordered += self._properties
        ordered += [b for (kind, _), b in items if kind == "set_animation"]
        encoded = ",\n".join(f'"{base64.b64encode(b).decode("ascii")}"' for b in ordered)
        return _PAGE.format(title=title, viewer_js=_VIEWER_JS.read_text(), commands=encoded)

    def close(self) -> None:
        pass


def recorder_visualizer() -> tuple[meshcat.Visualizer, StaticRecorder]:
    window = StaticRecorder()
    return meshcat.Visualizer(window=window), window
