// The file name tinygltf 2.7 opens for a glTF URI, for every check and read of external files
// (the importer's URI rules, the exporter's reads), so that each reasons about the very file the
// parser reads.
#pragma once

#include <string>

namespace clusterbake::detail {

// tinygltf's dlib::urldecode: "%XY" is the byte 0xXY, a non-hex digit counting as 0, and '+'
// is a space.
std::string tinygltf_decoded_uri(const std::string& uri);

}  // namespace clusterbake::detail
