// A scene solved with Embree shadow rays, kept together with everything the solution refers to
// (the tests that gather at probes or compare a solve with the path tracer need all of it).
#pragma once

#include <memory>
#include <optional>

#include "clusterbake/cluster_tree.h"
#include "clusterbake/embree_visibility.h"
#include "clusterbake/radiosity.h"
#include "clusterbake/scene.h"
#include "clusterbake/status.h"

namespace clusterbake::testing {

struct SolvedScene {
    Scene scene;
    ClusterTree tree;
    std::unique_ptr<EmbreeVisibility> visibility;
    std::optional<RadiositySolution> solution;  // refers to scene and tree
};

// Builds the hierarchy and the Embree scene of `scene` and solves it with `settings`, whose
// visibility is set to that Embree scene. The first failure is returned.
Expected<std::unique_ptr<SolvedScene>> solve_with_visibility(Scene scene,
                                                             RadiositySettings settings = {});

}  // namespace clusterbake::testing
