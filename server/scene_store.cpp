#include "scene_store.h"

#include <algorithm>

#include "sha256.h"

namespace clusterbake::server {

SceneStore::SceneStore(Store& store, CacheJanitor& janitor, ImportSettings import_settings,
                       size_t memory_entries)
    : store_(store),
      janitor_(janitor),
      import_settings_(std::move(import_settings)),
      memory_entries_(std::max<size_t>(1, memory_entries)) {}

std::string SceneStore::id_of(std::span<const uint8_t> bytes) { return sha256_hex(bytes, 32); }

bool SceneStore::is_id(std::string_view text) {
    return text.size() == 32 && std::all_of(text.begin(), text.end(), [](char c) {
               return (c >= '0' && c <= '9') || (c >= 'a' && c <= 'f');
           });
}

std::optional<SceneStore::Entry> SceneStore::cached(const std::string& id) {
    const std::lock_guard<std::mutex> lock(mutex_);
    auto it = std::find_if(recent_.begin(), recent_.end(),
                           [&](const Entry& e) { return e.id == id; });
    if (it == recent_.end()) return std::nullopt;
    recent_.splice(recent_.begin(), recent_, it);
    // Used from memory: the files must look used too, or eviction would take them first.
    janitor_.touch(store_.where(file_name(id)));
    if (it->hierarchy) janitor_.touch(info(*it->hierarchy).location);
    return *it;
}

Status SceneStore::add(const std::string& id, std::shared_ptr<const ImportedScene> scene,
                       HierarchyHandle hierarchy) {
    const std::string name = file_name(id);
    Expected<std::optional<std::vector<uint8_t>>> existing = store_.get(name);
    // The same id is the same bytes: write them only when they are not there (or unreadable).
    if (!existing || !*existing) {
        if (Status s = store_.put(name, *scene->original); !s) return s;
    }
    const std::lock_guard<std::mutex> lock(mutex_);
    keep({id, std::move(scene), std::move(hierarchy), nullptr});
    return Status::ok();
}

Expected<std::optional<SceneStore::Entry>> SceneStore::find(const std::string& id) {
    if (!is_id(id)) return std::optional<Entry>();
    if (std::optional<Entry> entry = cached(id)) return entry;
    Expected<std::optional<std::vector<uint8_t>>> bytes = store_.get(file_name(id));
    if (!bytes) return bytes.status();
    if (!*bytes) return std::optional<Entry>();
    ImportSettings settings = import_settings_;
    settings.name = "scene " + id;
    Expected<ImportedScene> imported = import_scene(std::move(**bytes), settings);
    if (!imported) return imported.status();
    Entry entry{id, std::make_shared<const ImportedScene>(std::move(*imported)), nullptr, nullptr};
    const std::lock_guard<std::mutex> lock(mutex_);
    keep(entry);
    return std::optional<Entry>(entry);
}

void SceneStore::remember_hierarchy(const std::string& id, HierarchyHandle hierarchy) {
    const std::lock_guard<std::mutex> lock(mutex_);
    for (Entry& entry : recent_)
        if (entry.id == id) entry.hierarchy = hierarchy;
}

void SceneStore::remember_links(const std::string& id, std::shared_ptr<const RelightLinks> links) {
    const std::lock_guard<std::mutex> lock(mutex_);
    for (Entry& entry : recent_)
        if (entry.id == id) entry.links = links;
    drop_old_links();
}

void SceneStore::drop_old_links() {
    size_t rank = 0;
    for (Entry& entry : recent_)
        if (rank++ >= kLinkEntries) entry.links.reset();
}

Expected<bool> SceneStore::remove(const std::string& id) {
    if (!is_id(id)) return false;
    bool known = false;
    {
        const std::lock_guard<std::mutex> lock(mutex_);
        const size_t before = recent_.size();
        recent_.remove_if([&](const Entry& e) { return e.id == id; });
        known = recent_.size() != before;
    }
    Expected<std::optional<std::vector<uint8_t>>> bytes = store_.get(file_name(id));
    if (bytes && *bytes) known = true;
    if (known) {
        if (Status s = store_.remove(file_name(id)); !s) return s;
    }
    return known;
}

void SceneStore::keep(Entry entry) {
    recent_.remove_if([&](const Entry& e) { return e.id == entry.id; });
    recent_.push_front(std::move(entry));
    while (recent_.size() > memory_entries_) recent_.pop_back();
    drop_old_links();
}

}  // namespace clusterbake::server
