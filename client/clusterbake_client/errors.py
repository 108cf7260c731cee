"""Typed errors of the clusterbake client.

Every error the server answers is ``{"error": {"code", "message", "details"}}``; the client
raises one of the classes below carrying that body (``.status``, ``.code``, ``.message``,
``.details``). Errors found on the client side before anything is sent (an unreadable file, a
.gltf whose sidecar file is missing, an option of the wrong type) have ``status`` None.
"""

from __future__ import annotations

from typing import Any, Dict, Optional

__all__ = [
    "ClusterbakeError", "BadScene", "BadOptions", "Unauthorized", "NotFound", "Conflict",
    "Busy", "ServerError", "Unreachable", "BakeFailed", "BakeCancelled", "error_from_response",
]


class ClusterbakeError(Exception):
    """Base class: an error of the service or of the client, with the server's error body.

    Attributes:
        status: the HTTP status (None when the error arose on the client side).
        code: the server's machine-readable code (``invalid_gltf``, ``queue_full``...).
        message: the human-readable message.
        details: the server's ``details`` object (always a dict).
        body: the whole decoded response body, when there was one.
    """

    def __init__(self, message: str, *, status: Optional[int] = None, code: str = "",
                 details: Optional[Dict[str, Any]] = None, body: Any = None) -> None:
        super().__init__(message)
        self.status = status
        self.code = code
        self.message = message
        self.details: Dict[str, Any] = dict(details or {})
        self.body = body

    def to_dict(self) -> Dict[str, Any]:
        """A JSON-ready description: type, status, code, message, details."""
        return {"type": type(self).__name__, "status": self.status, "code": self.code,
                "message": self.message, "details": self.details}

    def __str__(self) -> str:
        where = f"HTTP {self.status} " if self.status is not None else ""
        code = f"{self.code}: " if self.code else ""
        return f"{where}{code}{self.message}"

    def __repr__(self) -> str:
        return (f"{type(self).__name__}(status={self.status!r}, code={self.code!r}, "
                f"message={self.message!r})")


class BadScene(ClusterbakeError):
    """The scene was refused: 400 ``invalid_gltf`` (and other 400s about the upload), 413
    (too large, too many triangles), 415 (not a glTF), 422 (``nothing_to_bake``), or a local
    file that cannot be read or packed."""


class BadOptions(ClusterbakeError):
    """The options were refused: 400 ``invalid_options`` (``details.key`` names the key), or a
    value of the wrong type found by the client before sending."""


class Unauthorized(ClusterbakeError):
    """401: the server wants ``Authorization: Bearer TOKEN`` (no token, or a wrong one)."""


class NotFound(ClusterbakeError):
    """404: no such bake, scene or route."""


class Conflict(ClusterbakeError):
    """409: a result asked for before the bake is done, or of a bake that has none."""


class Busy(ClusterbakeError):
    """429 (queue full) or 503 (stopping, out of memory), still so after the retries."""


class ServerError(ClusterbakeError):
    """Any other 5xx (500 internal, 504 a bake that ran over the server's time limit)."""


class Unreachable(ClusterbakeError):
    """No answer: connection refused or reset, DNS failure, or a timeout, after the retries."""


class BakeFailed(ClusterbakeError):
    """A queued bake ended without a result (state ``failed``); ``code`` is the job's error code
    (``timeout``, ``internal``...) and ``details['bake_id']`` its id."""


class BakeCancelled(BakeFailed):
    """A queued bake ended ``cancelled`` (by DELETE, or by a stopping server)."""


def error_from_response(status: int, body: Any, fallback_text: str = "") -> ClusterbakeError:
    """The typed error for an HTTP error response (``body`` decoded JSON, or None)."""
    error = body.get("error") if isinstance(body, dict) else None
    if isinstance(error, dict):
        code = str(error.get("code") or "")
        message = str(error.get("message") or "") or f"HTTP {status}"
        details = error.get("details") if isinstance(error.get("details"), dict) else {}
    else:
        code, details = "", {}
        message = (fallback_text.strip()[:500] or f"HTTP {status}")
    kind: type = ClusterbakeError
    if status == 400:
        kind = BadOptions if code == "invalid_options" else BadScene
    elif status in (413, 415, 422):
        kind = BadScene
    elif status == 401:
        kind = Unauthorized
    elif status == 404:
        kind = NotFound
    elif status == 409:
        kind = Conflict
    elif status in (429, 503):
        kind = Busy
    elif status >= 500:
        kind = ServerError
    return kind(message, status=status, code=code, details=details, body=body)
