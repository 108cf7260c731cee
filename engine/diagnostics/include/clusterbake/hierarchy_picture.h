// The picture of the paper's figures 2 and 3: the cluster hierarchy's bounding boxes at several
// tree levels drawn over the scene, one panel per level, plus a panel with the plain shaded scene.
// It shows at a glance whether the SAH hierarchy (paper 2.2) finds the scene's objects: chairs,
// tables, shelves should "emerge" as boxes a few levels below the root.
//
// Each panel is rendered by a small software rasteriser (z-buffer, near-plane clipping, flat
// Lambert shading under a key light fixed to the viewer, emitters drawn at full brightness) and
// then overlaid with the box edges of the "cut" at that level: every node at exactly that depth,
// plus every leaf that is shallower (so a level deeper than the tree shows all leaves). Each box
// gets its own colour, hashed from its node id, and is drawn as 12 antialiased edges on top of the
// scene; edge pixels hidden behind surfaces are drawn fainter (depth cue). Panels are labelled
// "level N (K boxes)" and arranged in a grid (3 x 2 for the default 5 levels + shaded scene).
//
// Cost: one rasterisation of the scene, shared by every panel, plus one line per box edge, panels
// drawn in parallel (TBB): 0.3-0.6 s for the 99k-triangle gas station at the default size on two
// cores, plus about 0.15 s to encode the PNG.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "clusterbake/cluster_tree.h"
#include "clusterbake/image.h"
#include "clusterbake/scene.h"
#include "clusterbake/status.h"

namespace clusterbake {

struct HierarchyPictureOptions {
    // Tree depths to draw, one panel each, in this order (root = level 0). Range [0, 65535].
    std::vector<int> levels{10, 12, 14, 16, 18};
    // Size of one panel in pixels. Range [16, 8192].
    int panel_width = 640;
    int panel_height = 480;
    // Panels per row; 0 = 3 (the paper's layout) or fewer when there are fewer panels.
    int columns = 0;
    // Append a panel with the plain shaded scene after the level panels.
    bool shaded_panel = true;

    // The view. When `view` is set it is used; otherwise Scene::camera when present and
    // use_scene_camera; otherwise an automatic view of the whole scene from above and to the side
    // (direction (-1, 0.8, 1.4) from the bounds' centre, yfov 0.8 rad, the bounding sphere fitted).
    // The aspect ratio always comes from the panel.
    std::optional<Camera> view;
    bool use_scene_camera = true;

    // Skip the back side of single-sided faces (DESIGN.md: those are unlit there). This lets an
    // outside view look into rooms whose walls face inwards; double-sided faces are always drawn.
    bool cull_back_faces = true;
    // With cull_back_faces: draw no box for a node whose triangles are all culled (the near walls
    // of a room seen from outside), so the boxes show what the panel shows. Such boxes still
    // count in the label's K and in HierarchyPicture::box_counts.
    bool skip_culled_boxes = true;
    // How much the scene under the boxes is washed out towards light grey so the coloured boxes
    // stand out, in [0, 1] (0 = as shaded, 1 = blank). The shaded panel is never washed out.
    float wash_out = 0.55f;
    // Width of a box edge in pixels, in [0.5, 16].
    float line_width = 1.6f;
    // Opacity of box edge pixels that lie behind a surface, in [0, 1] (1 = all edges fully on top).
    float hidden_edge_opacity = 0.3f;
    // Draw the "level N (K boxes)" labels.
    bool labels = true;

    Status validate() const;
};

// The picture and what it shows.
struct HierarchyPicture {
    ImageRgb8 image;
    std::vector<size_t> box_counts;  // per entry of options.levels: boxes in that level's cut
    Camera view;                     // the camera actually used (aspect = panel's)
};

// Renders the picture. kInvalidInput when options are out of range, the tree is empty, or the
// tree does not belong to the scene (different triangle count).
Expected<HierarchyPicture> render_hierarchy_image(const Scene& scene, const ClusterTree& tree,
                                                  const HierarchyPictureOptions& options = {});

// Renders the picture and writes it as PNG (atomically). I/O failures name the path.
Status render_hierarchy_picture(const Scene& scene, const ClusterTree& tree,
                                const HierarchyPictureOptions& options,
                                const std::string& png_path);

// The nodes in the cut of `tree` at `level`: nodes at that depth and shallower leaves, in
// depth-first order. Exposed for tests and for other visualisations.
std::vector<uint32_t> hierarchy_cut(const ClusterTree& tree, int level);

}  // namespace clusterbake
