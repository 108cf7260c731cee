// The bake exporter: the user's original glTF with the lighting added as vertex attributes
// (DESIGN.md sections 2, 3, 6). Everything in the file that the bake does not need to touch is
// carried over: textures, images, samplers, materials, extensions, extras, node structure,
// animations, skins, cameras, KHR_lights_punctual. The output is always a GLB.
//
// Mesh modes (issue section 4 "Output"):
//   - original (export_baked_glb): the input topology untouched; each vertex value is the L2
//     fit of the element solution onto the piecewise-linear vertex basis (vertex_fit.h).
//   - refined (export_refined_glb): the solver's leaf elements become the triangles, made
//     crack-free by balancing and anchoring (refined_mesh.h), with the fitted values on the new
//     vertices. ExportOptions, the added attributes, instancing, materials and buffers below
//     are the same in both modes; what refined mode adds is under "Refined geometry".
//
// What is added to every baked primitive (a Scene object with values):
//   COLOR_0      VEC3, clamp(exposure * Q / pi, 0, 1) per channel, Q = H ("lighting", default)
//                or B ("radiance"); FLOAT, or UNSIGNED_SHORT normalized (byteStride 8, since
//                glTF aligns every vertex attribute element to 4 bytes). An existing COLOR_0 is
//                replaced in this primitive; its accessor stays in the file, so other users of it
//                are unaffected (accessors are never renumbered, nothing else can break).
//                COLOR_0 entries of the primitive's morph targets are removed: the baked light
//                is not a morphable quantity.
//   _IRRADIANCE  FLOAT VEC3, the irradiance H in W/m^2 (linear RGB), unclamped, no exposure, no
//                1/pi: the raw result, so nothing is lost to tone mapping. Values may be slightly
//                negative where the L2 fit undershoots next to a sharp shadow edge.
//   _RADIOSITY   FLOAT VEC3, B in W/m^2, unclamped; only when radiosity values are given.
// Each new attribute is one new accessor over one new bufferView at the end of the single GLB
// buffer.
//
// Instancing: a glTF mesh under several nodes is one Scene object per node and gets different
// light per node, so the mesh is duplicated: the first baked node keeps the original mesh entry
// when every node that references the mesh is baked; every other baked node gets a copy appended
// to `meshes` (same name, extras, morph weights; primitives share all untouched accessors, e.g.
// POSITION, NORMAL, TEXCOORD_0, indices) with its own COLOR_0 / _IRRADIANCE, and its `mesh`
// index points to the copy. An unbaked node (outside the default scene, or with every triangle
// dropped) keeps the original, unchanged mesh.
//
// Materials (unless options.unlit is false): each material used by a baked primitive gets
// `KHR_materials_unlit` (and the name in extensionsUsed), so viewers show baseColor x COLOR_0
// instead of lighting the surface again. A material that is also used by an unbaked primitive
// is left as it was for that one: the baked primitives get a copy with the extension (appended
// to `materials`, all references to textures shared). A baked primitive without a material gets
// one shared material appended: the glTF default material (section 3.9.6) plus the extension.
// Note: unlit shows baseColor x COLOR_0, which is the reflected radiance for the default
// "lighting" output; for "radiance" (B / pi, reflectance already included) viewers multiply by
// baseColor once more, and emissive factors are ignored by unlit viewers in either mode.
//
// Buffers: every buffer of the input (the GLB BIN chunk, data: URIs, and in trusted mode files
// beside the .gltf) is merged, in order, into the one GLB buffer, each at an 8-byte aligned
// offset; bufferViews are rebased. Images in external files (trusted mode) are embedded as
// bufferViews with their mimeType, so the GLB stands alone; images with data: URIs or in a
// bufferView are carried over as they are. Names and extras of buffers other than buffers[0]
// are lost in the merge. The JSON is edited as a document (nlohmann), never re-serialized from a
// parsed model, so unknown properties, extension payloads and number values survive exactly
// (object keys come out in sorted order).
//
// Refined geometry (refined mode only). A baked primitive whose object was subdivided gets new
// accessors for its whole geometry, appended like the colours; the old accessors stay in the
// file for other users. Every output vertex is a dyadic combination of at most three of the
// primitive's vertices (RefinedVertex), and its attributes are that combination of theirs, in
// the primitive's local space, so the node transform applies unchanged:
//   POSITION    FLOAT VEC3 with min / max (KHR_mesh_quantization inputs are dequantized).
//   NORMAL      FLOAT VEC3, interpolated and re-normalized (the nearest corner's if that is 0).
//   TANGENT     FLOAT VEC4: xyz interpolated and normalized, w (handedness) of the nearest
//               corner.
//   JOINTS_n, WEIGHTS_n, and every attribute of integer components that are not normalized
//               (e.g. feature ids) or of a matrix type: the nearest corner's element, bytes
//               unchanged (component type and normalization kept; interpolating joint indices
//               or their weights apart would bind the vertex to the wrong bones).
//   anything else (TEXCOORD_n, COLOR_n for n > 0, application attributes "_NAME"): float or
//               normalized components interpolated, written as FLOAT of the same type.
//   indices     UNSIGNED_SHORT when the vertex count is below 65535, else UNSIGNED_INT; mode
//               TRIANGLES (strips and fans become lists); wound for the node's transform (a
//               mirroring node gets the input's clockwise-in-world order back).
//   targets     morph targets are kept, not dropped: a target's deltas are vertex attributes
//               like the others, so each refined vertex gets the same combination of the
//               corners' deltas (FLOAT; POSITION deltas with min / max), and the primitive
//               morphs exactly as before. Their COLOR_0 entries are removed as above.
// Back sides (refined_mesh.h; BakeSettings double_sided "both"): a double-sided primitive's
// back side is a second copy of its surface in the same primitive, wound the other way, whose
// vertices have NORMAL and TANGENT negated (TANGENT.w too: the frame turns around), and its
// material is made single-sided (doubleSided removed; a copy when another primitive shares it),
// so viewers cull the side that faces away and show each side's own light.
// Instance copies (see Instancing) each get their own geometry accessors: the refinement
// follows the light, which differs per node. Existing _IRRADIANCE / _RADIOSITY attributes are
// replaced. KHR_draco_mesh_compression is
// removed from a refined primitive (its compressed data describes the old geometry), with a
// warning. Triangles the importer dropped (degenerate) are not in the refined geometry. A
// primitive whose triangles were not split at all (RefinedObject::subdivided false) keeps its
// geometry and only gets the colours, exactly as in original mode.
//
// Not handled yet: KHR_materials_variants mappings keep pointing at the lit materials; the
// instances inside one EXT_mesh_gpu_instancing node share one COLOR_0 (the importer draws the
// node once).
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "clusterbake/scene.h"
#include "clusterbake/sidecar_files.h"
#include "clusterbake/status.h"
#include "clusterbake/vec.h"

namespace clusterbake {

struct RefinedMesh;  // refined_mesh.h

// The solution per vertex of the original meshes. objects[i] belongs to Scene::objects[i], i.e.
// to one (node, mesh, primitive); its vectors are indexed like the vertices of that primitive
// (the POSITION accessor's elements, the numbers in Scene::source_vertices), and their size must
// be the primitive's vertex count (primitive_vertex_counts gives it). Vertices no triangle uses
// carry whatever was computed for them (fit_vertex_values gives 0).
struct BakedVertexValues {
    struct Object {
        std::vector<Vec3f> irradiance;  // H, W/m^2 per linear RGB channel; empty = not baked
        std::vector<Vec3f> radiosity;   // B = E + rho H, W/m^2; may be empty unless the
                                        // output is ExportOptions::Output::kRadiance
    };
    std::vector<Object> objects;        // size = Scene::objects.size()
};

struct ExportOptions {
    // What COLOR_0 shows (DESIGN.md 3).
    enum class Output {
        kLighting,  // H / pi: baseColor x COLOR_0 is the reflected radiance, textures kept
        kRadiance,  // B / pi: the final look (reflectance and emission included)
    };
    enum class ColorFormat {
        kFloat,    // FLOAT VEC3, 12 bytes a vertex
        kUnorm16,  // UNSIGNED_SHORT normalized VEC3 (c = round(v * 65535)), 8 bytes a vertex
    };

    Output output = Output::kLighting;
    ColorFormat color_format = ColorFormat::kFloat;
    // Linear multiplier applied to COLOR_0 before clamping (not to _IRRADIANCE / _RADIOSITY):
    // 2 = one stop brighter. Must be finite and > 0. Default 1.
    float exposure = 1.0f;
    // Add KHR_materials_unlit to baked materials (see above). Default true.
    bool unlit = true;
    // Untrusted mode (the server's): no file-system access; a buffer or image with an external
    // URI is refused (kInvalidInput), as ImportOptions::untrusted does. Default false (the CLI).
    bool untrusted = false;
    // Cap on the input plus the external files read (trusted mode). Default 512 MiB, as import.
    size_t max_bytes = size_t(512) << 20;
    // Trusted mode: when set, external files are read from this map instead of the file system
    // (sidecar_files.h), as ImportOptions::sidecar_files. Not owned; must outlive the call.
    const SidecarFiles* sidecar_files = nullptr;
};

// kInvalidInput naming the field when a setting is out of range.
Status validate(const ExportOptions& options);

struct ExportResult {
    std::vector<uint8_t> glb;           // the output file
    size_t baked_primitives = 0;        // primitives that got COLOR_0 / _IRRADIANCE
    size_t refined_primitives = 0;      // of those, primitives given refined geometry
    size_t mesh_copies = 0;             // meshes appended for instances
    size_t material_copies = 0;         // materials appended (unlit copies, unlit default)
    std::vector<std::string> warnings;  // located, human-readable; e.g. an image kept external
};

// The `original` mesh mode. `original_file` is the file the Scene was imported from (GLB, or
// .gltf text); external URIs resolve relative to base_dir in trusted mode. `scene` must be the
// result of importing exactly that file: each object's node, mesh and primitive are checked
// against it. Errors: kInvalidInput for bad options, values of the wrong count or size,
// non-finite values, a Scene that does not match the file, or a malformed file; kTooLarge over
// options.max_bytes or the 4 GiB GLB limit; kIoError when an external file cannot be read.
// Never throws.
Expected<ExportResult> export_baked_glb(std::span<const uint8_t> original_file, const Scene& scene,
                                        const BakedVertexValues& values,
                                        const ExportOptions& options = {},
                                        const std::string& base_dir = "");

// Reads `input_path` (its directory is the base directory), exports, and writes the GLB to
// `output_path` atomically (temporary file, fsync, rename). Messages name the failing path.
Status write_baked_glb(const std::string& input_path, const std::string& output_path,
                       const Scene& scene, const BakedVertexValues& values,
                       const ExportOptions& options = {});

// The `refined` mesh mode: as export_baked_glb, with each baked object's geometry and values
// from refined.objects[i] (for Scene::objects[i]; build_refined_mesh gives it). An object whose
// RefinedObject has no irradiance is not baked. Errors as export_baked_glb; besides,
// kInvalidInput when the refined mesh does not fit the scene or the file (object count,
// values per vertex, vertex indices, source vertices outside the primitive, weights) or an
// accessor the refined geometry must read is malformed (located: "accessors[7]: ...").
Expected<ExportResult> export_refined_glb(std::span<const uint8_t> original_file,
                                          const Scene& scene, const RefinedMesh& refined,
                                          const ExportOptions& options = {},
                                          const std::string& base_dir = "");

// Reads `input_path`, exports in refined mode, writes `output_path` atomically; as
// write_baked_glb.
Status write_refined_glb(const std::string& input_path, const std::string& output_path,
                         const Scene& scene, const RefinedMesh& refined,
                         const ExportOptions& options = {});

// The vertex count (POSITION accessor count) of each Scene object's primitive in the file, i.e.
// the sizes BakedVertexValues must have. Same errors as export_baked_glb for the file and scene.
Expected<std::vector<size_t>> primitive_vertex_counts(std::span<const uint8_t> original_file,
                                                      const Scene& scene);

}  // namespace clusterbake
