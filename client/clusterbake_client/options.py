"""Bake options: the server's keys (GET /v1/options), checked here for type only.

The server owns the keys, their ranges and defaults; the client checks that each value has
the right JSON type (a number, an integer, a bool, a string, an [r, g, b] list, an emission
object {material: [r, g, b]}, a list of probes) so that a typo'd value fails before an upload.
Keys the client does not know are passed through: the server answers 400 invalid_options with
``details.key`` for those.
"""

from __future__ import annotations

import json
import math
from numbers import Real
from typing import Any, Dict, Iterable, List, Mapping, Optional, Sequence

from .errors import BadOptions

__all__ = ["KNOWN_TYPES", "validate_options", "types_from_server", "parse_rgb",
           "parse_emission", "parse_key_json", "build_options"]

# The types GET /v1/options gave when this client was written; a server's own list, when it
# was fetched, takes precedence (types_from_server).
KNOWN_TYPES: Dict[str, str] = {
    "eps": "number", "oracle": "string", "sharp": "boolean", "mesh": "string",
    "vertex_values": "string", "vertex_rays": "integer", "output_refinement": "boolean",
    "double_sided": "string", "output": "string", "exposure": "number", "threads": "integer", "max_seconds": "number",
    "unlit": "boolean", "preview": "boolean", "preview_exr": "boolean",
    "preview_width": "integer", "preview_height": "integer", "probes": "probes",
    "probes_on_output": "boolean", "cluster_transfer": "string", "iteration": "string",
    "initial_linking": "string", "emission": "emission", "emission_scale": "rgb",
    "sky": "rgb", "light_scale": "number",
}


def _kind(server_type: str) -> str:
    """The check for one of the server's type strings ("object {material: [r, g, b]}"...)."""
    t = server_type.strip().lower()
    if t in ("number", "integer", "boolean", "string", "rgb"):
        return t
    if t.startswith("object"):
        return "emission"
    if t.startswith("array of [x, y, z"):
        return "probes"
    return "any"


def types_from_server(options_list: Iterable[Mapping[str, Any]]) -> Dict[str, str]:
    """{key: check} from the ``options`` array of GET /v1/options."""
    return {str(o["key"]): _kind(str(o.get("type", ""))) for o in options_list if "key" in o}


def _is_number(value: Any) -> bool:
    return isinstance(value, Real) and not isinstance(value, bool)


def _is_rgb(value: Any) -> bool:
    return (isinstance(value, (list, tuple)) and len(value) == 3 and
            all(_is_number(v) for v in value))


def _fail(key: str, expected: str, value: Any) -> BadOptions:
    shown = json.dumps(value, default=repr)
    if len(shown) > 80:
        shown = shown[:77] + "..."
    return BadOptions(f"{key}: expected {expected}, got {shown}", code="invalid_options",
                      details={"key": key, "local": True})


def _check(key: str, kind: str, value: Any) -> None:
    if kind == "number":
        if not _is_number(value):
            raise _fail(key, "a number", value)
    elif kind == "integer":
        ok = (_is_number(value) and math.isfinite(value) and float(value).is_integer())
        if not ok:
            raise _fail(key, "an integer", value)
    elif kind == "boolean":
        if not isinstance(value, bool):
            raise _fail(key, "true or false", value)
    elif kind == "string":
        if not isinstance(value, str):
            raise _fail(key, "a string", value)
    elif kind == "rgb":
        if not _is_rgb(value):
            raise _fail(key, "[r, g, b] (three numbers)", value)
    elif kind == "emission":
        if not isinstance(value, Mapping) or not all(
                isinstance(k, str) and _is_rgb(v) for k, v in value.items()):
            raise _fail(key, "an object {material name: [r, g, b]}", value)
    elif kind == "probes":
        if not isinstance(value, (list, tuple)) or not all(
                isinstance(p, (list, tuple)) and len(p) == 6 and all(_is_number(c) for c in p)
                for p in value):
            raise _fail(key, "a list of [x, y, z, nx, ny, nz]", value)


def validate_options(options: Mapping[str, Any],
                     types: Optional[Mapping[str, str]] = None) -> Dict[str, Any]:
    """A JSON-ready copy of `options` (tuples become lists), or BadOptions naming the first key
    whose value has the wrong type. `types` is {key: check} (default KNOWN_TYPES)."""
    table = KNOWN_TYPES if types is None else types
    clean: Dict[str, Any] = {}
    for key, value in options.items():
        if not isinstance(key, str):
            raise BadOptions(f"option keys are strings, got {key!r}", code="invalid_options",
                             details={"key": str(key), "local": True})
        _check(key, table.get(key, "any"), value)
        try:
            clean[key] = json.loads(json.dumps(value, allow_nan=True))
        except (TypeError, ValueError) as e:
            raise _fail(key, "a JSON value", value) from e
    return clean


# ---- command-line forms ------------------------------------------------------------------------

def parse_rgb(text: str, what: str = "colour") -> List[float]:
    """'R,G,B' -> [r, g, b] (BadOptions when it is not three numbers)."""
    parts = [p.strip() for p in text.split(",")]
    try:
        if len(parts) != 3:
            raise ValueError
        return [float(p) for p in parts]
    except ValueError:
        raise BadOptions(f"{what}: expected R,G,B (three numbers), got '{text}'",
                         code="invalid_options", details={"key": what, "local": True}) from None


def parse_emission(items: Sequence[str]) -> Dict[str, List[float]]:
    """['NAME=R,G,B', ...] -> {NAME: [r, g, b]}."""
    emission: Dict[str, List[float]] = {}
    for item in items:
        name, eq, rgb = item.rpartition("=")
        if not eq or not name:
            raise BadOptions(f"emission: expected NAME=R,G,B, got '{item}'",
                             code="invalid_options", details={"key": "emission", "local": True})
        emission[name] = parse_rgb(rgb, "emission")
    return emission


def parse_key_json(item: str) -> tuple:
    """'KEY=JSON' -> (key, value); a value that is not JSON is taken as a string."""
    key, eq, text = item.partition("=")
    if not eq or not key:
        raise BadOptions(f"expected KEY=JSON, got '{item}'", code="invalid_options",
                         details={"key": key, "local": True})
    try:
        return key, json.loads(text)
    except ValueError:
        return key, text


def build_options(eps: Optional[float] = None, sky: Optional[str] = None,
                  emission: Sequence[str] = (), option: Sequence[str] = (),
                  options_json: Optional[str] = None) -> Dict[str, Any]:
    """The options object of the command line's flags (later flags win over earlier ones:
    --options-json, then --option KEY=JSON, then --eps/--sky/--emission)."""
    options: Dict[str, Any] = {}
    if options_json:
        try:
            loaded = json.loads(options_json)
        except ValueError as e:
            raise BadOptions(f"--options-json is not JSON: {e}", code="invalid_options",
                             details={"local": True}) from e
        if not isinstance(loaded, dict):
            raise BadOptions("--options-json must be a JSON object", code="invalid_options",
                             details={"local": True})
        options.update(loaded)
    for item in option:
        key, value = parse_key_json(item)
        options[key] = value
    if eps is not None:
        options["eps"] = eps
    if sky is not None:
        options["sky"] = parse_rgb(sky, "sky")
    if emission:
        merged = dict(options.get("emission") or {})
        merged.update(parse_emission(emission))
        options["emission"] = merged
    return options
