// Internal to the bake exporter (gltf_export.h): the original file as an editable JSON document,
// the helpers every part of the export reads it with, and the Scene's objects located in it.
// The exporter edits this document and never a parsed model, so whatever it does not touch
// (unknown properties, extension payloads, number values) is written back exactly.
// Not a public header: it exposes nlohmann::json.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "clusterbake/scene.h"
#include "clusterbake/status.h"

// The exporter's internals (gltf_export_*.h), split over files by concern but one unit of work:
// nothing outside gltf_export*.cpp uses them.
namespace clusterbake::exporter {

using nlohmann::json;

// glTF 2.0's componentType and bufferView target codes.
constexpr int kUnsignedShort = 5123, kUnsignedInt = 5125, kFloat = 5126;
constexpr int kArrayBuffer = 34962, kElementArrayBuffer = 34963;

Status invalid(std::string message);

// "array[i]", for messages that locate a fault in the document.
std::string at(const char* array, size_t i);

// doc[key] when it is an array, else an empty array (absent glTF arrays are empty).
const json& array_of(const json& doc, const char* key);

// A non-negative integer, or false.
bool to_index(const json& value, uint64_t* out);

// A non-negative integer property, or false.
bool get_index(const json& object, const char* key, uint64_t* out);

// Zero bytes appended up to the next multiple of `alignment`.
void align(std::vector<uint8_t>& bin, size_t alignment);

// The parsed original.
struct Document {
    json doc;
    std::span<const uint8_t> glb_bin;  // the GLB BIN chunk, empty for .gltf text
    bool glb = false;
};

// The JSON of a GLB or of .gltf text; kTooLarge over max_bytes, kInvalidInput when malformed.
Expected<Document> load_document(std::span<const uint8_t> bytes, size_t max_bytes);

// One Scene object located in the document.
struct ObjectRef {
    size_t node = 0, mesh = 0, primitive = 0;
    size_t vertex_count = 0;
};

// out[i] for scene.objects[i]; kInvalidInput, located, when the scene does not match the file.
Status locate_objects(const json& doc, const Scene& scene, std::vector<ObjectRef>* out);

}  // namespace clusterbake::exporter
