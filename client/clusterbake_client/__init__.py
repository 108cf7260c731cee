"""clusterbake_client: a Python client (library and CLI) for clusterbake-server.

    from clusterbake_client import Client
    result = Client("http://127.0.0.1:8080").bake("room.glb", out="baked.glb", eps=0.01)
"""

__version__ = "0.1.0"

from .client import DEFAULT_URL, BakeResult, Client, Job, JobStatus  # noqa: E402
from .errors import (BadOptions, BadScene, BakeCancelled, BakeFailed, Busy,  # noqa: E402
                     ClusterbakeError, Conflict, NotFound, ServerError, Unauthorized,
                     Unreachable)
from .packing import Scene, load_scene, pack_gltf  # noqa: E402

__all__ = [
    "Client", "Job", "JobStatus", "BakeResult", "DEFAULT_URL", "Scene", "load_scene",
    "pack_gltf", "ClusterbakeError", "BadScene", "BadOptions", "Unauthorized", "NotFound",
    "Conflict", "Busy", "ServerError", "Unreachable", "BakeFailed", "BakeCancelled",
]
