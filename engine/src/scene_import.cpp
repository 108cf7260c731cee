// import_scene (clusterbake.h): the bytes are read once and kept for the export.
#include <chrono>
#include <filesystem>
#include <memory>

#include "clusterbake/clusterbake.h"
#include "clusterbake/gltf_import.h"
#include "read_file.h"

namespace clusterbake {

Expected<ImportedScene> import_scene(std::vector<uint8_t> bytes, const ImportSettings& settings) {
    const auto start = std::chrono::steady_clock::now();
    ImportOptions options;
    options.untrusted = settings.untrusted;
    options.max_bytes = settings.max_bytes;
    options.max_triangles = settings.max_triangles;
    options.allow_external_uris = settings.allow_external_uris;
    if (bytes.size() > settings.max_bytes)
        return Status(StatusCode::kTooLarge, settings.name + ": " + std::to_string(bytes.size()) +
                                                 " bytes, over the cap of " +
                                                 std::to_string(settings.max_bytes) + " bytes");
    Expected<ImportResult> imported = import_gltf_memory(
        bytes, options, settings.untrusted ? std::string() : settings.base_dir);
    if (!imported)  // the scene's name, then the located fault
        return Status(imported.status().code(),
                      settings.name + ": " + imported.status().message());
    ImportedScene out;
    out.scene = std::move(imported->scene);
    out.dropped_triangles = imported->dropped_triangles;
    out.warnings = std::move(imported->warnings);
    out.settings = settings;
    if (out.scene.triangle_count() == 0)
        return Status(StatusCode::kNothingToBake,
                      settings.name + ": no triangles left to bake (" +
                          std::to_string(out.dropped_triangles) + " dropped)");
    out.original = std::make_shared<const std::vector<uint8_t>>(std::move(bytes));
    out.seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    return out;
}

Expected<ImportedScene> import_scene_file(const std::string& path, ImportSettings settings) {
    Expected<std::vector<uint8_t>> bytes = detail::read_whole_file(path, settings.max_bytes);
    if (!bytes) return bytes.status();
    settings.name = path;
    settings.base_dir = std::filesystem::path(path).parent_path().string();
    return import_scene(std::move(*bytes), settings);
}

}  // namespace clusterbake
