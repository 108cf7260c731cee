// Internal to the bake exporter (gltf_export.h): reading an accessor's elements back from the
// edited document and the merged buffer, for the refined geometry, which combines the
// primitive's vertex attributes. The importer reads accessors from tinygltf's model
// (gltf_validate.h); the exporter works on the JSON document, so it checks the layout itself
// and shares only the component decoding.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "clusterbake/status.h"
#include "gltf_export_document.h"
#include "gltf_validate.h"

namespace clusterbake::exporter {

// One accessor's first elements, decoded from the document and the merged buffer: tightly
// packed, sparse substitution applied, zeros without a bufferView (glTF 2.0 section 3.6.2).
struct AccessorData {
    int component = 0;
    json type;
    bool normalized = false;
    size_t components = 0, element_bytes = 0;
    std::vector<uint8_t> bytes;  // `needed` elements

    const uint8_t* element(size_t i) const { return bytes.data() + i * element_bytes; }
    // Component c of element i (not for matrices, whose columns may be padded).
    float value(size_t i, size_t c) const {
        return gltf::load_component(element(i) + c * gltf::component_size(component), component,
                                    normalized);
    }
    bool is_matrix() const { return type.get<std::string>().rfind("MAT", 0) == 0; }
};

class AccessorReader {
public:
    AccessorReader(const json& doc, const std::vector<uint8_t>& bin) : doc_(doc), bin_(bin) {}

    // Elements [0, needed) of accessors[index]; its count must be at least `needed`.
    Status read(uint64_t index, size_t needed, AccessorData* out) const;

private:
    Status view_bytes(const json& index, const std::string& loc, std::span<const uint8_t>* out,
                      uint64_t* stride) const;
    Status read_sparse(const json& sparse, const std::string& loc, uint64_t count,
                       AccessorData* out) const;

    const json& doc_;
    const std::vector<uint8_t>& bin_;
};

}  // namespace clusterbake::exporter
