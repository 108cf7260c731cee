"""The library: `Client`, a thin typed layer over clusterbake-server's HTTP API.

    from clusterbake_client import Client
    client = Client("http://127.0.0.1:8080")
    result = client.bake("room.gltf", out="room.baked.glb", eps=0.01, sky=[1, 1, 1],
                         progress=lambda stage, fraction, eta: print(stage, fraction, eta))
    print(result.report["links"], result.report["error_estimate"])

Every call retries, with exponential backoff and jitter, on 429 and 503 (honouring the
server's Retry-After) and on connection errors; what is still failing after the retries is
raised as a typed error (errors.py) carrying the server's error body.
"""

from __future__ import annotations

import email.utils
import json
import os
import random
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Dict, List, Mapping, Optional, Union

import requests

from . import __version__
from .errors import (BakeCancelled, BakeFailed, ClusterbakeError, Unreachable,
                     error_from_response)
from .options import types_from_server, validate_options
from .packing import Scene, SceneSource, load_scene

__all__ = ["Client", "Job", "JobStatus", "BakeResult", "ProgressCallback", "DEFAULT_URL"]

DEFAULT_URL = "http://127.0.0.1:8080"
FINISHED_STATES = ("done", "failed", "cancelled")

#: progress(stage, fraction, eta_seconds): the engine's stage name ("queued", "solve"...), the
#: fraction done in [0, 1], and the engine's estimate of the seconds left (None when unknown).
ProgressCallback = Callable[[str, float, Optional[float]], None]
PathLike = Union[str, "os.PathLike[str]"]


@dataclass
class Job:
    """A queued bake: its id and the state the server gave when it was accepted."""

    id: str
    state: str = "queued"
    scene_id: Optional[str] = None
    raw: Dict[str, Any] = field(default_factory=dict, repr=False)

    def __str__(self) -> str:
        return self.id


@dataclass
class JobStatus:
    """GET /v1/bakes/{id}: state, progress, and (once done) the report or the error."""

    id: str
    state: str
    stage: str
    fraction: float
    eta_s: Optional[float]
    elapsed_s: Optional[float]
    report: Optional[Dict[str, Any]]
    error: Optional[Dict[str, Any]]
    raw: Dict[str, Any] = field(default_factory=dict, repr=False)

    @property
    def finished(self) -> bool:
        """True once the bake is done, failed or cancelled."""
        return self.state in FINISHED_STATES

    @classmethod
    def from_json(cls, body: Mapping[str, Any]) -> "JobStatus":
        progress = body.get("progress") or {}
        return cls(id=str(body.get("id", "")), state=str(body.get("state", "")),
                   stage=str(progress.get("stage", body.get("state", ""))),
                   fraction=float(progress.get("fraction") or 0.0),
                   eta_s=progress.get("eta_s"), elapsed_s=progress.get("elapsed_s"),
                   report=body.get("report"), error=body.get("error"), raw=dict(body))


@dataclass
class BakeResult:
    """A finished bake: the GLB (bytes, and the file when one was written), the engine's
    report, and the preview PNG (None when not fetched or not rendered)."""

    id: str
    glb: bytes = field(repr=False)
    report: Dict[str, Any]
    preview: Optional[bytes] = field(default=None, repr=False)
    path: Optional[Path] = None
    preview_path: Optional[Path] = None
    status: Optional[JobStatus] = field(default=None, repr=False)


def _retry_after_seconds(value: Optional[str]) -> Optional[float]:
    """Retry-After as seconds: delta-seconds or an HTTP date."""
    if not value:
        return None
    try:
        return max(0.0, float(value))
    except ValueError:
        pass
    try:
        when = email.utils.parsedate_to_datetime(value)
    except (TypeError, ValueError):
        return None
    return max(0.0, when.timestamp() - time.time())


def _write_atomically(path: PathLike, data: bytes) -> Path:
    target = Path(path)
    if target.parent and not target.parent.exists():
        target.parent.mkdir(parents=True, exist_ok=True)
    temporary = target.with_name(f".{target.name}.{os.getpid()}.{threading.get_ident()}.part")
    temporary.write_bytes(data)
    os.replace(temporary, target)
    return target


def _job_id(job: Union[str, Job, JobStatus]) -> str:
    return job.id if isinstance(job, (Job, JobStatus)) else str(job)


class Client:
    """A client of one clusterbake-server.

    Args:
        url: the server's base URL (default http://127.0.0.1:8080).
        token: the bearer token, when the server was started with --token.
        timeout: seconds to wait for the server's answer to one request (connect and read).
        retries: how many times a request is tried again after 429, 503 or a connection error.
        backoff: the first retry's delay in seconds; it doubles each time, with full jitter,
            up to `max_backoff` (a Retry-After from the server is honoured instead, up to
            `max_retry_after`).
        poll_interval: seconds between status polls while waiting for a bake.
        validate: check option value types against the server's GET /v1/options before
            sending (fetched once per client; the built-in table when it cannot be fetched).

    A Client may be shared by threads: each thread gets its own HTTP session.
    """

    def __init__(self, url: str = DEFAULT_URL, token: Optional[str] = None,
                 timeout: float = 120.0, *, retries: int = 5, backoff: float = 0.5,
                 max_backoff: float = 30.0, max_retry_after: float = 120.0,
                 poll_interval: float = 0.25, validate: bool = True) -> None:
        self.url = url.rstrip("/")
        self.token = token or None
        self.timeout = timeout
        self.retries = max(0, int(retries))
        self.backoff = backoff
        self.max_backoff = max_backoff
        self.max_retry_after = max_retry_after
        self.poll_interval = poll_interval
        self.validate = validate
        self._local = threading.local()
        self._sessions: List[requests.Session] = []
        self._sessions_lock = threading.Lock()
        self._generation = 0
        self._option_types: Optional[Dict[str, str]] = None
        self._types_lock = threading.Lock()
        #: how many times a request was retried (429/503/connection), for logs and tests
        self.retry_count = 0
        #: the server's whole answer to the last upload() (triangles, warnings...)
        self.last_upload: Optional[Dict[str, Any]] = None

    def __repr__(self) -> str:
        return f"Client({self.url!r}, token={'***' if self.token else None})"

    # ---- transport -----------------------------------------------------------------------------

    def _session(self) -> requests.Session:
        session = getattr(self._local, "session", None)
        if session is None or getattr(self._local, "generation", -1) != self._generation:
            session = requests.Session()
            session.headers["User-Agent"] = f"clusterbake-client/{__version__}"
            self._local.session = session
            self._local.generation = self._generation
            with self._sessions_lock:
                self._sessions.append(session)
        return session

    def close(self) -> None:
        """Closes the HTTP sessions of every thread (their idle keep-alive connections); the
        client stays usable and opens new ones when called again."""
        with self._sessions_lock:
            sessions, self._sessions = self._sessions, []
            self._generation += 1
        for session in sessions:
            session.close()

    def __enter__(self) -> "Client":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def _delay(self, attempt: int, retry_after: Optional[float]) -> float:
        if retry_after is not None:
            # The server's own estimate, plus a little jitter so that clients spread out.
            return min(retry_after, self.max_retry_after) + random.uniform(0, self.backoff)
        return random.uniform(0, min(self.max_backoff, self.backoff * (2 ** attempt)))

    def request(self, method: str, path: str, *, idempotent: Optional[bool] = None,
                expect_json: bool = True, **kwargs: Any) -> requests.Response:
        """One API call with the retries; the response of a 2xx, else the typed error.

        `idempotent` (default: GET, HEAD and DELETE are) allows a retry after a read timeout;
        connection errors and 429/503 are retried for every method, since the server answers
        those before doing any work.
        """
        if idempotent is None:
            idempotent = method.upper() in ("GET", "HEAD", "DELETE")
        headers = dict(kwargs.pop("headers", None) or {})
        if self.token:
            headers["Authorization"] = f"Bearer {self.token}"
        kwargs.setdefault("timeout", self.timeout)
        url = self.url + path
        attempt = 0
        while True:
            try:
                response = self._session().request(method, url, headers=headers, **kwargs)
            except (requests.ConnectionError, requests.Timeout) as e:
                read_timeout = isinstance(e, requests.Timeout) and not isinstance(
                    e, requests.ConnectionError)
                retryable = idempotent or not read_timeout
                if retryable and attempt < self.retries:
                    self._pause(attempt, None)
                    attempt += 1
                    continue
                code = "timeout" if isinstance(e, requests.Timeout) else "connection_failed"
                raise Unreachable(f"{method} {url}: {e}", code=code,
                                  details={"url": url, "attempts": attempt + 1}) from e
            if response.status_code in (429, 503) and attempt < self.retries:
                self._pause(attempt, _retry_after_seconds(response.headers.get("Retry-After")))
                attempt += 1
                continue
            if response.status_code >= 400:
                try:
                    body: Any = response.json()
                except ValueError:
                    body = None
                error = error_from_response(response.status_code, body, response.text)
                if response.status_code in (429, 503):
                    error.details.setdefault("attempts", attempt + 1)
                    retry_after = response.headers.get("Retry-After")
                    if retry_after is not None:
                        error.details.setdefault("retry_after", retry_after)
                raise error
            return response

    def _pause(self, attempt: int, retry_after: Optional[float]) -> None:
        self.retry_count += 1
        time.sleep(self._delay(attempt, retry_after))

    def _json(self, response: requests.Response) -> Dict[str, Any]:
        try:
            body = response.json()
        except ValueError as e:
            raise ClusterbakeError(f"the server answered {response.status_code} with no JSON",
                                   status=response.status_code, code="bad_response") from e
        if not isinstance(body, dict):
            raise ClusterbakeError("the server's answer is not a JSON object",
                                   status=response.status_code, code="bad_response", body=body)
        return body

    # ---- options -------------------------------------------------------------------------------

    def options(self) -> List[Dict[str, Any]]:
        """GET /v1/options: the server's option keys with their types, defaults and ranges."""
        return list(self._json(self.request("GET", "/v1/options")).get("options", []))

    def _types(self) -> Optional[Dict[str, str]]:
        with self._types_lock:
            if self._option_types is None:
                try:
                    self._option_types = types_from_server(self.options())
                except (ClusterbakeError, KeyError, TypeError):
                    return None  # the built-in table; the server checks again anyway
            return self._option_types

    def check_options(self, options: Mapping[str, Any]) -> Dict[str, Any]:
        """The options as they will be sent (BadOptions for a value of the wrong type)."""
        if not self.validate:
            return dict(options)
        return validate_options(options, self._types())

    @staticmethod
    def _merge(options: Optional[Mapping[str, Any]], extra: Mapping[str, Any]) -> Dict[str, Any]:
        merged: Dict[str, Any] = dict(options or {})
        merged.update(extra)
        return merged

    # ---- bakes ---------------------------------------------------------------------------------

    def submit(self, scene: Union[SceneSource, Scene], options: Optional[Mapping[str, Any]] = None,
               **kw: Any) -> Job:
        """POST /v1/bakes: queues a bake of `scene` (a path, the bytes of a .glb/.gltf, or a
        packing.Scene) with the server's options (`eps=0.01, sky=[1, 1, 1]`, or an `options`
        dict). A .gltf with sidecar files is packed into a GLB first. Returns the Job."""
        upload = scene if isinstance(scene, Scene) else load_scene(scene)
        body = self.check_options(self._merge(options, kw))
        files = {"scene": (upload.name, upload.data, upload.content_type),
                 "options": (None, json.dumps(body), "application/json")}
        answer = self._json(self.request("POST", "/v1/bakes", files=files))
        return Job(id=str(answer["id"]), state=str(answer.get("state", "queued")), raw=answer)

    def status(self, job: Union[str, Job, JobStatus]) -> JobStatus:
        """GET /v1/bakes/{id}: the bake's state, progress, report and error."""
        return JobStatus.from_json(self._json(self.request("GET", f"/v1/bakes/{_job_id(job)}")))

    def wait(self, job: Union[str, Job, JobStatus], progress: Optional[ProgressCallback] = None,
             *, timeout: Optional[float] = None, poll_interval: Optional[float] = None,
             raise_on_failure: bool = True) -> JobStatus:
        """Polls the bake until it is done, failed or cancelled; its last status.

        `progress(stage, fraction, eta)` is called after every poll whose answer changed.
        A failed bake raises BakeFailed, a cancelled one BakeCancelled (unless
        `raise_on_failure` is False); past `timeout` seconds, Unreachable(code="wait_timeout").
        """
        bake_id = _job_id(job)
        interval = self.poll_interval if poll_interval is None else poll_interval
        deadline = None if timeout is None else time.monotonic() + timeout
        last = None
        while True:
            status = self.status(bake_id)
            seen = (status.state, status.stage, status.fraction, status.eta_s)
            if progress is not None and seen != last:
                progress(status.stage, status.fraction, status.eta_s)
            last = seen
            if status.finished:
                break
            if deadline is not None and time.monotonic() >= deadline:
                raise Unreachable(f"bake {bake_id} still {status.state} after {timeout} s",
                                  code="wait_timeout", details={"bake_id": bake_id})
            time.sleep(interval)
        if raise_on_failure and status.state != "done":
            error = status.error or {}
            kind = BakeCancelled if status.state == "cancelled" else BakeFailed
            details = dict(error.get("details") or {})
            details.setdefault("bake_id", bake_id)
            details.setdefault("state", status.state)
            raise kind(str(error.get("message") or f"the bake {status.state}"),
                       code=str(error.get("code") or status.state), details=details,
                       body=status.raw)
        return status

    def result(self, job: Union[str, Job, JobStatus], out: Optional[PathLike] = None) -> bytes:
        """GET /v1/bakes/{id}/result: the baked GLB (also written to `out` when given)."""
        data = self.request("GET", f"/v1/bakes/{_job_id(job)}/result").content
        if out is not None:
            _write_atomically(out, data)
        return data

    def preview(self, job: Union[str, Job, JobStatus], out: Optional[PathLike] = None) -> bytes:
        """GET /v1/bakes/{id}/preview.png: the preview image (also written to `out`)."""
        data = self.request("GET", f"/v1/bakes/{_job_id(job)}/preview.png").content
        if out is not None:
            _write_atomically(out, data)
        return data

    def cancel(self, job: Union[str, Job, JobStatus]) -> Dict[str, Any]:
        """DELETE /v1/bakes/{id}: cancels a queued or running bake (202), or forgets a
        finished one (200). The server's answer."""
        return self._json(self.request("DELETE", f"/v1/bakes/{_job_id(job)}"))

    def _finish(self, job: Job, out: Optional[PathLike], progress: Optional[ProgressCallback],
                timeout: Optional[float], fetch_preview: bool,
                preview_out: Optional[PathLike]) -> BakeResult:
        status = self.wait(job, progress, timeout=timeout)
        glb = self.result(job, out)
        preview = None
        if fetch_preview or preview_out is not None:
            try:
                preview = self.preview(job, preview_out)
            except ClusterbakeError as e:
                if e.status != 404:  # no_preview: the bake rendered none
                    raise
        return BakeResult(id=job.id, glb=glb, report=status.report or {}, preview=preview,
                          path=Path(out) if out is not None else None,
                          preview_path=Path(preview_out) if preview and preview_out else None,
                          status=status)

    def bake(self, scene: Union[SceneSource, Scene], out: Optional[PathLike] = None,
             options: Optional[Mapping[str, Any]] = None, *,
             progress: Optional[ProgressCallback] = None, timeout: Optional[float] = None,
             fetch_preview: bool = True, preview_out: Optional[PathLike] = None,
             **kw: Any) -> BakeResult:
        """Bakes `scene` and waits: submit (POST /v1/bakes), poll with `progress`, then fetch
        the GLB (written to `out` when given) and the preview (written to `preview_out`).
        Options as for submit(). Raises BakeFailed/BakeCancelled when the bake ends without a
        result, and the typed errors for refusals. (An options dict given in `out`'s place,
        ``bake(path, {"eps": 0.01})``, is taken as the options.)"""
        if isinstance(out, Mapping) and options is None:
            out, options = None, out
        job = self.submit(scene, options, **kw)
        return self._finish(job, out, progress, timeout, fetch_preview, preview_out)

    # ---- stored scenes -------------------------------------------------------------------------

    def upload(self, scene: Union[SceneSource, Scene]) -> str:
        """POST /v1/scenes: stores the scene (and builds its hierarchy) on the server; its id.
        The whole answer (triangles, warnings, hierarchy_cache) is in `last_upload`."""
        upload = scene if isinstance(scene, Scene) else load_scene(scene)
        files = {"scene": (upload.name, upload.data, upload.content_type)}
        answer = self._json(self.request("POST", "/v1/scenes", files=files))
        self.last_upload = answer
        return str(answer["scene_id"])

    def scene(self, scene_id: str) -> Dict[str, Any]:
        """GET /v1/scenes/{id}: triangles, warnings, whether its hierarchy is in memory."""
        return self._json(self.request("GET", f"/v1/scenes/{scene_id}"))

    def delete_scene(self, scene_id: str) -> Dict[str, Any]:
        """DELETE /v1/scenes/{id}."""
        return self._json(self.request("DELETE", f"/v1/scenes/{scene_id}"))

    def relight(self, scene_id: str, options: Optional[Mapping[str, Any]] = None, *,
                wait: bool = False, out: Optional[PathLike] = None,
                progress: Optional[ProgressCallback] = None, timeout: Optional[float] = None,
                fetch_preview: bool = True, preview_out: Optional[PathLike] = None,
                **kw: Any) -> Union[Job, BakeResult]:
        """POST /v1/scenes/{id}/bakes: a new bake of a stored scene with new light (its
        hierarchy, and the links of its last bake, are reused). Returns the Job, or with
        `wait=True` waits like bake() and returns the BakeResult."""
        body = self.check_options(self._merge(options, kw))
        answer = self._json(self.request("POST", f"/v1/scenes/{scene_id}/bakes", json=body))
        job = Job(id=str(answer["id"]), state=str(answer.get("state", "queued")),
                  scene_id=scene_id, raw=answer)
        if not wait:
            return job
        return self._finish(job, out, progress, timeout, fetch_preview, preview_out)

    # ---- the rest ------------------------------------------------------------------------------

    def health(self) -> Dict[str, Any]:
        """GET /healthz: {"status": "ok"} from a live server (Unreachable otherwise)."""
        return self._json(self.request("GET", "/healthz"))
