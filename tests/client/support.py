"""Scenes on disk for the client tests (built with tests/service/scenes.py)."""

import json
import struct
import zlib

import scenes

FAST = {"eps": 0.3}
SLOW = {"eps": 0.004, "threads": 1}  # box_room(20): several seconds on one thread


def write_glb(path, n=4, **kw):
    path.write_bytes(scenes.box_room(n, **kw))
    return path


def tiny_png(width=2, height=2, rgb=(200, 120, 40)):
    """A valid PNG of one colour."""
    def chunk(kind, data):
        return (struct.pack(">I", len(data)) + kind + data +
                struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF))
    raw = b"".join(b"\0" + bytes(rgb) * width for _ in range(height))
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 2,
                                                              0, 0, 0)) +
            chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b""))


def write_sidecar_gltf(folder, n=4, bin_name="room data.bin", image=False):
    """A .gltf whose buffer is a .bin file beside it (its URI percent-encoded), and optionally
    an image file in a sub-folder; the GLB of the same document, for comparison."""
    meshes, materials = scenes.box_room_parts(n)
    doc, blob = scenes.gltf_document(meshes, materials)
    reference = scenes.glb_bytes(doc, blob)
    doc = json.loads(json.dumps(doc))
    doc["buffers"][0]["uri"] = bin_name.replace(" ", "%20")
    (folder / bin_name).write_bytes(blob)
    if image:
        (folder / "textures").mkdir(exist_ok=True)
        (folder / "textures" / "wall.png").write_bytes(tiny_png())
        doc["images"] = [{"uri": "textures/wall.png"}]
    path = folder / "room.gltf"
    path.write_text(json.dumps(doc))
    return path, reference
