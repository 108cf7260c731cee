// Deterministic procedural scenes, built directly as clusterbake::Scene, for self-contained
// tests, the bundled sample and benchmarks (the real scenes in ../shared/scenes are optional).
//
// Conventions shared by every generator:
//   - metres, right-handed, Y up (glTF's convention);
//   - every face is single-sided (Material::double_sided = false) with its counter-clockwise
//     front facing the side that is meant to be seen and lit (into a room, out of a block);
//   - each wall, block or piece of furniture is one SceneObject, its triangles contiguous;
//     SceneObject::node = mesh = object index and primitive = 0, the layout write_scene_glb
//     (gltf_scene_writer.h) produces (it splits an object with several materials into one
//     primitive per material, so primitive is only exact for single-material objects);
//     source_vertices number the corners
//     3t, 3t + 1, 3t + 2 within the object (no shared vertices);
//   - reflectances are the linear RGB of the Cornell box measurements (see make_cornell_box);
//     emitters use a material named "Light" with Le = (17, 12, 4) nits.
// The same arguments always give the same scene, bit for bit, on every platform: randomness comes
// from a counter-based splitmix64 hash, never from std::rand or <random> distributions.
#pragma once

#include <cstddef>
#include <cstdint>

#include "clusterbake/scene.h"

namespace clusterbake {

// The Cornell box from Cornell University's published measurements ("Cornell Box Data",
// www.graphics.cornell.edu/online/box/data.html), converted from millimetres to metres: floor
// about 0.556 x 0.559, height 0.5488, the short and the tall block at their published corners, the
// 0.130 x 0.105 light in a matching hole in the ceiling (so no two surfaces overlap). Open front
// (no wall at z = 0); the published camera at (0.278, 0.273, -0.800) looking +z (yfov 39.3 deg,
// 35 mm lens on a 25 mm film). 38 triangles, 8 objects.
Scene make_cornell_box();

// The project's bundled sample: a closed 6 x 5 x 3 m room with the Cornell colours (red wall at
// -x, green at +x, the rest white), an emissive panel just below the ceiling, and furniture made of
// boxes and cylinders, each piece one object: "table_0".."table_1" (4 legs each), "chair_0"..
// "chair_5" (seat, 4 legs, backrest), "shelf_0" with "books_0", "lamp_0", "cabinet_0", plus
// "floor", "ceiling", "wall_*" and "ceiling_light". Walls, floor and ceiling are grids of
// `tessellation` cells per metre (clamped to [1, 64]); the default 4 gives 6,052 triangles (1:
// 2,272; 8: 18,148). Has a Camera inside the room, in a corner under the ceiling, looking at the
// furniture (and at the same two walls an automatic outside view sees).
Scene make_furnished_room(int tessellation = 4);

// A building for benchmarks ("architectural, not random soup"): storeys of rooms on a grid,
// interior walls with door openings, a floor, a ceiling and a ceiling light per room, and seeded
// furniture (meeting tables with chairs, desks with monitors, shelves with books, cabinets, lamps).
// Furniture takes about half of the budget; the grid density of walls, floors and ceilings is then
// chosen so that the triangle count meets target_triangles: within 10% for targets >= 5,000
// (measured within 1% from 5k to 1M). Every wall piece, door frame, floor, ceiling, light and
// piece of furniture is one object.
// 1M triangles (about 420 rooms, 7,700 objects) take about 0.1 s to generate.
Scene make_architectural_scene(size_t target_triangles, uint64_t seed);

// Furnaces for the stiff cases (error-report issue, section 3): the inside of a closed unit cube
// (each face cells x cells quads) or of a unit sphere (an octahedron subdivided `levels` times:
// 8 * 4^levels triangles, corners on the sphere), every triangle facing in, all of one material
// "furnace" with the given reflectance and emitted radiance. Closed, so B = E / (1 - rho)
// everywhere, E = pi * Le. One object each. cells is clamped to [1, 64], levels to [0, 6].
Scene make_furnace_box(int cells, float reflectance, Vec3f emission);
Scene make_furnace_sphere(int levels, float reflectance, Vec3f emission);

}  // namespace clusterbake
