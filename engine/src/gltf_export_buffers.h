// Internal to the bake exporter (gltf_export.h): every buffer of the input merged into the one
// GLB buffer, and images in external files embedded, so the output GLB stands alone. External
// files are read as the importer read them (trusted mode only), under the same byte cap.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "clusterbake/gltf_export.h"
#include "clusterbake/status.h"
#include "gltf_export_document.h"

namespace clusterbake::exporter {

// Reads the files behind external URIs, counting their bytes against options.max_bytes
// together with the `already_read` input.
class Reader {
public:
    Reader(const ExportOptions& options, std::string base_dir, size_t already_read)
        : options_(options), base_dir_(std::move(base_dir)), read_(already_read) {}

    // The bytes behind an external URI (trusted mode only), resolved exactly as the importer
    // resolves them: tinygltf 2.7 percent-decodes the URI (and reads '+' as a space), then joins
    // base_dir + "/" + it as strings, so the exporter reads the very files the Scene was made
    // from.
    Status read_external(const std::string& uri, const std::string& loc,
                         std::vector<uint8_t>* out);

private:
    const ExportOptions& options_;
    std::string base_dir_;
    size_t read_;
};

// Merges every buffer into `bin` (the future GLB buffer 0) and rebases the bufferViews. Each
// buffer starts 8-byte aligned, which keeps every accessor's component alignment (glTF requires
// offsets to be multiples of the component size, at most 4, relative to the buffer).
Status merge_buffers(Document& d, Reader& reader, std::vector<uint8_t>* bin);

// Images in external files go into the BIN chunk so the output stands alone; one of unknown type
// keeps its URI, with a warning.
Status embed_images(json& doc, Reader& reader, std::vector<uint8_t>* bin,
                    std::vector<std::string>* warnings);

}  // namespace clusterbake::exporter
