// glTF 2.0 import: parse (tinygltf), validate (gltf_validate.h: our own range checks), and
// flatten the default scene into world-space triangles (scene.h).
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "clusterbake/scene.h"
#include "clusterbake/sidecar_files.h"
#include "clusterbake/status.h"

namespace clusterbake {

struct ImportOptions {
    // Untrusted mode (the server's): only GLB or .gltf with data: URIs; no file-system access for
    // external buffers or images; the caps below enforced. The CLI uses trusted mode, where a
    // .gltf may reference files beside it.
    bool untrusted = false;
    size_t max_bytes = size_t(512) << 20;      // input size cap (default 512 MiB)
    size_t max_triangles = size_t(20'000'000); // drawn triangles cap, counted before dropping
    // Trusted mode: a buffer or image URI must be relative and stay inside the scene's folder
    // (after "..", percent-escapes and symbolic links); an absolute path or a URI with a scheme
    // other than data: is refused. True allows relative URIs that leave the folder.
    bool allow_external_uris = false;
    // Trusted mode: when set, external files are read from this map instead of the file system
    // (sidecar_files.h); the URI rules above still apply. Not owned; must outlive the call.
    const SidecarFiles* sidecar_files = nullptr;
};

struct ImportResult {
    Scene scene;
    size_t dropped_triangles = 0;       // degenerate, zero-area or non-finite triangles
    std::vector<std::string> warnings;  // each a located, human-readable sentence
};

// Reads a .glb or .gltf file. External files are resolved beside it unless options.untrusted.
Expected<ImportResult> import_gltf_file(const std::string& path, const ImportOptions& options = {});

// Reads a .glb or .gltf held in memory (an upload). External URIs are refused in untrusted mode;
// in trusted mode they resolve relative to base_dir.
Expected<ImportResult> import_gltf_memory(std::span<const uint8_t> bytes,
                                          const ImportOptions& options = {},
                                          const std::string& base_dir = "");

}  // namespace clusterbake
