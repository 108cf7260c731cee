"""Small glTF scenes made in Python for the service tests, and a reader for baked GLBs.

write_glb() packs meshes into a GLB (positions float32, indices uint32, one material each);
box_room() and floor_with_lamp() make lit scenes of a few hundred triangles; read_glb() and
irradiance() read a baked result back (the engine's _IRRADIANCE vertex attribute).
"""

import base64
import json
import struct
from array import array

GLB_MAGIC = 0x46546C67  # "glTF"
CHUNK_JSON = 0x4E4F534A
CHUNK_BIN = 0x004E4942


class Mesh:
    """Triangles of one material: positions [(x, y, z)], indices [i, ...] (counter-clockwise)."""

    def __init__(self, name, material, positions=None, indices=None):
        self.name = name
        self.material = material
        self.positions = positions or []
        self.indices = indices or []

    def quad_grid(self, origin, u, v, n):
        """An n x n grid of quads spanning origin + s u + t v, front side along cross(u, v)."""
        base = len(self.positions)
        for j in range(n + 1):
            for i in range(n + 1):
                s, t = i / n, j / n
                self.positions.append(tuple(origin[k] + s * u[k] + t * v[k] for k in range(3)))
        for j in range(n):
            for i in range(n):
                a = base + j * (n + 1) + i
                b, c, d = a + 1, a + n + 2, a + n + 1
                self.indices += [a, b, c, a, c, d]
        return self


def material(name, color=(0.7, 0.7, 0.7), emission=None, double_sided=False):
    m = {"name": name, "pbrMetallicRoughness": {"baseColorFactor": list(color) + [1.0],
                                                "metallicFactor": 0.0}}
    if emission:
        m["emissiveFactor"] = list(emission)
    if double_sided:
        m["doubleSided"] = True
    return m


def gltf_document(meshes, materials, extra=None):
    """The glTF JSON and its one binary buffer for `meshes` (no buffer uri set)."""
    doc = {"asset": {"version": "2.0", "generator": "clusterbake tests/service"},
           "scene": 0, "scenes": [{"nodes": list(range(len(meshes)))}], "nodes": [],
           "meshes": [], "materials": materials, "accessors": [], "bufferViews": [],
           "buffers": [{"byteLength": 0}]}
    blob = bytearray()
    for index, mesh in enumerate(meshes):
        flat = array("f", [c for p in mesh.positions for c in p])
        lo = [min(p[k] for p in mesh.positions) for k in range(3)]
        hi = [max(p[k] for p in mesh.positions) for k in range(3)]
        pos_view = len(doc["bufferViews"])
        doc["bufferViews"].append({"buffer": 0, "byteOffset": len(blob),
                                   "byteLength": len(flat) * 4, "target": 34962})
        blob += flat.tobytes()
        idx = array("I", mesh.indices)
        doc["bufferViews"].append({"buffer": 0, "byteOffset": len(blob),
                                   "byteLength": len(idx) * 4, "target": 34963})
        blob += idx.tobytes()
        accessor = len(doc["accessors"])
        doc["accessors"].append({"bufferView": pos_view, "componentType": 5126,
                                 "count": len(mesh.positions), "type": "VEC3",
                                 "min": lo, "max": hi})
        doc["accessors"].append({"bufferView": pos_view + 1, "componentType": 5125,
                                 "count": len(mesh.indices), "type": "SCALAR"})
        doc["meshes"].append({"name": mesh.name, "primitives": [
            {"attributes": {"POSITION": accessor}, "indices": accessor + 1,
             "material": mesh.material, "mode": 4}]})
        doc["nodes"].append({"name": mesh.name, "mesh": index})
    while len(blob) % 4:
        blob.append(0)
    doc["buffers"][0]["byteLength"] = len(blob)
    if extra:
        extra(doc)
    return doc, bytes(blob)


def glb_bytes(doc, blob):
    """A GLB container of `doc` (JSON) and `blob` (BIN)."""
    text = json.dumps(doc, separators=(",", ":")).encode()
    text += b" " * (-len(text) % 4)
    body = struct.pack("<II", len(text), CHUNK_JSON) + text
    if blob:
        body += struct.pack("<II", len(blob), CHUNK_BIN) + blob
    return struct.pack("<III", GLB_MAGIC, 2, 12 + len(body)) + body


def gltf_bytes(doc, blob):
    """A .gltf (JSON) with the buffer as a data: URI."""
    doc = json.loads(json.dumps(doc))
    doc["buffers"][0]["uri"] = ("data:application/octet-stream;base64," +
                                base64.b64encode(blob).decode())
    return json.dumps(doc).encode()


def box_room_parts(n=6, lamp=(12.0, 12.0, 12.0), lamp_material_name="Lamp"):
    """A closed 1 m box seen from inside (6 walls of n x n quads) and a small square lamp just
    below the ceiling: 12 n^2 + 2 triangles."""
    walls = Mesh("walls", 0)
    o = (0.0, 0.0, 0.0)
    walls.quad_grid(o, (0, 0, 1), (1, 0, 0), n)            # floor, normal +y
    walls.quad_grid((0, 1, 0), (1, 0, 0), (0, 0, 1), n)    # ceiling, normal -y
    walls.quad_grid(o, (1, 0, 0), (0, 1, 0), n)            # back wall z=0, normal +z
    walls.quad_grid((0, 0, 1), (0, 1, 0), (1, 0, 0), n)    # front wall z=1, normal -z
    walls.quad_grid(o, (0, 1, 0), (0, 0, 1), n)            # left wall x=0, normal +x
    walls.quad_grid((1, 0, 0), (0, 0, 1), (0, 1, 0), n)    # right wall x=1, normal -x
    light = Mesh("lamp", 1).quad_grid((0.4, 0.98, 0.4), (0.2, 0, 0), (0, 0, 0.2), 1)
    light.indices = [light.indices[i] for i in (0, 2, 1, 3, 5, 4)]  # face down
    materials = [material("Walls", (0.7, 0.6, 0.5)),
                 material(lamp_material_name, (0.8, 0.8, 0.8), emission=lamp)]
    return [walls, light], materials


def box_room(n=6, fmt="glb", **kw):
    meshes, materials = box_room_parts(n, **kw)
    doc, blob = gltf_document(meshes, materials)
    return glb_bytes(doc, blob) if fmt == "glb" else gltf_bytes(doc, blob)


def floor_with_lamp(n=10, emission=(10.0, 10.0, 10.0)):
    """A 2 m floor of n x n quads and an emissive quad 1 m above it facing down."""
    floor = Mesh("floor", 0).quad_grid((-1, 0, 1), (2, 0, 0), (0, 0, -2), n)
    lamp = Mesh("lamp", 1).quad_grid((-0.25, 1, -0.25), (0.5, 0, 0), (0, 0, 0.5), 1)
    materials = [material("Floor", (0.5, 0.5, 0.5)),
                 material("Lamp", (0.0, 0.0, 0.0), emission=emission)]
    doc, blob = gltf_document([floor, lamp], materials)
    return glb_bytes(doc, blob)


# ---- reading results ---------------------------------------------------------------------------

def read_glb(data):
    """(json document, BIN chunk bytes) of a GLB; raises ValueError when it is not one."""
    magic, version, length = struct.unpack_from("<III", data, 0)
    if magic != GLB_MAGIC or version != 2 or length != len(data):
        raise ValueError("not a GLB 2.0 container")
    offset, doc, blob = 12, None, b""
    while offset < len(data):
        size, kind = struct.unpack_from("<II", data, offset)
        chunk = data[offset + 8:offset + 8 + size]
        if kind == CHUNK_JSON:
            doc = json.loads(chunk)
        elif kind == CHUNK_BIN:
            blob = chunk
        offset += 8 + size
    return doc, blob


def read_float_accessor(doc, blob, index):
    acc = doc["accessors"][index]
    assert acc["componentType"] == 5126, "float accessor expected"
    width = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}[acc["type"]]
    view = doc["bufferViews"][acc["bufferView"]]
    start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
    stride = view.get("byteStride", 4 * width)
    values = []
    for i in range(acc["count"]):
        values.extend(struct.unpack_from("<%df" % width, blob, start + i * stride))
    return values


def irradiance(data):
    """Every _IRRADIANCE value of a baked GLB, in primitive order, as one flat list of floats."""
    doc, blob = read_glb(data)
    values = []
    for mesh in doc.get("meshes", []):
        for prim in mesh["primitives"]:
            if "_IRRADIANCE" in prim["attributes"]:
                values += read_float_accessor(doc, blob, prim["attributes"]["_IRRADIANCE"])
    return values
