// report_json (clusterbake.h): the one JSON shape of a bake's report.
#include <nlohmann/json.hpp>

#include "clusterbake/clusterbake.h"

namespace clusterbake {

std::string report_json(const BakeReport& r, int indent) {
    using json = nlohmann::json;
    const BakeSettings& s = r.settings;
    json out;
    out["scene"] = r.scene;
    out["triangles"] = r.triangles;
    out["dropped_triangles"] = r.dropped_triangles;
    json stages = json::array();
    for (const StageReport& st : r.stages)
        stages.push_back({{"name", st.name}, {"ran", st.ran}, {"seconds", st.seconds},
                          {"why", st.why}, {"peak_rss_mb", st.peak_rss_mb}});
    out["stages"] = stages;
    out["links"] = r.links;
    out["elements"] = r.elements;
    out["sweeps"] = r.sweeps;
    out["refine_rounds"] = r.refine_rounds;
    out["shadow_rays"] = r.shadow_rays;
    out["final_change"] = r.final_change;
    out["ambient_corrections"] = r.ambient_corrections;
    out["direct_rays"] = r.direct_rays;
    out["enclosed_elements"] = r.enclosed_elements;
    out["normalisation"] = {{"min", r.normalisation_min}, {"max", r.normalisation_max}};
    out["error_estimate"] = r.error_estimate;
    out["error_estimate_max"] = r.error_estimate_max;
    out["cut_short"] = r.cut_short;
    out["max_seconds"] = s.max_seconds;
    out["oracle"] = s.oracle == BakeSettings::Oracle::kBf ? "bf" : "error";
    out["mesh"] = s.mesh == BakeSettings::Mesh::kRefined ? "refined" : "original";
    out["sharp"] = s.sharp;
    out["output_refinement"] = s.output_refinement;
    out["double_sided"] =
        s.double_sided == BakeSettings::DoubleSided::kBrighter ? "brighter" : "both";
    out["output_back_sides"] = r.output_back_sides;
    out["double_sided_twins"] = r.double_sided_twins;
    out["enclosed_back_sides"] = r.enclosed_back_sides;
    out["punctual_lights"] = r.punctual_lights;
    out["sky"] = r.sky;
    out["hierarchy_cache"] = r.hierarchy_cache;
    out["peak_rss_mb"] = r.peak_rss_mb;
    out["eps"] = s.eps;
    out["output"] = s.output == BakeSettings::Output::kRadiance ? "radiance" : "lighting";
    out["exposure"] = s.exposure;
    out["threads"] = s.threads;
    out["unlit"] = s.unlit;
    out["clamped_vertex_channels"] = r.clamped_vertex_channels;
    out["output_triangles"] = r.output_triangles;
    out["probe_rays"] = r.probe_rays;
    out["vertex_rays"] = r.vertex_rays;
    out["output_splits"] = r.output_splits;
    out["relight"] = {{"links_reused", r.links_reused},
                      {"reused_links", r.reused_links},
                      {"why", r.relight_why}};
    out["seconds"] = r.seconds;
    out["warnings"] = r.warnings;
    // Messages may quote bytes of a broken file: never let invalid UTF-8 fail the report.
    return out.dump(indent, ' ', false, json::error_handler_t::replace);
}

}  // namespace clusterbake
