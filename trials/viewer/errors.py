"""The viewer's two errors: a bad setting, and a server that does not answer."""

from __future__ import annotations


class ViewerError(ValueError):
    """A bad viewer setting (host, URL, rate, ...); the message names it and the reason."""


class ViewerDisconnected(RuntimeError):
    """The MeshCat server did not answer in time (stopped, killed or unreachable)."""
