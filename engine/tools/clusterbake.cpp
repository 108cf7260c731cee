// clusterbake command-line tool: one binary, one subcommand per job.
#include <cstdio>
#include <cstring>
#include <string_view>

#include "cli.h"

namespace clusterbake::cli {
int run_bake(Args& args);
int run_hierarchy(Args& args);
int run_reference(Args& args);
int run_report(Args& args, int argc, char** argv);
int run_sample(Args& args);
}  // namespace clusterbake::cli

namespace {

constexpr std::string_view kUsage =
    "usage: clusterbake COMMAND [options]\n"
    "commands:\n"
    "  bake SCENE -o OUT     solve the lighting, write it per vertex into a GLB copy of SCENE\n"
    "  hierarchy SCENE ...   build or load the cluster hierarchy, print statistics, draw it\n"
    "  reference SCENE ...   the Monte Carlo reference: irradiance and its error at probes\n"
    "  report SCENE --out D  error against time of bakes at several eps, against the reference\n"
    "  sample NAME OUT.glb   write a generated scene (cornell_box, furnished_room, architectural)\n"
    "run 'clusterbake COMMAND --help' for a command's options\n";

}  // namespace

int main(int argc, char** argv) {
    using namespace clusterbake::cli;
    if (argc < 2 || !std::strcmp(argv[1], "--help") || !std::strcmp(argv[1], "-h")) {
        std::fprintf(argc < 2 ? stderr : stdout, "%.*s", int(kUsage.size()), kUsage.data());
        return argc < 2 ? kExitBadInput : kExitOk;
    }
    const std::string_view command = argv[1];
    Args args(argc, argv, 2);
    if (command == "bake") return run_bake(args);
    if (command == "hierarchy") return run_hierarchy(args);
    if (command == "reference") return run_reference(args);
    if (command == "report") return run_report(args, argc, argv);
    if (command == "sample") return run_sample(args);
    return usage_error("unknown command '" + std::string(command) + "'", kUsage);
}
