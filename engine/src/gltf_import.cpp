// glTF 2.0 import: sniff and pre-check the container, parse with tinygltf (file access through
// our own callbacks), validate (gltf_validate.h), then flatten the default scene into world-space
// triangles, materials (DESIGN.md section 3), punctual lights and a camera.
#include "clusterbake/gltf_import.h"

#include <sys/stat.h>

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <cstring>
#include <exception>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <set>
#include <sstream>

#include <nlohmann/json.hpp>

#include "glb_container.h"
#include "gltf_uri.h"
#include "gltf_validate.h"
#include "read_file.h"

namespace clusterbake {
namespace {

// A texture is decoded (RGBA, 8 or 16 bit) only to take its mean; cap its size so a small
// compressed image cannot claim gigabytes. 2^25 texels = e.g. 8192 x 4096.
constexpr uint64_t kMaxTexturePixels = uint64_t(1) << 25;

Status invalid(std::string message) { return {StatusCode::kInvalidInput, std::move(message)}; }

std::string trim(std::string s) {
    while (!s.empty() && (s.back() == '\n' || s.back() == '\r' || s.back() == ' ')) s.pop_back();
    return s;
}

// Splits tinygltf's newline-separated messages into warnings.
void add_lines(const std::string& text, const std::string& prefix,
               std::vector<std::string>* out) {
    std::istringstream in(text);
    std::string line;
    while (std::getline(in, line))
        if (!trim(line).empty()) out->push_back(prefix + trim(line));
}

// ---- file access -----------------------------------------------------------------------------

// State shared with tinygltf's callbacks (through their user_data pointer).
struct LoadContext {
    bool untrusted = false;
    size_t max_bytes = 0;
    size_t bytes_read = 0;                 // input plus external files so far
    const SidecarFiles* sidecar_files = nullptr;  // when set, the only files there are
    std::string folder;                    // base_dir + "/", or "" for the current directory
    bool too_large = false;
    std::vector<std::string> refused;      // external paths refused in untrusted mode
    std::map<int, std::vector<unsigned char>> encoded_images;  // image index -> PNG/JPEG bytes

    void refuse(const std::string& path) {
        if (std::find(refused.begin(), refused.end(), path) == refused.end())
            refused.push_back(path);
    }
};

bool fs_file_exists(const std::string& path, void* user) {
    auto* ctx = static_cast<LoadContext*>(user);
    if (ctx->untrusted) {
        ctx->refuse(path);
        return false;
    }
    // tinygltf looks in base_dir, then in "." (the process's directory): a file missing beside
    // the scene must not be taken from wherever the tool runs.
    if (path.rfind(ctx->folder, 0) != 0) return false;
    if (ctx->sidecar_files) return ctx->sidecar_files->count(path) > 0;
    struct stat st {};
    return ::stat(path.c_str(), &st) == 0 && S_ISREG(st.st_mode);
}

// tinygltf's default expands paths with wordexp(), i.e. shell expansion of a file name taken
// from the glTF: never do that, even for trusted input.
std::string fs_expand_path(const std::string& path, void*) { return path; }

// False, with too_large set, when `size` more bytes would take the input over the cap.
bool fits_cap(LoadContext* ctx, uintmax_t size, std::string* err) {
    if (size <= ctx->max_bytes - std::min(ctx->max_bytes, ctx->bytes_read)) return true;
    ctx->too_large = true;
    if (err) *err = "over the input cap";
    return false;
}

bool fs_read_file(std::vector<unsigned char>* out, std::string* err, const std::string& path,
                  void* user) {
    auto* ctx = static_cast<LoadContext*>(user);
    if (ctx->untrusted) {
        ctx->refuse(path);
        if (err) *err = "file access is disabled for untrusted input";
        return false;
    }
    if (ctx->sidecar_files) {
        const auto file = ctx->sidecar_files->find(path);
        if (file == ctx->sidecar_files->end()) {
            if (err) *err = "no such file";
            return false;
        }
        if (!fits_cap(ctx, file->second.size(), err)) return false;
        out->assign(file->second.begin(), file->second.end());
        ctx->bytes_read += out->size();
        return true;
    }
    std::error_code ec;
    const uintmax_t size = std::filesystem::file_size(path, ec);
    if (ec) {
        if (err) *err = ec.message();
        return false;
    }
    if (!fits_cap(ctx, size, err)) return false;
    std::ifstream in(path, std::ios::binary);
    out->resize(size_t(size));
    if (!in || !in.read(reinterpret_cast<char*>(out->data()), std::streamsize(size))) {
        if (err) *err = "read failed";
        return false;
    }
    ctx->bytes_read += size_t(size);
    return true;
}

bool fs_write_file(std::string* err, const std::string&, const std::vector<unsigned char>&,
                   void*) {
    if (err) *err = "the importer never writes files";
    return false;
}

// Keeps an image's encoded bytes instead of decoding it: we only need the mean of the few
// images used as base colour or emissive textures, and decoding happens after validation, with
// a size cap. Images in a bufferView are not touched here at all: tinygltf does not check that
// view's range before calling us, so those bytes are read only after validation.
bool keep_encoded_image(tinygltf::Image* image, const int index, std::string*, std::string*,
                        int, int, const unsigned char* bytes, int size, void* user) {
    auto* ctx = static_cast<LoadContext*>(user);
    if (image->bufferView < 0 && bytes != nullptr && size > 0)
        ctx->encoded_images[index].assign(bytes, bytes + size);
    return true;
}

// ---- required extensions ---------------------------------------------------------------------

bool is_supported_extension(const std::string& name) {
    return name == "KHR_mesh_quantization" || name == "KHR_materials_emissive_strength" ||
           name == "KHR_lights_punctual";
}

// Extensions that change neither geometry nor diffuse lighting: a file requiring one still
// bakes correctly without it (textures fall back to their factors).
bool is_cosmetic_extension(const std::string& name) {
    static const std::set<std::string> cosmetic = {
        "MSFT_texture_dds", "KHR_texture_basisu", "EXT_texture_webp", "EXT_texture_avif",
        "KHR_texture_transform", "KHR_xmp_json_ld", "MSFT_lod", "MSFT_packing_normalRoughnessMetallic",
        "MSFT_packing_occlusionRoughnessMetallic"};
    return cosmetic.count(name) > 0 || name.rfind("KHR_materials_", 0) == 0;
}

// tinygltf 2.7.0 records extensionsRequired without refusing any (checked by the
// GltfImport.RequiredDdsExtensionOnlyWarns test), so the policy is applied here, after parsing,
// from model.extensionsRequired. Anything not known to be harmless is refused: an unknown
// required extension may change geometry (compression, instancing) and a silent wrong bake is
// worse than a clear error.
Status check_required_extensions(const tinygltf::Model& model,
                                 std::vector<std::string>* warnings) {
    for (size_t i = 0; i < model.extensionsRequired.size(); ++i) {
        const std::string& name = model.extensionsRequired[i];
        const std::string loc = "extensionsRequired[" + std::to_string(i) + "]";
        if (is_supported_extension(name)) continue;
        if (is_cosmetic_extension(name)) {
            warnings->push_back(loc + ": required extension " + name +
                                " ignored (it changes neither geometry nor lighting)");
            continue;
        }
        return {StatusCode::kUnsupported,
                loc + ": required extension " + name + " is not supported"};
    }
    return Status::ok();
}

// ---- transforms ------------------------------------------------------------------------------

// Column-major 4x4, as glTF stores matrices; double so deep hierarchies do not drift.
struct Mat4 {
    std::array<double, 16> m{1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};

    double& at(int row, int col) { return m[size_t(col * 4 + row)]; }
    double at(int row, int col) const { return m[size_t(col * 4 + row)]; }

    Mat4 operator*(const Mat4& b) const {
        Mat4 r;
        for (int i = 0; i < 4; ++i)
            for (int j = 0; j < 4; ++j) {
                double s = 0;
                for (int k = 0; k < 4; ++k) s += at(i, k) * b.at(k, j);
                r.at(i, j) = s;
            }
        return r;
    }
    Vec3f point(Vec3f p) const {
        return {float(at(0, 0) * p.x + at(0, 1) * p.y + at(0, 2) * p.z + at(0, 3)),
                float(at(1, 0) * p.x + at(1, 1) * p.y + at(1, 2) * p.z + at(1, 3)),
                float(at(2, 0) * p.x + at(2, 1) * p.y + at(2, 2) * p.z + at(2, 3))};
    }
    Vec3f vector(Vec3f v) const {
        return {float(at(0, 0) * v.x + at(0, 1) * v.y + at(0, 2) * v.z),
                float(at(1, 0) * v.x + at(1, 1) * v.y + at(1, 2) * v.z),
                float(at(2, 0) * v.x + at(2, 1) * v.y + at(2, 2) * v.z)};
    }
    double determinant3() const {
        return at(0, 0) * (at(1, 1) * at(2, 2) - at(1, 2) * at(2, 1)) -
               at(0, 1) * (at(1, 0) * at(2, 2) - at(1, 2) * at(2, 0)) +
               at(0, 2) * (at(1, 0) * at(2, 1) - at(1, 1) * at(2, 0));
    }
};

// The node's local transform: its matrix, or T * R * S (glTF 2.0 section 3.5.3).
Mat4 local_transform(const tinygltf::Node& node) {
    Mat4 r;
    if (node.matrix.size() == 16) {
        std::copy(node.matrix.begin(), node.matrix.end(), r.m.begin());
        return r;
    }
    double qx = 0, qy = 0, qz = 0, qw = 1;
    if (node.rotation.size() == 4) {
        qx = node.rotation[0], qy = node.rotation[1], qz = node.rotation[2],
        qw = node.rotation[3];
        // Exporters write slightly non-unit quaternions; a zero one means no rotation.
        const double len = std::sqrt(qx * qx + qy * qy + qz * qz + qw * qw);
        if (len > 0) qx /= len, qy /= len, qz /= len, qw /= len;
        else qw = 1;
    }
    double s[3] = {1, 1, 1};
    if (node.scale.size() == 3) s[0] = node.scale[0], s[1] = node.scale[1], s[2] = node.scale[2];
    const double rot[3][3] = {
        {1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qz * qw), 2 * (qx * qz + qy * qw)},
        {2 * (qx * qy + qz * qw), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qx * qw)},
        {2 * (qx * qz - qy * qw), 2 * (qy * qz + qx * qw), 1 - 2 * (qx * qx + qy * qy)}};
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) r.at(i, j) = rot[i][j] * s[j];
    if (node.translation.size() == 3)
        for (int i = 0; i < 3; ++i) r.at(i, 3) = node.translation[size_t(i)];
    return r;
}

struct Instance {
    int node;
    Mat4 world;
};

// The default scene's nodes in depth-first pre-order with world matrices. Iterative: a chain of
// thousands of nodes must not overflow the stack. The validator guarantees a forest.
std::vector<Instance> flatten_nodes(const tinygltf::Model& model) {
    std::vector<int> roots;
    const int scene = model.defaultScene >= 0 ? model.defaultScene
                                              : (model.scenes.empty() ? -1 : 0);
    if (scene >= 0) {
        roots = model.scenes[size_t(scene)].nodes;
    } else {
        // No scenes: every parentless node is a root (glTF leaves this to the application).
        std::vector<bool> is_child(model.nodes.size(), false);
        for (const tinygltf::Node& n : model.nodes)
            for (int c : n.children) is_child[size_t(c)] = true;
        for (size_t i = 0; i < model.nodes.size(); ++i)
            if (!is_child[i]) roots.push_back(int(i));
    }
    std::vector<Instance> out;
    std::vector<Instance> stack;
    for (auto it = roots.rbegin(); it != roots.rend(); ++it) stack.push_back({*it, Mat4{}});
    while (!stack.empty()) {
        Instance top = stack.back();
        stack.pop_back();
        const tinygltf::Node& node = model.nodes[size_t(top.node)];
        top.world = top.world * local_transform(node);
        out.push_back(top);
        for (auto it = node.children.rbegin(); it != node.children.rend(); ++it)
            stack.push_back({*it, top.world});
    }
    return out;
}

// Triangles a primitive draws from `n` vertices (after indexing), before dropping.
uint64_t triangles_for(int mode, uint64_t n) {
    switch (mode) {
        case TINYGLTF_MODE_TRIANGLES: return n / 3;
        case TINYGLTF_MODE_TRIANGLE_STRIP:
        case TINYGLTF_MODE_TRIANGLE_FAN: return n >= 3 ? n - 2 : 0;
        default: return 0;
    }
}

uint64_t corner_count(const tinygltf::Model& model, const tinygltf::Primitive& prim) {
    if (prim.indices >= 0) return model.accessors[size_t(prim.indices)].count;
    return model.accessors[size_t(prim.attributes.at("POSITION"))].count;
}

// ---- textures --------------------------------------------------------------------------------

float srgb_to_linear(float c) {
    return c <= 0.04045f ? c / 12.92f : std::pow((c + 0.055f) / 1.055f, 2.4f);
}

// Width and height from a PNG or JPEG header, so the decode can be refused before it allocates.
bool image_dimensions(std::span<const uint8_t> b, uint64_t* w, uint64_t* h, std::string* why) {
    static const uint8_t png[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};
    auto be16 = [&](size_t i) { return uint64_t(b[i]) << 8 | b[i + 1]; };
    auto be32 = [&](size_t i) { return be16(i) << 16 | be16(i + 2); };
    if (b.size() >= 24 && std::memcmp(b.data(), png, 8) == 0) {
        *w = be32(16);
        *h = be32(20);
        return true;
    }
    if (b.size() >= 4 && b[0] == 0xFF && b[1] == 0xD8) {
        size_t i = 2;
        while (i + 4 <= b.size()) {
            if (b[i] != 0xFF) {
                ++i;
                continue;
            }
            const uint8_t marker = b[i + 1];
            if (marker == 0xFF) {  // fill byte
                ++i;
                continue;
            }
            if (marker == 0x01 || (marker >= 0xD0 && marker <= 0xD9)) {  // no length field
                i += 2;
                continue;
            }
            const bool sof = marker >= 0xC0 && marker <= 0xCF && marker != 0xC4 &&
                             marker != 0xC8 && marker != 0xCC;
            if (sof && i + 9 <= b.size()) {
                *h = be16(i + 5);
                *w = be16(i + 7);
                return true;
            }
            i += 2 + size_t(be16(i + 2));
        }
        *why = "JPEG without a frame header";
        return false;
    }
    *why = "not a PNG or JPEG image";
    return false;
}

class TextureMeans {
public:
    TextureMeans(const tinygltf::Model& model, LoadContext& ctx,
                 std::vector<std::string>* warnings)
        : model_(model), ctx_(ctx), warnings_(warnings) {}

    // Mean linear RGB of the texture `info` refers to, or 1 (the factor alone) when there is
    // none or it cannot be decoded (with a warning naming `location`).
    template <typename Info>
    Vec3f mean(const Info& info, const std::string& location) {
        if (info.index < 0) return Vec3f(1.0f);
        const tinygltf::Texture& texture = model_.textures[size_t(info.index)];
        if (texture.source < 0) {
            warnings_->push_back(location + ": textures[" + std::to_string(info.index) +
                                 "] has no PNG/JPEG source; using the factor alone");
            return Vec3f(1.0f);
        }
        auto cached = cache_.find(texture.source);
        if (cached == cache_.end()) {
            std::string why;
            std::optional<Vec3f> m = decode_mean(texture.source, &why);
            if (!m)
                warnings_->push_back(location + ": images[" + std::to_string(texture.source) +
                                     "] not used (" + why + "); using the factor alone");
            cached = cache_.emplace(texture.source, m).first;
        }
        return cached->second.value_or(Vec3f(1.0f));
    }

private:
    std::optional<Vec3f> decode_mean(int index, std::string* why) {
        const tinygltf::Image& image = model_.images[size_t(index)];
        std::span<const uint8_t> bytes;
        if (image.bufferView >= 0) {
            // Range checked by validate_model (bufferViews pass).
            const tinygltf::BufferView& v = model_.bufferViews[size_t(image.bufferView)];
            bytes = {model_.buffers[size_t(v.buffer)].data.data() + v.byteOffset, v.byteLength};
        } else if (auto it = ctx_.encoded_images.find(index); it != ctx_.encoded_images.end()) {
            bytes = it->second;
        }
        if (bytes.empty()) {
            *why = image.uri.empty() ? "no image data" : "\"" + image.uri + "\" not loaded";
            return std::nullopt;
        }
        uint64_t w = 0, h = 0;
        if (!image_dimensions(bytes, &w, &h, why)) return std::nullopt;
        if (w == 0 || h == 0 || w * h > kMaxTexturePixels || bytes.size() > INT32_MAX) {
            *why = std::to_string(w) + " x " + std::to_string(h) + " texels, over the cap of " +
                   std::to_string(kMaxTexturePixels);
            return std::nullopt;
        }
        tinygltf::Image decoded;
        std::string err, warn;
        // The default decoder (stb_image) expands to RGBA, 8 or 16 bits per channel.
        if (!tinygltf::LoadImageData(&decoded, index, &err, &warn, 0, 0, bytes.data(),
                                     int(bytes.size()), nullptr) ||
            decoded.component != 4) {
            *why = "cannot be decoded: " + trim(err);
            return std::nullopt;
        }
        const size_t texels = size_t(decoded.width) * size_t(decoded.height);
        double sum[3] = {0, 0, 0};
        if (decoded.bits == 8 && decoded.image.size() >= texels * 4) {
            std::array<float, 256> lut;
            for (int i = 0; i < 256; ++i) lut[size_t(i)] = srgb_to_linear(float(i) / 255.0f);
            const unsigned char* p = decoded.image.data();
            for (size_t t = 0; t < texels; ++t, p += 4)
                for (int c = 0; c < 3; ++c) sum[c] += lut[p[c]];
        } else if (decoded.bits == 16 && decoded.image.size() >= texels * 8) {
            for (size_t t = 0; t < texels; ++t)
                for (size_t c = 0; c < 3; ++c) {
                    uint16_t v;
                    std::memcpy(&v, decoded.image.data() + (t * 4 + c) * 2, 2);
                    sum[c] += srgb_to_linear(float(v) / 65535.0f);
                }
        } else {
            *why = "unexpected decoded layout";
            return std::nullopt;
        }
        return Vec3f(float(sum[0] / double(texels)), float(sum[1] / double(texels)),
                     float(sum[2] / double(texels)));
    }

    const tinygltf::Model& model_;
    LoadContext& ctx_;
    std::vector<std::string>* warnings_;
    std::map<int, std::optional<Vec3f>> cache_;
};

float clamp01(float v) { return std::clamp(v, 0.0f, 1.0f); }

// DESIGN.md section 3: rho = baseColorFactor x mean baseColorTexture texel (linear), clamped
// into [0,1]; Le = emissiveFactor x emissive_strength x mean emissive texel.
Material convert_material(const tinygltf::Material& m, int index, TextureMeans& textures) {
    Material out;
    out.name = m.name;
    out.gltf_index = index;
    out.double_sided = m.doubleSided;
    const std::string loc = "materials[" + std::to_string(index) + "]";
    const auto& f = m.pbrMetallicRoughness.baseColorFactor;
    const Vec3f base = Vec3f(float(f[0]), float(f[1]), float(f[2])) *
                       textures.mean(m.pbrMetallicRoughness.baseColorTexture,
                                     loc + ".pbrMetallicRoughness.baseColorTexture");
    out.reflectance = {clamp01(base.x), clamp01(base.y), clamp01(base.z)};
    float strength = 1.0f;
    const auto ext = m.extensions.find("KHR_materials_emissive_strength");
    if (ext != m.extensions.end() && ext->second.Has("emissiveStrength"))
        strength = float(ext->second.Get("emissiveStrength").GetNumberAsDouble());
    const auto& e = m.emissiveFactor;
    Vec3f le = Vec3f(float(e[0]), float(e[1]), float(e[2])) * strength;
    if (max_component(le) > 0.0f) le = le * textures.mean(m.emissiveTexture, loc + ".emissiveTexture");
    out.emission = {std::fmax(le.x, 0.0f), std::fmax(le.y, 0.0f), std::fmax(le.z, 0.0f)};
    return out;
}

// ---- the flattening --------------------------------------------------------------------------

const char* mode_name(int mode) {
    switch (mode) {
        case TINYGLTF_MODE_POINTS: return "POINTS";
        case TINYGLTF_MODE_LINE: return "LINES";
        case TINYGLTF_MODE_LINE_LOOP: return "LINE_LOOP";
        case TINYGLTF_MODE_LINE_STRIP: return "LINE_STRIP";
        default: return "triangles";
    }
}

class Flattener {
public:
    Flattener(const tinygltf::Model& model, LoadContext& ctx, const ImportOptions& options,
              ImportResult& result)
        : model_(model), ctx_(ctx), options_(options), result_(result) {}

    Status run() {
        const std::vector<Instance> instances = flatten_nodes(model_);
        // The cap counts drawn triangles before any are dropped, and is checked before anything
        // is allocated for them.
        uint64_t drawn = 0;
        for (const Instance& inst : instances) {
            const int mesh = model_.nodes[size_t(inst.node)].mesh;
            if (mesh < 0) continue;
            for (const tinygltf::Primitive& prim : model_.meshes[size_t(mesh)].primitives)
                drawn += triangles_for(prim.mode, corner_count(model_, prim));
        }
        if (drawn > options_.max_triangles)
            return {StatusCode::kTooLarge, "the scene draws " + std::to_string(drawn) +
                                               " triangles, over the cap of " +
                                               std::to_string(options_.max_triangles)};
        Scene& scene = result_.scene;
        scene.p0.reserve(drawn), scene.p1.reserve(drawn), scene.p2.reserve(drawn);
        scene.normal.reserve(drawn), scene.area.reserve(drawn);
        scene.material.reserve(drawn), scene.object.reserve(drawn);
        scene.source_vertices.reserve(drawn);

        TextureMeans textures(model_, ctx_, &result_.warnings);
        for (size_t i = 0; i < model_.materials.size(); ++i)
            scene.materials.push_back(convert_material(model_.materials[i], int(i), textures));

        for (const Instance& inst : instances) {
            const tinygltf::Node& node = model_.nodes[size_t(inst.node)];
            if (node.mesh >= 0) add_mesh(inst, node);
            add_light(inst, node);
            add_camera(inst, node);
        }
        if (result_.dropped_triangles > 0)
            result_.warnings.push_back(
                "dropped " + std::to_string(result_.dropped_triangles) + " of " +
                std::to_string(drawn) +
                " triangles: degenerate (zero area in float) or non-finite after transform");
        return check_scene_extent(corners_);
    }

private:
    const std::vector<Vec3f>& positions(int accessor) {
        auto it = positions_.find(accessor);
        if (it == positions_.end())
            it = positions_.emplace(accessor, gltf::read_positions(model_, accessor)).first;
        return it->second;
    }

    uint32_t default_material() {
        if (default_material_ < 0) {
            // glTF 2.0 section 3.9.6 default: baseColorFactor (1,1,1,1), no emission,
            // single-sided.
            Material m;
            m.name = "";
            m.reflectance = Vec3f(1.0f);
            m.gltf_index = -1;
            default_material_ = int(result_.scene.materials.size());
            result_.scene.materials.push_back(m);
        }
        return uint32_t(default_material_);
    }

    void add_mesh(const Instance& inst, const tinygltf::Node& node) {
        const tinygltf::Mesh& mesh = model_.meshes[size_t(node.mesh)];
        // A mirroring transform turns counter-clockwise corners clockwise: swap two corners so
        // cross(p1 - p0, p2 - p0) still points to the front side.
        const bool mirrored = inst.world.determinant3() < 0;
        Scene& scene = result_.scene;
        for (size_t pi = 0; pi < mesh.primitives.size(); ++pi) {
            const tinygltf::Primitive& prim = mesh.primitives[pi];
            const std::string loc = "meshes[" + std::to_string(node.mesh) + "].primitives[" +
                                    std::to_string(pi) + "]";
            if (prim.mode != TINYGLTF_MODE_TRIANGLES &&
                prim.mode != TINYGLTF_MODE_TRIANGLE_STRIP &&
                prim.mode != TINYGLTF_MODE_TRIANGLE_FAN) {
                if (warned_.insert(loc).second)
                    result_.warnings.push_back(loc + ": mode " + mode_name(prim.mode) +
                                               " skipped (only triangles take part in a bake)");
                continue;
            }
            const std::vector<Vec3f>& local = positions(prim.attributes.at("POSITION"));
            std::vector<uint32_t> corners;
            if (prim.indices >= 0) {
                corners = gltf::read_indices(model_, prim.indices);
            } else {
                corners.resize(local.size());
                for (size_t i = 0; i < corners.size(); ++i) corners[i] = uint32_t(i);
            }
            if (prim.mode == TINYGLTF_MODE_TRIANGLES && corners.size() % 3 != 0 &&
                warned_.insert(loc + "#count").second)
                result_.warnings.push_back(loc + ": " + std::to_string(corners.size()) +
                                           " vertices is not a multiple of 3; the last " +
                                           std::to_string(corners.size() % 3) + " ignored");
            // Every vertex once into world space; corners share them.
            std::vector<Vec3f> world(local.size());
            for (size_t i = 0; i < local.size(); ++i) world[i] = inst.world.point(local[i]);

            const uint32_t material =
                prim.material >= 0 ? uint32_t(prim.material) : default_material();
            const uint32_t object = uint32_t(scene.objects.size());
            const uint32_t first = uint32_t(scene.triangle_count());
            auto emit = [&](uint32_t a, uint32_t b, uint32_t c) {
                if (mirrored) std::swap(b, c);
                for (const uint32_t corner : {a, b, c})
                    if (is_finite(world[corner])) corners_.grow(world[corner]);
                if (scene.add_triangle(world[a], world[b], world[c], material, object,
                                       {a, b, c}))
                    return;
                ++result_.dropped_triangles;
            };
            const size_t n = corners.size();
            const uint32_t* v = corners.data();
            // glTF 2.0 section 3.7.2.1 gives the corner order of strips and fans.
            if (prim.mode == TINYGLTF_MODE_TRIANGLES) {
                for (size_t i = 0; i + 3 <= n; i += 3) emit(v[i], v[i + 1], v[i + 2]);
            } else if (prim.mode == TINYGLTF_MODE_TRIANGLE_STRIP) {
                for (size_t i = 0; i + 2 < n; ++i)
                    if (i % 2 == 0) emit(v[i], v[i + 1], v[i + 2]);
                    else emit(v[i], v[i + 2], v[i + 1]);
            } else {
                for (size_t i = 1; i + 1 < n; ++i) emit(v[i], v[i + 1], v[0]);
            }
            const uint32_t count = uint32_t(scene.triangle_count()) - first;
            // Objects without a surviving triangle are left out: nothing would reference them.
            if (count == 0) continue;
            SceneObject obj;
            obj.node = inst.node;
            obj.mesh = node.mesh;
            obj.primitive = int(pi);
            obj.name = !node.name.empty() ? node.name : mesh.name;
            obj.first_triangle = first;
            obj.triangle_count = count;
            scene.objects.push_back(std::move(obj));
        }
    }

    void add_light(const Instance& inst, const tinygltf::Node& node) {
        const auto ext = node.extensions.find("KHR_lights_punctual");
        if (ext == node.extensions.end()) return;
        const int index = ext->second.Get("light").GetNumberAsInt();  // range-checked
        const tinygltf::Light& l = model_.lights[size_t(index)];
        PunctualLight light;
        light.type = l.type == "spot"          ? LightType::kSpot
                     : l.type == "directional" ? LightType::kDirectional
                                               : LightType::kPoint;
        light.name = l.name;
        if (l.color.size() == 3)
            light.color = Vec3f(float(l.color[0]), float(l.color[1]), float(l.color[2]));
        light.intensity = float(l.intensity);
        light.range = float(l.range);
        light.position = inst.world.point(Vec3f{});
        light.direction = normalize(inst.world.vector(Vec3f(0, 0, -1)));
        if (light.type == LightType::kSpot) {
            light.inner_cone_angle = float(l.spot.innerConeAngle);
            light.outer_cone_angle = float(l.spot.outerConeAngle);
        }
        light.node = inst.node;
        result_.scene.lights.push_back(light);
    }

    void add_camera(const Instance& inst, const tinygltf::Node& node) {
        if (node.camera < 0 || result_.scene.camera) return;
        const tinygltf::Camera& c = model_.cameras[size_t(node.camera)];
        if (c.type != "perspective") return;
        const std::string loc = "cameras[" + std::to_string(node.camera) + "]";
        if (!(c.perspective.yfov > 0 && c.perspective.yfov < 3.1416)) {
            result_.warnings.push_back(loc + ": yfov " + std::to_string(c.perspective.yfov) +
                                       " is not in (0, pi); camera ignored");
            return;
        }
        Camera cam;
        cam.eye = inst.world.point(Vec3f{});
        cam.forward = normalize(inst.world.vector(Vec3f(0, 0, -1)));
        // Non-uniform scales can skew +Y against -Z: keep up orthogonal to forward.
        const Vec3f up = inst.world.vector(Vec3f(0, 1, 0));
        cam.up = normalize(up - cam.forward * dot(up, cam.forward));
        cam.yfov = float(c.perspective.yfov);
        cam.aspect = std::isfinite(c.perspective.aspectRatio) && c.perspective.aspectRatio > 0
                         ? float(c.perspective.aspectRatio)
                         : 0.0f;
        cam.node = inst.node;
        if (!is_finite(cam.eye) || length(cam.forward) == 0 || length(cam.up) == 0) {
            result_.warnings.push_back(loc + ": degenerate camera transform; camera ignored");
            return;
        }
        result_.scene.camera = cam;
    }

    const tinygltf::Model& model_;
    LoadContext& ctx_;
    const ImportOptions& options_;
    ImportResult& result_;
    std::map<int, std::vector<Vec3f>> positions_;
    std::set<std::string> warned_;
    int default_material_ = -1;
    Bounds3f corners_;  // every finite triangle corner, dropped triangles' too
};

std::string hex_prefix(std::span<const uint8_t> bytes) {
    static const char* digits = "0123456789abcdef";
    std::string out;
    for (size_t i = 0; i < std::min<size_t>(bytes.size(), 4); ++i) {
        if (i) out += ' ';
        out += "0x";
        out += digits[bytes[i] >> 4];
        out += digits[bytes[i] & 15];
    }
    return out;
}

bool has_scheme(const std::string& uri) {
    const size_t colon = uri.find(':');
    if (colon == std::string::npos || colon == 0 || !std::isalpha((unsigned char)uri[0]))
        return false;
    return std::all_of(uri.begin(), uri.begin() + long(colon), [](char c) {
        return std::isalnum((unsigned char)c) || c == '+' || c == '-' || c == '.';
    });
}

// Trusted mode: every buffer and image URI stays inside the scene's folder (DESIGN.md 8: a
// scene must not make the bake read, and embed, /etc/passwd). Checked on the JSON before
// tinygltf opens anything, so the message names the field.
Status check_external_uris(std::span<const uint8_t> json_bytes, const ImportOptions& options,
                           const std::string& base_dir) {
    namespace fs = std::filesystem;
    const nlohmann::json doc = nlohmann::json::parse(json_bytes.begin(), json_bytes.end(),
                                                     nullptr, /*allow_exceptions=*/false);
    if (!doc.is_object()) return Status::ok();  // tinygltf reports the parse error
    const fs::path base = fs::path(base_dir.empty() ? "." : base_dir);
    std::error_code ec;
    const fs::path real_base = fs::weakly_canonical(fs::absolute(base, ec), ec);
    for (const char* array : {"buffers", "images"}) {
        const auto it = doc.find(array);
        if (it == doc.end() || !it->is_array()) continue;
        for (size_t i = 0; i < it->size(); ++i) {
            const nlohmann::json& entry = (*it)[i];
            if (!entry.is_object() || !entry.contains("uri") || !entry["uri"].is_string())
                continue;
            const std::string uri = entry["uri"].get<std::string>();
            if (uri.rfind("data:", 0) == 0) continue;
            const std::string where = std::string(array) + "[" + std::to_string(i) + "].uri";
            const std::string path = detail::tinygltf_decoded_uri(uri);
            if (has_scheme(uri) || (!path.empty() && (path[0] == '/' || path[0] == '\\')))
                return invalid(where + ": absolute URI \"" + uri + "\" not allowed: a glTF "
                               "refers to files beside it by relative URIs");
            const fs::path target = (base / path).lexically_normal();
            // Images are checked after the parse, which reads them; a buffer that is not there
            // would fail inside the parser, with neither its field nor its folder named.
            if (array == std::string_view("buffers") && !options.sidecar_files &&
                !fs::exists(target, ec))
                return invalid(where + ": \"" + uri + "\" not found (a file beside the scene, in " +
                               real_base.string() + ")");
            if (options.allow_external_uris) continue;
            const fs::path inside = target.lexically_relative(base.lexically_normal());
            bool outside = inside.empty() || *inside.begin() == "..";
            if (!outside && !options.sidecar_files && fs::exists(target, ec)) {
                // A symbolic link inside the folder may still point out of it (files held in
                // memory have no links, and the disk must not be consulted for them).
                const fs::path real = fs::weakly_canonical(target, ec);
                const fs::path rel = real.lexically_relative(real_base);
                outside = rel.empty() || *rel.begin() == "..";
            }
            if (outside)
                return invalid(where + ": \"" + uri + "\" resolves outside the scene's folder " +
                               real_base.string() + "; refused unless external URIs are " +
                               "allowed (bake --allow-external-uris)");
        }
    }
    return Status::ok();
}

Expected<ImportResult> import_impl(std::span<const uint8_t> bytes, const ImportOptions& options,
                                   const std::string& base_dir) {
    if (bytes.size() > options.max_bytes)
        return Status(StatusCode::kTooLarge, "input of " + std::to_string(bytes.size()) +
                                                 " bytes is over the cap of " +
                                                 std::to_string(options.max_bytes) + " bytes");
    ImportResult result;
    // Sniff: GLB magic, or (after an optional UTF-8 BOM and white space) a JSON object.
    // The container is checked by our own code first (glb_container.h: tinygltf 2.7.0 reads
    // past a crafted BIN chunk); tinygltf then gets the declared length only, so trailing bytes
    // are ignored. Deeply nested JSON is refused before tinygltf recurses into it.
    const bool glb = detail::is_glb(bytes);
    std::span<const uint8_t> json = bytes;
    size_t used = bytes.size();
    if (glb) {
        detail::GlbChunks chunks;
        Status s = detail::parse_glb(bytes, &chunks, &result.warnings);
        if (!s) return s;
        used = chunks.length;
        json = chunks.json;
    } else {
        size_t i = 0;
        if (bytes.size() >= 3 && bytes[0] == 0xEF && bytes[1] == 0xBB && bytes[2] == 0xBF) i = 3;
        while (i < bytes.size() && std::isspace(bytes[i])) ++i;
        if (i == bytes.size() || bytes[i] != '{')
            return invalid("not a glTF file: neither a GLB container (magic \"glTF\") nor a JSON "
                           "object" + (bytes.empty() ? std::string(" (empty input)")
                                                     : " (starts with " + hex_prefix(bytes) +
                                                           ")"));
    }
    if (Status s = detail::check_json_depth(json); !s) return s;
    if (!options.untrusted)
        if (Status s = check_external_uris(json, options, base_dir); !s) return s;

    LoadContext ctx;
    ctx.untrusted = options.untrusted;
    ctx.max_bytes = options.max_bytes;
    ctx.bytes_read = bytes.size();
    ctx.sidecar_files = options.untrusted ? nullptr : options.sidecar_files;
    if (!base_dir.empty()) ctx.folder = base_dir.back() == '/' ? base_dir : base_dir + "/";
    tinygltf::TinyGLTF loader;
    loader.SetFsCallbacks(
        {&fs_file_exists, &fs_expand_path, &fs_read_file, &fs_write_file, &ctx});
    loader.SetImageLoader(&keep_encoded_image, &ctx);
    tinygltf::Model model;
    std::string err, warn;
    bool parsed = false;
    const std::string dir = options.untrusted ? std::string() : base_dir;
    try {
        if (glb)
            parsed = loader.LoadBinaryFromMemory(&model, &err, &warn, bytes.data(),
                                                 unsigned(used), dir);
        else
            parsed = loader.LoadASCIIFromString(&model, &err, &warn,
                                                reinterpret_cast<const char*>(bytes.data()),
                                                unsigned(bytes.size()), dir);
    } catch (const std::exception& e) {
        // tinygltf throws from nlohmann-json and from std::vector::at on some malformed input.
        err = e.what();
        parsed = false;
    }
    if (!ctx.refused.empty())
        return invalid("external URI \"" + ctx.refused.front() +
                       "\" refused: untrusted input must be a GLB or use data: URIs only");
    if (ctx.too_large)
        return Status(StatusCode::kTooLarge, "input and its external files exceed the cap of " +
                                                 std::to_string(options.max_bytes) + " bytes");
    if (!parsed) return invalid("glTF parse error: " + trim(err.empty() ? "unknown" : err));
    add_lines(err, "tinygltf: ", &result.warnings);  // e.g. GLB padding: reported, not fatal
    add_lines(warn, "tinygltf: ", &result.warnings);
    if (options.untrusted) {
        // Belt and braces: the callbacks refuse every file, but no external reference may slip
        // through silently either.
        for (size_t i = 0; i < model.buffers.size(); ++i)
            if (!model.buffers[i].uri.empty() && !tinygltf::IsDataURI(model.buffers[i].uri))
                return invalid("buffers[" + std::to_string(i) + "].uri: external URI \"" +
                               model.buffers[i].uri + "\" refused in untrusted mode");
        for (size_t i = 0; i < model.images.size(); ++i)
            if (!model.images[i].uri.empty())
                return invalid("images[" + std::to_string(i) + "].uri: external URI \"" +
                               model.images[i].uri + "\" refused in untrusted mode");
    } else {
        // Every file the scene references is read here, before any work: an image that is not
        // there fails the import (the export embeds it), instead of a bake that ends in an error.
        for (size_t i = 0; i < model.images.size(); ++i) {
            const std::string& uri = model.images[i].uri;
            if (uri.empty() || tinygltf::IsDataURI(uri) || ctx.encoded_images.count(int(i)))
                continue;
            return invalid("images[" + std::to_string(i) + "].uri: \"" + uri +
                           "\" cannot be read (a file beside the scene, in " +
                           (base_dir.empty() ? std::string(".") : base_dir) + ")");
        }
    }
    if (Status s = check_required_extensions(model, &result.warnings); !s) return s;
    gltf::ValidateOptions vopt;
    vopt.max_unbacked_bytes = options.max_bytes;
    if (Status s = gltf::validate_model(model, vopt, &result.warnings); !s) return s;
    if (Status s = Flattener(model, ctx, options, result).run(); !s) return s;
    return result;
}

}  // namespace

Expected<ImportResult> import_gltf_memory(std::span<const uint8_t> bytes,
                                          const ImportOptions& options,
                                          const std::string& base_dir) {
    // The public entry point never lets an exception out (STYLE.md: status at every boundary).
    try {
        return import_impl(bytes, options, base_dir);
    } catch (const std::bad_alloc&) {
        return Status(StatusCode::kTooLarge, "out of memory while importing");
    } catch (const std::exception& e) {
        return Status(StatusCode::kInternal, std::string("glTF import: ") + e.what());
    }
}

Expected<ImportResult> import_gltf_file(const std::string& path, const ImportOptions& options) {
    Expected<std::vector<uint8_t>> bytes = detail::read_whole_file(path, options.max_bytes);
    if (!bytes) return bytes.status();
    const std::string dir = std::filesystem::path(path).parent_path().string();
    return import_gltf_memory(*bytes, options, dir);
}

}  // namespace clusterbake
