// The buffer merge (gltf_export_buffers.h): the input's buffers (GLB BIN chunk, data: URIs,
// external files) concatenated into the one GLB buffer with the bufferViews rebased, and external
// images embedded as bufferViews.
#include "gltf_export_buffers.h"

#include <algorithm>
#include <cctype>
#include <filesystem>
#include <fstream>
#include <initializer_list>
#include <utility>

#include <tiny_gltf.h>

#include "gltf_uri.h"

namespace clusterbake::exporter {
namespace {

std::string sniff_mime(std::span<const uint8_t> b, const std::string& uri) {
    auto starts = [&](std::initializer_list<uint8_t> magic, size_t at = 0) {
        if (b.size() < at + magic.size()) return false;
        return std::equal(magic.begin(), magic.end(), b.begin() + ptrdiff_t(at));
    };
    if (starts({0x89, 'P', 'N', 'G'})) return "image/png";
    if (starts({0xFF, 0xD8, 0xFF})) return "image/jpeg";
    if (starts({'R', 'I', 'F', 'F'}) && starts({'W', 'E', 'B', 'P'}, 8)) return "image/webp";
    if (starts({0xAB, 'K', 'T', 'X', ' ', '2', '0'})) return "image/ktx2";
    std::string ext = std::filesystem::path(uri).extension().string();
    std::transform(ext.begin(), ext.end(), ext.begin(), [](char c) { return char(std::tolower(c)); });
    if (ext == ".dds") return "image/vnd-ms.dds";
    return "";
}

}  // namespace

Status Reader::read_external(const std::string& uri, const std::string& loc,
                             std::vector<uint8_t>* out) {
    if (options_.untrusted)
        return invalid(loc + ": external URI \"" + uri +
                       "\" refused: untrusted input must be a GLB or use data: URIs only");
    if (uri.find("://") != std::string::npos)
        return {StatusCode::kUnsupported, loc + ": URI \"" + uri + "\" is not a file path"};
    const std::string name = detail::tinygltf_decoded_uri(uri);
    std::string joined = name;
    if (!base_dir_.empty())
        joined = base_dir_.back() == '/' ? base_dir_ + name : base_dir_ + "/" + name;
    const auto over_cap = [&](uintmax_t size) {
        return size > options_.max_bytes - std::min(options_.max_bytes, read_);
    };
    const auto too_large = [&](const std::string& path) -> Status {
        return {StatusCode::kTooLarge, loc + ": " + path +
                                           ": input and external files exceed the cap of " +
                                           std::to_string(options_.max_bytes) + " bytes"};
    };
    if (options_.sidecar_files) {
        const auto file = options_.sidecar_files->find(joined);
        if (file == options_.sidecar_files->end())
            return {StatusCode::kIoError, loc + ": cannot read " + joined + ": no such file"};
        if (over_cap(file->second.size())) return too_large(joined);
        out->assign(file->second.begin(), file->second.end());
        read_ += out->size();
        return Status::ok();
    }
    const std::filesystem::path path(joined);
    std::error_code ec;
    const uintmax_t size = std::filesystem::file_size(path, ec);
    if (ec)
        return {StatusCode::kIoError,
                loc + ": cannot read " + path.string() + ": " + ec.message()};
    if (over_cap(size)) return too_large(path.string());
    std::ifstream in(path, std::ios::binary);
    out->resize(size_t(size));
    if (!in || !in.read(reinterpret_cast<char*>(out->data()), std::streamsize(size)))
        return {StatusCode::kIoError, loc + ": cannot read " + path.string()};
    read_ += size_t(size);
    return Status::ok();
}

Status merge_buffers(Document& d, Reader& reader, std::vector<uint8_t>* bin) {
    json& doc = d.doc;
    const json buffers = array_of(doc, "buffers");
    std::vector<size_t> base(buffers.size());
    for (size_t i = 0; i < buffers.size(); ++i) {
        const std::string loc = at("buffers", i);
        const json& b = buffers[i];
        uint64_t length = 0;
        if (!get_index(b, "byteLength", &length))
            return invalid(loc + ".byteLength: missing or negative");
        std::vector<uint8_t> external;
        std::span<const uint8_t> data;
        const auto uri = b.find("uri");
        if (uri == b.end()) {
            if (i != 0 || !d.glb)
                return invalid(loc + ": no uri, and only a GLB's buffers[0] may omit it");
            data = d.glb_bin;
        } else if (!uri->is_string()) {
            return invalid(loc + ".uri: not a string");
        } else if (const std::string u = uri->get<std::string>(); u.rfind("data:", 0) == 0) {
            // The importer read it with tinygltf's decoder; so does the exporter.
            std::string mime;
            if (!tinygltf::IsDataURI(u) || !tinygltf::DecodeDataURI(&external, mime, u, 0, false))
                return invalid(loc + ".uri: not a base64 data: URI tinygltf can read");
            data = external;
        } else {
            if (Status s = reader.read_external(u, loc + ".uri", &external); !s) return s;
            data = external;
        }
        if (data.size() < length)
            return invalid(loc + ": " + std::to_string(data.size()) + " bytes of data for a " +
                           "byteLength of " + std::to_string(length));
        align(*bin, 8);
        base[i] = bin->size();
        bin->insert(bin->end(), data.begin(), data.begin() + ptrdiff_t(length));
    }

    auto rebase = [&](json& view, const std::string& loc) -> Status {
        uint64_t buffer = 0, offset = 0;
        if (!get_index(view, "buffer", &buffer) || buffer >= buffers.size())
            return invalid(loc + ".buffer: missing or out of range");
        if (view.contains("byteOffset") && !get_index(view, "byteOffset", &offset))
            return invalid(loc + ".byteOffset: not a non-negative integer");
        view["buffer"] = 0;
        view["byteOffset"] = base[buffer] + offset;
        return Status::ok();
    };
    if (doc.contains("bufferViews") && doc["bufferViews"].is_array()) {
        json& views = doc["bufferViews"];
        for (size_t i = 0; i < views.size(); ++i) {
            if (Status s = rebase(views[i], at("bufferViews", i)); !s) return s;
            // EXT_meshopt_compression keeps the compressed bytes' location in the extension.
            json* ext = nullptr;
            if (views[i].contains("extensions") && views[i]["extensions"].is_object() &&
                views[i]["extensions"].contains("EXT_meshopt_compression"))
                ext = &views[i]["extensions"]["EXT_meshopt_compression"];
            if (ext && ext->is_object())
                if (Status s = rebase(*ext, at("bufferViews", i) +
                                                ".extensions.EXT_meshopt_compression");
                    !s)
                    return s;
        }
    }
    // buffers[0] keeps its own name, extras and extensions; the others' are merged away.
    if (!buffers.empty()) {
        json first = buffers[0];
        first.erase("uri");
        doc["buffers"] = json::array({first});
    }
    return Status::ok();
}

Status embed_images(json& doc, Reader& reader, std::vector<uint8_t>* bin,
                    std::vector<std::string>* warnings) {
    if (!doc.contains("images") || !doc["images"].is_array()) return Status::ok();
    json& images = doc["images"];
    for (size_t i = 0; i < images.size(); ++i) {
        json& image = images[i];
        const std::string loc = at("images", i);
        if (!image.is_object() || !image.contains("uri")) continue;
        if (!image["uri"].is_string()) return invalid(loc + ".uri: not a string");
        const std::string uri = image["uri"];
        if (uri.rfind("data:", 0) == 0) continue;  // valid in a GLB as it is
        std::vector<uint8_t> bytes;
        if (Status s = reader.read_external(uri, loc + ".uri", &bytes); !s) return s;
        std::string mime = image.contains("mimeType") && image["mimeType"].is_string()
                               ? image["mimeType"].get<std::string>()
                               : sniff_mime(bytes, uri);
        if (mime.empty()) {
            // glTF requires mimeType with a bufferView; without one, keep the reference.
            warnings->push_back(loc + ": \"" + uri + "\" is of unknown type; kept as an " +
                                "external URI (relative to the output file)");
            continue;
        }
        align(*bin, 4);
        doc["bufferViews"].push_back(
            {{"buffer", 0}, {"byteOffset", bin->size()}, {"byteLength", bytes.size()}});
        bin->insert(bin->end(), bytes.begin(), bytes.end());
        image.erase("uri");
        image["bufferView"] = doc["bufferViews"].size() - 1;
        image["mimeType"] = mime;
    }
    return Status::ok();
}

}  // namespace clusterbake::exporter
