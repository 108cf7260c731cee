#include "solved_scene.h"

#include <utility>

#include "clusterbake/cluster_build.h"

namespace clusterbake::testing {

Expected<std::unique_ptr<SolvedScene>> solve_with_visibility(Scene scene,
                                                             RadiositySettings settings) {
    auto out = std::make_unique<SolvedScene>();
    out->scene = std::move(scene);
    Expected<ClusterTree> tree = build_cluster_tree(out->scene);
    if (!tree) return tree.status();
    out->tree = std::move(*tree);
    Expected<std::unique_ptr<EmbreeVisibility>> visibility = EmbreeVisibility::create(out->scene);
    if (!visibility) return visibility.status();
    out->visibility = std::move(*visibility);
    settings.visibility = out->visibility.get();
    Expected<RadiositySolution> solution = solve_radiosity(out->scene, out->tree, settings);
    if (!solution) return solution.status();
    out->solution.emplace(std::move(*solution));
    return out;
}

}  // namespace clusterbake::testing
