"""``python -m trials.viewer --host HOST [--parent-pid PID]``: the MeshCat server subprocess
that :func:`trials.viewer.start_server` starts."""

from __future__ import annotations

import sys

from trials.viewer.server import _main

if __name__ == "__main__":  # pragma: no cover - the server subprocess
    sys.exit(_main())
