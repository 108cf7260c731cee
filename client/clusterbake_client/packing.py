"""Reading a scene for upload, and packing a .gltf with files beside it into one GLB.

The server takes a GLB, or a .gltf whose buffers and images are all ``data:`` URIs (uploads are
untrusted, so it never follows a file reference). A .gltf that refers to sidecar files
(``scene.bin``, ``textures/*.jpg``) is packed here with pygltflib: the sidecars are read once,
the buffers concatenated into the GLB's one BIN chunk (every bufferView re-pointed at it) and
each external image stored in a bufferView of its own; pygltflib's document model then writes
the JSON and the GLB container. See README.md ("Why pygltflib") for what pygltflib's own
converters do with external files and why they are not used directly.
"""

from __future__ import annotations

import base64
import json
import mimetypes
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, List, Optional, Union
from urllib.parse import unquote, unquote_to_bytes

from .errors import BadScene

__all__ = ["Scene", "load_scene", "pack_gltf", "external_references"]

GLB_MAGIC = b"glTF"
SceneSource = Union[str, "os.PathLike[str]", bytes, bytearray]


@dataclass
class Scene:
    """What is uploaded: the bytes, the file name sent with them, their media type."""

    data: bytes
    name: str
    content_type: str
    packed: bool = False  # True when a .gltf with sidecar files was packed into a GLB here
    source: Optional[str] = None  # the local path it was read from


def _is_data_uri(uri: Optional[str]) -> bool:
    return uri is not None and uri.startswith("data:")


def external_references(document: Any) -> List[str]:
    """The buffer and image URIs of a glTF JSON document that are not ``data:`` URIs."""
    refs: List[str] = []
    if not isinstance(document, dict):
        return refs
    for kind in ("buffers", "images"):
        for item in document.get(kind) or []:
            if isinstance(item, dict) and isinstance(item.get("uri"), str):
                if not _is_data_uri(item["uri"]):
                    refs.append(item["uri"])
    return refs


def _decode_data_uri(uri: str, what: str) -> bytes:
    header, comma, payload = uri.partition(",")
    if not comma:
        raise BadScene(f"{what}: malformed data: URI (no comma)", code="local_invalid_gltf",
                       details={"uri": uri[:64]})
    try:
        if header.endswith(";base64"):
            return base64.b64decode(payload, validate=False)
        return unquote_to_bytes(payload)
    except ValueError as e:
        raise BadScene(f"{what}: undecodable data: URI ({e})", code="local_invalid_gltf",
                       details={"uri": uri[:64]}) from e


def _read_resource(base: Path, uri: str, what: str) -> bytes:
    """The bytes a buffer's or image's URI names: a data: URI, or a file relative to `base`."""
    if _is_data_uri(uri):
        return _decode_data_uri(uri, what)
    scheme = uri.split(":", 1)[0] if ":" in uri.split("/", 1)[0] else ""
    if scheme and len(scheme) > 1:  # "C:" would be a Windows drive, not a scheme
        raise BadScene(f"{what}: URI '{uri}' is not a local file (scheme '{scheme}:')",
                       code="local_unsupported_uri", details={"uri": uri})
    path = base / unquote(uri)
    try:
        return path.read_bytes()
    except OSError as e:
        raise BadScene(f"{what}: cannot read '{uri}' beside the .gltf ({path}): {e.strerror}",
                       code="local_missing_file", details={"uri": uri, "path": str(path)}) from e


def _image_mime(declared: Optional[str], uri: str, data: bytes) -> str:
    if declared:
        return declared
    if data[:8] == b"\x89PNG\r\n\x1a\n":
        return "image/png"
    if data[:3] == b"\xff\xd8\xff":
        return "image/jpeg"
    if data[:4] == b"RIFF" and data[8:12] == b"WEBP":
        return "image/webp"
    if _is_data_uri(uri):
        mime = uri[5:].split(";", 1)[0].split(",", 1)[0]
        if mime:
            return mime
    guessed, _ = mimetypes.guess_type(unquote(uri))
    return guessed or "application/octet-stream"


def _pad(blob: bytearray, alignment: int = 8) -> None:
    blob.extend(b"\0" * (-len(blob) % alignment))


def pack_gltf(path: Union[str, "os.PathLike[str]"]) -> bytes:
    """A GLB of the .gltf at `path` with every buffer and image (files beside it, or data: URIs)
    inside it. Raises BadScene when pygltflib is missing, the JSON does not parse, or a file
    it names cannot be read."""
    try:
        from pygltflib import GLTF2, Buffer, BufferView
    except ImportError as e:  # pragma: no cover - exercised only without the dependency
        raise BadScene("packing a .gltf with sidecar files needs pygltflib "
                       "(pip install pygltflib, or pip install ./client)",
                       code="local_pack_unavailable") from e
    path = Path(path)
    try:
        gltf = GLTF2.load_json(str(path))
    except (ValueError, TypeError, KeyError, AttributeError) as e:
        raise BadScene(f"{path.name}: not a glTF JSON document: {e}",
                       code="local_invalid_gltf", details={"path": str(path)}) from e
    base = path.parent

    # One BIN chunk: the buffers one after another, 8-byte aligned, read once each.
    blob = bytearray()
    starts: List[int] = []
    for index, buffer in enumerate(gltf.buffers or []):
        what = f"{path.name}: buffer {index}"
        if buffer.uri is None:
            raise BadScene(f"{what} has no uri (only a GLB's first buffer may omit it)",
                           code="local_invalid_gltf", details={"buffer": index})
        data = _read_resource(base, buffer.uri, what)
        length = buffer.byteLength if buffer.byteLength is not None else len(data)
        if len(data) < length:
            raise BadScene(f"{what}: '{buffer.uri[:64]}' has {len(data)} bytes, the document "
                           f"says byteLength {length}", code="local_invalid_gltf",
                           details={"buffer": index, "bytes": len(data), "byteLength": length})
        _pad(blob)
        starts.append(len(blob))
        blob += data[:length]
    for index, view in enumerate(gltf.bufferViews or []):
        if view.buffer is None or not 0 <= view.buffer < len(starts):
            raise BadScene(f"{path.name}: bufferView {index} names buffer {view.buffer}, of "
                           f"{len(starts)}", code="local_invalid_gltf",
                           details={"bufferView": index})
        view.byteOffset = (view.byteOffset or 0) + starts[view.buffer]
        view.buffer = 0

    # Images given by URI go into bufferViews of their own (GLB's way; no base64 overhead).
    for index, image in enumerate(gltf.images or []):
        if image.uri is None:
            continue
        data = _read_resource(base, image.uri, f"{path.name}: image {index}")
        mime = _image_mime(image.mimeType, image.uri, data)
        if not image.name and not _is_data_uri(image.uri):
            image.name = unquote(image.uri)
        _pad(blob)
        gltf.bufferViews.append(BufferView(buffer=0, byteOffset=len(blob), byteLength=len(data)))
        blob += data
        image.bufferView = len(gltf.bufferViews) - 1
        image.mimeType = mime
        image.uri = None
    _pad(blob, 4)

    gltf.buffers = [Buffer(byteLength=len(blob))]
    gltf.set_binary_blob(bytes(blob))
    return b"".join(gltf.save_to_bytes())


def _sniff(data: bytes) -> str:
    """'glb', 'gltf' (a JSON object) or '' for bytes that are neither."""
    if data[:4] == GLB_MAGIC:
        return "glb"
    text = data[3:] if data[:3] == b"\xef\xbb\xbf" else data
    return "gltf" if text.lstrip()[:1] == b"{" else ""


def load_scene(source: SceneSource, name: Optional[str] = None) -> Scene:
    """The upload for `source`: a path to a .glb or .gltf, or the bytes of one.

    A GLB, or a .gltf whose buffers and images are all data: URIs, is sent as it is; a .gltf
    that refers to files beside it is packed into a GLB (`pack_gltf`). Bytes of a .gltf with
    file references cannot be packed (there is no folder to find the files in): BadScene.
    Anything that is neither GLB nor JSON is sent as it is and left to the server (415).
    """
    if isinstance(source, (bytes, bytearray)):
        data = bytes(source)
        kind = _sniff(data)
        if kind == "gltf":
            try:
                refs = external_references(json.loads(data.decode("utf-8-sig")))
            except (ValueError, UnicodeDecodeError):
                refs = []
            if refs:
                raise BadScene("the .gltf bytes refer to files (" + ", ".join(refs[:3]) +
                               "): pass its path so that they can be packed",
                               code="local_external_references", details={"uris": refs})
        default = "scene.glb" if kind == "glb" else "scene.gltf"
        return Scene(data, name or default, _content_type(kind))

    path = Path(source)
    try:
        data = path.read_bytes()
    except OSError as e:
        raise BadScene(f"cannot read {path}: {e.strerror}", code="local_unreadable",
                       details={"path": str(path)}) from e
    kind = _sniff(data)
    if kind == "gltf":
        try:
            document = json.loads(data.decode("utf-8-sig"))
        except (ValueError, UnicodeDecodeError):
            document = None  # not JSON after all: the server says why (400 invalid_gltf)
        if external_references(document):
            packed = pack_gltf(path)
            return Scene(packed, name or path.stem + ".glb", _content_type("glb"), True,
                         str(path))
    return Scene(data, name or path.name, _content_type(kind), False, str(path))


def _content_type(kind: str) -> str:
    return {"glb": "model/gltf-binary", "gltf": "model/gltf+json"}.get(
        kind, "application/octet-stream")
