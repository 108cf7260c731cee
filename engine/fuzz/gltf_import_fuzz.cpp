// libFuzzer harness for glTF import and the exporter's parse of the same file: any byte string
// must give a Status or a result, never a crash, hang, leak or out-of-range read (run under
// ASan/UBSan). Caps are small so that a short input cannot legitimately ask for gigabytes.
//
// Input framing: the main document (.gltf text or .glb), then optionally sidecar files, each
// introduced by the line "\n#sidecar NAME\n" and running to the next such line or the end:
//     {"asset":...,"buffers":[{"uri":"mesh.bin",...}]}
//     #sidecar mesh.bin
//     <bytes>
// NAME is a path relative to the scene's folder (kSceneDir, which exists only in memory).
// Without sidecars the document is imported in untrusted mode (the server's); with at least one,
// in trusted mode (the CLI's) with the sidecars as the only files there are, so the URI rules
// of a trusted import (relative, inside the scene's folder) are in effect. After an accepted
// import the exporter parses the document again, locates the Scene's objects in it and writes a
// baked GLB with constant vertex values, in the same mode. Seeds: engine/fuzz/seeds/ and
// .ci/fuzz-seeds.sh; dictionary: engine/fuzz/gltf.dict.
#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "clusterbake/gltf_export.h"
#include "clusterbake/gltf_import.h"
#include "clusterbake/log.h"
#include "clusterbake/sidecar_files.h"

namespace {

using namespace clusterbake;

constexpr std::string_view kSidecarMarker = "\n#sidecar ";
constexpr size_t kMaxSidecars = 8;
constexpr const char* kSceneDir = "fuzz-scene";
constexpr size_t kMaxBytes = size_t(1) << 20;

struct FramedInput {
    std::span<const uint8_t> document;
    SidecarFiles sidecars;
    bool trusted = false;  // at least one sidecar marker
};

FramedInput split_input(std::span<const uint8_t> input) {
    const std::string_view text(reinterpret_cast<const char*>(input.data()), input.size());
    FramedInput framed;
    size_t marker = text.find(kSidecarMarker);
    framed.document = input.first(marker == std::string_view::npos ? input.size() : marker);
    for (size_t files = 0; marker != std::string_view::npos && files < kMaxSidecars; ++files) {
        framed.trusted = true;
        const size_t name_begin = marker + kSidecarMarker.size();
        const size_t name_end = std::min(text.find('\n', name_begin), text.size());
        const size_t body_begin = std::min(name_end + 1, text.size());
        marker = files + 1 < kMaxSidecars ? text.find(kSidecarMarker, body_begin)
                                          : std::string_view::npos;
        const size_t body_end = marker == std::string_view::npos ? text.size() : marker;
        const std::string key = std::string(kSceneDir) + "/" +
                                std::string(text.substr(name_begin, name_end - name_begin));
        framed.sidecars[key].assign(input.begin() + ptrdiff_t(body_begin),
                                    input.begin() + ptrdiff_t(body_end));
    }
    return framed;
}

// The exporter's own parse of the document: vertex counts, then a bake with constant values.
void export_baked(const FramedInput& input, const Scene& scene) {
    Expected<std::vector<size_t>> counts = primitive_vertex_counts(input.document, scene);
    if (!counts) return;
    BakedVertexValues values;
    for (size_t count : *counts)
        values.objects.push_back({std::vector<Vec3f>(count, Vec3f(0.25f, 0.5f, 1.0f)),
                                  std::vector<Vec3f>(count, Vec3f(0.5f))});
    ExportOptions options;
    options.untrusted = !input.trusted;
    options.max_bytes = kMaxBytes;
    options.sidecar_files = input.trusted ? &input.sidecars : nullptr;
    Expected<ExportResult> baked = export_baked_glb(input.document, scene, values, options,
                                                    input.trusted ? kSceneDir : "");
    if (baked) {
        volatile size_t n = baked->glb.size();
        (void)n;
    }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    set_log_level(LogLevel::kQuiet);
    const FramedInput input = split_input(std::span<const uint8_t>(data, size));
    ImportOptions options;
    options.untrusted = !input.trusted;
    options.max_bytes = kMaxBytes;
    options.max_triangles = 100'000;
    options.sidecar_files = input.trusted ? &input.sidecars : nullptr;
    auto result = import_gltf_memory(input.document, options, input.trusted ? kSceneDir : "");
    if (result) export_baked(input, result->scene);
    return 0;
}
