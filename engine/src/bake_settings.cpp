// BakeSettings and the options' JSON (clusterbake.h): one table of keys, one parser, one
// validation, so the CLI's flags and the server's options mean the same.
#include <cmath>
#include <string>

#include <nlohmann/json.hpp>

#include "clusterbake/clusterbake.h"

namespace clusterbake {
namespace {

using json = nlohmann::json;

constexpr SettingKey kKeys[] = {
    {"eps", "number", "0.002", "(0, 1]"},
    {"oracle", "string", "\"error\"", "\"error\" | \"bf\""},
    {"sharp", "boolean", "true", ""},
    {"mesh", "string", "\"refined\"", "\"refined\" | \"original\""},
    {"vertex_values", "string", "\"gather\"", "\"gather\" | \"fit\""},
    {"vertex_rays", "integer", "512", "[1, 65536]"},
    {"output_refinement", "boolean", "true", ""},
    {"double_sided", "string", "\"both\"", "\"both\" | \"brighter\""},
    {"output", "string", "\"lighting\"", "\"lighting\" | \"radiance\""},
    {"exposure", "number", "1", "(0, 1e30]"},
    {"threads", "integer", "0", "[0, 1024], 0 = all"},
    {"max_seconds", "number", "0", "[0, 1e9], 0 = no limit"},
    {"unlit", "boolean", "true", ""},
    {"preview", "boolean", "false", ""},
    {"preview_exr", "boolean", "false", ""},
    {"preview_width", "integer", "960", "[16, 8192]"},
    {"preview_height", "integer", "720", "[16, 8192]"},
    {"probes", "array of [x, y, z, nx, ny, nz]", "[]", "at most 1000000, finite, normal != 0"},
    {"probes_on_output", "boolean", "false", ""},
    {"cluster_transfer", "string", "\"directional\"", "\"directional\" | \"isotropic\""},
    {"iteration", "string", "\"gauss_seidel\"", "\"gauss_seidel\" | \"jacobi\""},
    {"initial_linking", "string", "\"root\"", "\"root\" | \"quadratic\""},
    {"emission", "object {material: [r, g, b]}", "{}", "each >= 0, finite"},
    {"emission_scale", "rgb", "[1, 1, 1]", "each >= 0, finite"},
    {"sky", "rgb", "none", "each >= 0, finite"},
    {"light_scale", "number", "1", "[0, 1e30]"},
};

constexpr size_t kMaxProbes = 1000000;

Status bad(const std::string& message) { return Status(StatusCode::kInvalidInput, message); }

std::string range_of(std::string_view key) {
    for (const SettingKey& k : kKeys)
        if (k.key == key) return std::string(k.range);
    return "";
}

Status out_of_range(std::string_view key, double value) {
    char text[64];
    std::snprintf(text, sizeof text, "%g", value);
    return bad(std::string(key) + ": expected a value in " + range_of(key) + ", got " + text);
}

// The JSON type names for messages.
std::string type_of(const json& v) { return v.type_name(); }

Status wrong_type(std::string_view key, std::string_view expected, const json& v) {
    return bad(std::string(key) + ": expected " + std::string(expected) + ", got " + type_of(v) +
               " " + v.dump());
}

Expected<double> number(const json& v, std::string_view key) {
    if (!v.is_number()) return wrong_type(key, "a number", v);
    return v.get<double>();
}

Expected<bool> boolean(const json& v, std::string_view key) {
    if (!v.is_boolean()) return wrong_type(key, "true or false", v);
    return v.get<bool>();
}

Expected<long long> integer(const json& v, std::string_view key) {
    if (v.is_number_integer()) return v.get<long long>();
    if (v.is_number_float()) {
        const double d = v.get<double>();
        if (std::isfinite(d) && d == std::floor(d) && std::abs(d) < 1e15) return (long long)d;
    }
    return wrong_type(key, "an integer", v);
}

Expected<Vec3f> rgb(const json& v, std::string_view key) {
    if (!v.is_array() || v.size() != 3) return wrong_type(key, "[r, g, b]", v);
    Vec3f out;
    for (int c = 0; c < 3; ++c) {
        if (!v[c].is_number()) return wrong_type(key, "[r, g, b] of numbers", v);
        const double x = v[c].get<double>();
        if (!std::isfinite(x) || x < 0.0 || x > 1e30)
            return bad(std::string(key) + ": expected finite values >= 0, got " + v.dump());
        out[c] = float(x);
    }
    return out;
}

// One of `names`, mapped to values[i].
template <typename E, size_t N>
Status choice(const json& v, std::string_view key, const char* const (&names)[N],
              const E (&values)[N], E& out) {
    std::string list;
    for (size_t i = 0; i < N; ++i) list += std::string(i ? " | " : "") + "\"" + names[i] + "\"";
    if (!v.is_string()) return wrong_type(key, list, v);
    for (size_t i = 0; i < N; ++i)
        if (v.get<std::string>() == names[i]) {
            out = values[i];
            return Status::ok();
        }
    return bad(std::string(key) + ": expected " + list + ", got " + v.dump());
}

Status parse_probes(const json& v, std::vector<Probe>& out) {
    if (!v.is_array()) return wrong_type("probes", "an array of [x, y, z, nx, ny, nz]", v);
    if (v.size() > kMaxProbes)
        return bad("probes: at most " + std::to_string(kMaxProbes) + ", got " +
                   std::to_string(v.size()));
    out.clear();
    for (size_t i = 0; i < v.size(); ++i) {
        const std::string where = "probes[" + std::to_string(i) + "]";
        const json& p = v[i];
        if (!p.is_array() || p.size() != 6) return wrong_type(where, "[x, y, z, nx, ny, nz]", p);
        double x[6];
        for (int k = 0; k < 6; ++k) {
            if (!p[k].is_number()) return wrong_type(where, "six numbers", p);
            x[k] = p[k].get<double>();
            if (!std::isfinite(x[k])) return bad(where + ": expected finite numbers");
        }
        const Vec3d n{x[3], x[4], x[5]};
        const double length = std::sqrt(dot(n, n));
        if (!(length > 0.0)) return bad(where + ": the normal is zero");
        out.push_back({Vec3d{x[0], x[1], x[2]}, n * (1.0 / length)});
    }
    return Status::ok();
}

Status parse_emission(const json& v, std::vector<Lighting::Emission>& out) {
    if (!v.is_object()) return wrong_type("emission", "an object {\"MATERIAL\": [r, g, b]}", v);
    out.clear();
    for (const auto& [name, value] : v.items()) {
        Expected<Vec3f> radiance = rgb(value, "emission \"" + name + "\"");
        if (!radiance) return radiance.status();
        out.push_back({name, *radiance});
    }
    return Status::ok();
}

Status parse_key(const std::string& key, const json& v, BakeOptions& o) {
    BakeSettings& s = o.settings;
    auto set_number = [&](double& field) {
        Expected<double> x = number(v, key);
        if (!x) return x.status();
        field = *x;
        return Status::ok();
    };
    auto set_bool = [&](bool& field) {
        Expected<bool> x = boolean(v, key);
        if (!x) return x.status();
        field = *x;
        return Status::ok();
    };
    auto set_int = [&](auto& field, long long lo, long long hi) {
        Expected<long long> x = integer(v, key);
        if (!x) return x.status();
        if (*x < lo || *x > hi) return out_of_range(key, double(*x));
        field = static_cast<std::remove_reference_t<decltype(field)>>(*x);
        return Status::ok();
    };
    using S = BakeSettings;
    if (key == "eps") return set_number(s.eps);
    if (key == "exposure") return set_number(s.exposure);
    if (key == "max_seconds") return set_number(s.max_seconds);
    if (key == "threads") return set_int(s.threads, 0, 1024);
    if (key == "preview_width") return set_int(s.preview_width, 16, 8192);
    if (key == "preview_height") return set_int(s.preview_height, 16, 8192);
    if (key == "sharp") return set_bool(s.sharp);
    if (key == "output_refinement") return set_bool(s.output_refinement);
    if (key == "unlit") return set_bool(s.unlit);
    if (key == "preview") return set_bool(s.preview);
    if (key == "preview_exr") return set_bool(s.preview_exr);
    if (key == "probes_on_output") return set_bool(s.probes_on_output);
    if (key == "oracle")
        return choice(v, key, {"error", "bf"}, {S::Oracle::kError, S::Oracle::kBf}, s.oracle);
    if (key == "mesh")
        return choice(v, key, {"refined", "original"}, {S::Mesh::kRefined, S::Mesh::kOriginal},
                      s.mesh);
    if (key == "vertex_values")
        return choice(v, key, {"gather", "fit"},
                      {S::VertexValues::kGather, S::VertexValues::kFit}, s.vertex_values);
    if (key == "vertex_rays") return set_int(s.vertex_rays, 1, 65536);
    if (key == "double_sided")
        return choice(v, key, {"both", "brighter"},
                      {S::DoubleSided::kBoth, S::DoubleSided::kBrighter}, s.double_sided);
    if (key == "output")
        return choice(v, key, {"lighting", "radiance"},
                      {S::Output::kLighting, S::Output::kRadiance}, s.output);
    if (key == "cluster_transfer")
        return choice(v, key, {"directional", "isotropic"},
                      {S::ClusterTransfer::kDirectional, S::ClusterTransfer::kIsotropic},
                      s.cluster_transfer);
    if (key == "iteration")
        return choice(v, key, {"gauss_seidel", "jacobi"},
                      {S::Iteration::kGaussSeidel, S::Iteration::kJacobi}, s.iteration);
    if (key == "initial_linking")
        return choice(v, key, {"root", "quadratic"},
                      {S::InitialLinking::kRootSelfLink, S::InitialLinking::kQuadratic},
                      s.initial_linking);
    if (key == "probes") return parse_probes(v, s.probes);
    if (key == "emission") return parse_emission(v, o.lighting.emission);
    if (key == "emission_scale") {
        Expected<Vec3f> x = rgb(v, key);
        if (!x) return x.status();
        o.lighting.emission_scale = *x;
        return Status::ok();
    }
    if (key == "sky") {
        Expected<Vec3f> x = rgb(v, key);
        if (!x) return x.status();
        o.lighting.sky = *x;
        return Status::ok();
    }
    if (key == "light_scale") {
        Expected<double> x = number(v, key);
        if (!x) return x.status();
        if (!(*x >= 0.0 && *x <= 1e30)) return out_of_range(key, *x);
        o.lighting.light_scale = float(*x);
        return Status::ok();
    }
    std::string known;
    for (const SettingKey& k : kKeys) known += (known.empty() ? "" : ", ") + std::string(k.key);
    return bad("unknown option '" + key + "' (options: " + known + ")");
}

}  // namespace

std::span<const SettingKey> bake_setting_keys() { return kKeys; }

Status BakeSettings::validate() const {
    if (!(eps > 0.0 && eps <= 1.0)) return out_of_range("eps", eps);
    if (!(exposure > 0.0 && exposure <= 1e30)) return out_of_range("exposure", exposure);
    if (!(max_seconds >= 0.0 && max_seconds <= 1e9)) return out_of_range("max_seconds", max_seconds);
    if (threads > 1024) return out_of_range("threads", threads);
    if (preview_width < 16 || preview_width > 8192) return out_of_range("preview_width", preview_width);
    if (preview_height < 16 || preview_height > 8192)
        return out_of_range("preview_height", preview_height);
    if (vertex_rays < 1 || vertex_rays > 65536) return out_of_range("vertex_rays", vertex_rays);
    if (probes.size() > kMaxProbes)
        return bad("probes: at most " + std::to_string(kMaxProbes) + ", got " +
                   std::to_string(probes.size()));
    if (probes_on_output && mesh != Mesh::kRefined)
        return bad("probes_on_output: needs \"mesh\": \"refined\"");
    return Status::ok();
}

Expected<BakeOptions> parse_bake_options(std::string_view json_text, std::string* failing_key) {
    auto failed = [&](Status s, const std::string& key) {
        if (failing_key) *failing_key = key;
        return s;
    };
    BakeOptions options;
    json doc = json::parse(json_text.begin(), json_text.end(), nullptr, /*allow_exceptions=*/false);
    if (doc.is_discarded()) return failed(bad("options: not valid JSON"), "options");
    if (!doc.is_object()) return failed(wrong_type("options", "a JSON object", doc), "options");
    for (const auto& [key, value] : doc.items())
        if (Status s = parse_key(key, value, options); !s) return failed(s, key);
    if (Status s = options.settings.validate(); !s)
        return failed(s, s.message().substr(0, s.message().find(':')));
    return options;
}

}  // namespace clusterbake
