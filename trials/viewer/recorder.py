"""Scenes without a server: :class:`SceneRecorder` keeps the commands in a scene tree, and
:func:`static_html` writes them as one self-contained HTML page (MeshCat's JavaScript bundle
and every command inlined; it opens offline)."""

from __future__ import annotations

import base64
import re
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from trials.viewer.commands import Command, _import_meshcat, _split


def _tree_module() -> Any:
    """:mod:`meshcat.servers.tree` (the server's own scene tree)."""
    _import_meshcat()
    import meshcat.servers.tree as tree

    return tree


class SceneRecorder:
    """Collects commands in a scene tree with the MeshCat server's semantics (a ``set_object``
    replaces the object and clears its properties; a ``delete`` removes the subtree) and writes
    the scene as one self-contained HTML file (:meth:`static_html`)."""

    def __init__(self) -> None:
        self.tree = _tree_module().SceneTree()
        self.animation: bytes | None = None
        self.sent = 0

    def send(self, command: Command, timeout_s: float | None = None) -> None:
        trees = _tree_module()
        self.sent += 1
        path = list(_split(command.path))
        if command.kind == "set_animation":
            self.animation = command.body
            return
        node = trees.find_node(self.tree, path)
        if command.kind == "set_object":
            node.object, node.properties = command.body, []
        elif command.kind == "set_transform":
            node.transform = command.body
        elif command.kind == "set_property":
            node.properties.append(command.body)
        elif command.kind == "delete":
            if path:
                parent = trees.find_node(self.tree, path[:-1])
                parent.pop(path[-1], None)
            else:
                self.tree = trees.SceneTree()
        else:
            raise ValueError(f"unknown MeshCat command {command.kind!r}")

    def send_batch(self, commands: Sequence[Command], timeout_s: float | None = None) -> None:
        for command in commands:
            self.send(command, timeout_s)

    def bodies(self) -> list[bytes]:
        """Every command body in replay order: per node object, properties, transform; the
        animation last (it binds to objects that must exist)."""
        out: list[bytes] = []
        for node in _tree_module().walk(self.tree):
            if node.object is not None:
                out.append(node.object)
            out.extend(node.properties)
            if node.transform is not None:
                out.append(node.transform)
        if self.animation is not None:
            out.append(self.animation)
        return out

    def static_html(self, title: str = "loomlab") -> str:
        """One HTML file holding MeshCat's JavaScript bundle and every command (base64), which
        opens offline: it loads nothing from the network."""
        return static_html(self.bodies(), title=title)

    def close(self) -> None:
        pass


def _viewer_js() -> str:
    """MeshCat's JavaScript bundle (the file its server serves, ``viewer/dist/main.min.js``)."""
    meshcat = _import_meshcat()

    return Path(meshcat.__file__).with_name("viewer").joinpath("dist", "main.min.js").read_text(
        encoding="utf-8")


def static_html(bodies: Iterable[bytes], title: str = "loomlab") -> str:
    """A self-contained HTML page that replays MeshCat command ``bodies`` (msgpack) in order.

    The MeshCat bundle is inlined and the commands are decoded synchronously from base64, so the
    page needs no server and no network.
    """
    commands = ",\n".join(f'"{base64.b64encode(b).decode("ascii")}"' for b in bodies)
    safe_title = re.sub(r"[<>&\"]", "", title)
    js = _viewer_js().replace("</script", "<\\/script")
    return f"""<!DOCTYPE html>
<html>
<head><meta charset="utf-8"><title>{safe_title}</title>
<style>body {{ margin: 0; }} #meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}
</style></head>
<body>
<div id="meshcat-pane"></div>
<script>
{js}
</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
var loomlabCommands = [
{commands}
];
for (var i = 0; i < loomlabCommands.length; i++) {{
  var s = atob(loomlabCommands[i]);
  var bytes = new Uint8Array(s.length);
  for (var j = 0; j < s.length; j++) bytes[j] = s.charCodeAt(j);
  viewer.handle_command_bytearray(bytes);
}}
</script>
</body>
</html>
"""
