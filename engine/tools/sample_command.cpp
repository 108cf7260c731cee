// clusterbake sample: writes one of the project's generated scenes as a .glb, so the bundled
// sample needs no third-party files.
#include <cstdio>
#include <string>

#include "cli.h"
#include "clusterbake/gltf_scene_writer.h"
#include "clusterbake/scene_generators.h"

namespace clusterbake::cli {
namespace {

constexpr std::string_view kUsage =
    "usage: clusterbake sample NAME OUT.glb [--triangles N] [--seed S]\n"
    "  NAME  cornell_box     the Cornell box from the published Cornell measurements\n"
    "        furnished_room  a room with tables, chairs, a shelf and a lamp (the bundled sample)\n"
    "        architectural   a building of furnished rooms with about N triangles (default 100000)\n";

}  // namespace

int run_sample(Args& args) {
    for (const std::string_view a : {"--help", "-h"})
        if (args.contains(a)) return print_usage(kUsage);
    std::string name, out;
    long long triangles = 100000, seed = 1;
    while (!args.done()) {
        const std::string arg = args.next();
        if (arg == "--triangles" || arg == "--seed") {
            Expected<std::string> v = args.value_of(arg);
            if (!v) return usage_error(v.status().message(), kUsage);
            Expected<long long> n = arg == "--triangles"
                                        ? parse_integer(*v, arg, 1000, 100'000'000)
                                        : parse_integer(*v, arg, 0, kMaxSeed);
            if (!n) return usage_error(n.status().message(), kUsage);
            (arg == "--triangles" ? triangles : seed) = *n;
        } else if (arg.starts_with("-")) {
            return usage_error("unknown option " + arg, kUsage);
        } else if (name.empty()) {
            name = arg;
        } else if (out.empty()) {
            out = arg;
        } else {
            return usage_error("unexpected argument " + arg, kUsage);
        }
    }
    if (name.empty() || out.empty()) return usage_error("NAME and OUT.glb are required", kUsage);

    Scene scene;
    if (name == "cornell_box") {
        scene = make_cornell_box();
    } else if (name == "furnished_room") {
        scene = make_furnished_room();
    } else if (name == "architectural") {
        scene = make_architectural_scene(size_t(triangles), uint64_t(seed));
    } else {
        return usage_error("unknown sample '" + name + "'", kUsage);
    }
    if (Status s = write_scene_glb(scene, out); !s) return fail(s);
    std::fprintf(stderr, "wrote %s: %zu triangles, %zu objects\n", out.c_str(),
                 scene.triangle_count(), scene.objects.size());
    return kExitOk;
}

}  // namespace clusterbake::cli
