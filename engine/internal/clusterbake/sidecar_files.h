// Sidecar files held in memory: the files a .gltf refers to (buffers, images) for a trusted
// import or export whose scene folder is not on disk (the fuzzer, tests). ImportOptions and
// ExportOptions take a pointer to one; null means the file system.
#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <string>
#include <vector>

namespace clusterbake {

// Keyed by the path the engine would open for a URI: base_dir + "/" + URI, or the URI alone
// when base_dir is empty (the importer opens the URI as tinygltf decodes its percent-escapes).
// A missing key is a missing file. The URI rules of a trusted import (gltf_import.h) are checked
// before any lookup, exactly as for files on disk.
using SidecarFiles = std::map<std::string, std::vector<uint8_t>, std::less<>>;

}  // namespace clusterbake
