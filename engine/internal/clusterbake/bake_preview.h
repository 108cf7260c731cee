// The bake preview: a picture of the baked scene, so a person can look at the result. Every
// triangle is drawn with the displayed radiance at its three corners (typically
// reflectance x H / pi + Le, the light the bake says leaves the surface), interpolated across it
// (Gouraud, perspective-correct) with no further shading: the bake IS the lighting. The view is
// Scene::camera when the scene has one, else the automatic view of hierarchy_picture.h (from
// above and to the side, the whole scene fitted).
//
// Outputs:
//   PNG  exposure x value, tone-mapped (BakePreviewOptions::ToneMap: clamp to [0, 1] by default,
//        as a glTF viewer shows the clamped COLOR_0, or Reinhard x / (1 + x) per channel to
//        keep bright areas apart), sRGB-encoded, 8 bits.
//   EXR  (optional) the linear values without exposure or tone mapping, RGB half floats
//        (OpenEXR's RgbaOutputFile, ZIP compression); values beyond the half range (65504)
//        are stored as 65504 rather than infinity. The background is the background colour.
// Both files are written atomically (temporary file, fsync, rename).
//
// Cost: one z-buffered pass over the triangles plus the encoding; at the default 960 x 720,
// 0.16 s for the Cornell box and 0.19 s for the 6k-triangle furnished room, PNG and EXR
// together, most of it the encoding.
#pragma once

#include <array>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "clusterbake/image.h"
#include "clusterbake/scene.h"
#include "clusterbake/status.h"
#include "clusterbake/vec.h"

namespace clusterbake {

struct BakePreviewOptions {
    // Image size in pixels. Range [16, 8192].
    int width = 960;
    int height = 720;

    // The view: `view` when set; otherwise Scene::camera when present and use_scene_camera;
    // otherwise the automatic view. The aspect ratio always comes from the image size.
    std::optional<Camera> view;
    bool use_scene_camera = true;

    // Skip the back side of every face, double-sided ones included: the solver bakes the front
    // side only, so a back side would show light that belongs to the other side (the outside
    // of a room's ceiling lit like the inside). It also lets an outside view look into rooms
    // whose walls face inwards. false draws back sides with the front's value.
    bool cull_back_faces = true;

    // PNG only: the linear multiplier before tone mapping (2 = one stop brighter). Finite, > 0.
    float exposure = 1.0f;
    enum class ToneMap {
        kClamp,     // min(x, 1): exact for values <= 1, bright areas saturate
        kReinhard,  // x / (1 + x) per channel: never saturates, compresses the highlights
    };
    ToneMap tone_map = ToneMap::kClamp;

    // Linear RGB where no triangle is seen, in both outputs (before exposure for the PNG, which
    // does not apply it to the background). Finite, >= 0.
    Vec3f background{0.0f};

    Status validate() const;
};

// The rendered preview.
struct BakePreview {
    int width = 0, height = 0;
    std::vector<Vec3f> radiance;  // linear values, row-major, top row first (the EXR's content)
    std::vector<uint8_t> covered; // 1 where a triangle was drawn, 0 for background
    ImageRgb8 image;              // the PNG's content
    Camera view;                  // the camera actually used (aspect = the image's)
};

// Renders the preview. corner_values holds one entry per scene triangle: the displayed linear
// RGB value at p0, p1, p2. kInvalidInput when the options are out of range, the count differs
// from the triangle count, or a value is not finite.
Expected<BakePreview> render_bake_preview(const Scene& scene,
                                          std::span<const std::array<Vec3f, 3>> corner_values,
                                          const BakePreviewOptions& options = {});

// Renders the preview and writes the PNG to png_path and the EXR to exr_path, each only when its
// path is not empty (kInvalidInput when both are). I/O failures are kIoError naming the path; a
// failed EXR leaves the PNG written.
Status write_bake_preview(const Scene& scene, std::span<const std::array<Vec3f, 3>> corner_values,
                          const BakePreviewOptions& options, const std::string& png_path,
                          const std::string& exr_path);

// The EXR bytes (RGB half, ZIP) of the preview's linear values. Exposed for tests.
Expected<std::vector<uint8_t>> encode_bake_preview_exr(const BakePreview& preview);

}  // namespace clusterbake
