// Scenes uploaded once (POST /v1/scenes) and re-lit by id (DESIGN.md 7). A scene's id is the
// content hash of its bytes; the bytes are kept in the Store as "<id>.scene" (so an id outlives
// a restart: it is re-imported from there on demand), the last few imported scenes and their
// prepared hierarchies also in memory, so a re-light costs a solve and nothing else.
#pragma once

#include <cstddef>
#include <list>
#include <memory>
#include <mutex>
#include <optional>
#include <span>
#include <string>
#include <string_view>

#include "cache_janitor.h"
#include "clusterbake/clusterbake.h"

namespace clusterbake::server {

class SceneStore {
public:
    struct Entry {
        std::string id;
        std::shared_ptr<const ImportedScene> scene;
        HierarchyHandle hierarchy;  // null until one has been prepared
        // The last bake's solved links, to re-light from (bake(): Relight); null if none. Kept
        // for the kLinkEntries most recently used scenes only: they cost memory (16 bytes a
        // link, 17M links on the gas station at eps 0.3).
        std::shared_ptr<const RelightLinks> links;
    };
    static constexpr size_t kLinkEntries = 2;

    // `import_settings` (untrusted, caps) apply when a stored scene is imported again.
    SceneStore(Store& store, CacheJanitor& janitor, ImportSettings import_settings,
               size_t memory_entries = 8);

    // The id of a scene's bytes: 32 hex digits of their SHA-256.
    static std::string id_of(std::span<const uint8_t> bytes);
    // True for something shaped like an id; anything else is refused before it names a file.
    static bool is_id(std::string_view text);
    static std::string file_name(const std::string& id) { return id + ".scene"; }

    // The in-memory entry of `id`, marked most recently used; nullopt when not in memory.
    std::optional<Entry> cached(const std::string& id);
    // Keeps `scene` (imported from bytes whose id is `id`): its bytes in the store, unless
    // there already, and the entry in memory. kIoError when the store cannot be written.
    Status add(const std::string& id, std::shared_ptr<const ImportedScene> scene,
               HierarchyHandle hierarchy);
    // The scene of `id`: from memory, or imported again from the store; nullopt when there is
    // no such scene. An error when the stored bytes cannot be read or no longer import.
    Expected<std::optional<Entry>> find(const std::string& id);
    // Keeps the hierarchy a bake prepared for a stored scene, for the next re-light.
    void remember_hierarchy(const std::string& id, HierarchyHandle hierarchy);
    // Keeps the links a bake of a stored scene solved, for the next re-light.
    void remember_links(const std::string& id, std::shared_ptr<const RelightLinks> links);
    // Forgets the scene in memory and in the store; false when there was none. Its hierarchy
    // file stays: other scenes of the same geometry share it, and eviction ages it out.
    Expected<bool> remove(const std::string& id);

private:
    void keep(Entry entry);  // mutex_ held; most recent first, the oldest dropped
    void drop_old_links();   // mutex_ held; links beyond the kLinkEntries most recent

    Store& store_;
    CacheJanitor& janitor_;
    const ImportSettings import_settings_;
    const size_t memory_entries_;
    std::mutex mutex_;
    std::list<Entry> recent_;  // most recently used first
};

}  // namespace clusterbake::server
