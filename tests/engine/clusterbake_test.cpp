// The bake API (clusterbake.h): a bake from bytes to GLB, the same bytes alone and beside
// another bake, per-job threads, the options' JSON and its errors by key, the one light rule,
// the store (miss, hit, a damaged file rebuilt), progress and cancellation.
#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "clusterbake/clusterbake.h"
#include "clusterbake/gltf_scene_writer.h"
#include "clusterbake/scene_generators.h"

namespace clusterbake {
namespace {

namespace fs = std::filesystem;

// Under the sanitizers (10-15x slower) the bakes that take seconds here use the small Cornell
// box instead of the furnished room: the same code paths, a fraction of the links.
#ifdef CLUSTERBAKE_SANITIZED
constexpr bool kSanitized = true;
#else
constexpr bool kSanitized = false;
#endif

Scene room_for_a_test() { return kSanitized ? make_cornell_box() : make_furnished_room(1); }

ImportedScene import_generated(const Scene& scene, const std::string& name = "generated") {
    Expected<std::vector<uint8_t>> glb = scene_to_glb(scene);
    EXPECT_TRUE(glb) << glb.status().to_string();
    ImportSettings settings;
    settings.name = name;
    settings.untrusted = true;
    Expected<ImportedScene> imported = import_scene(*glb, settings);
    EXPECT_TRUE(imported) << imported.status().to_string();
    return std::move(*imported);
}

class TempDir {
public:
    TempDir() {
        path_ = fs::temp_directory_path() /
                ("clusterbake api " + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) +
                 "-" + ::testing::UnitTest::GetInstance()->current_test_info()->name());
        fs::remove_all(path_);
        fs::create_directories(path_);
    }
    ~TempDir() {
        std::error_code ec;
        fs::remove_all(path_, ec);
    }
    const fs::path& path() const { return path_; }

private:
    fs::path path_;
};

BakeSettings coarse() {
    BakeSettings s;
    s.eps = 0.05;
    return s;
}

TEST(BakeApi, BakesAGeneratedSceneFromBytesToAGlb) {
    const ImportedScene scene = import_generated(make_cornell_box());
    Expected<HierarchyHandle> hierarchy = prepare_hierarchy(scene, {}, nullptr);
    ASSERT_TRUE(hierarchy) << hierarchy.status().to_string();
    EXPECT_EQ(info(**hierarchy).cache, "off");
    BakeSettings settings = coarse();
    settings.preview = true;
    Expected<BakeResult> baked = bake(scene, **hierarchy, Lighting{}, settings);
    ASSERT_TRUE(baked) << baked.status().to_string();
    ASSERT_GE(baked->glb.size(), 12u);
    EXPECT_EQ(std::string(baked->glb.begin(), baked->glb.begin() + 4), "glTF");
    ASSERT_GE(baked->preview_png.size(), 8u);
    EXPECT_EQ(baked->preview_png[1], 'P');  // \x89PNG
    EXPECT_TRUE(baked->preview_exr.empty()) << "an EXR was not asked for";
    EXPECT_GT(baked->report.links, 0u);
    EXPECT_EQ(baked->report.triangles, scene.scene.triangle_count());
    const nlohmann::json report = nlohmann::json::parse(report_json(baked->report));
    for (const char* key : {"scene", "triangles", "stages", "links", "elements", "eps", "oracle",
                            "mesh", "output", "hierarchy_cache", "seconds", "warnings"})
        EXPECT_TRUE(report.contains(key)) << key;
    EXPECT_EQ(report["scene"], "generated");
    EXPECT_EQ(report["eps"].get<double>(), 0.05);
}

// The server runs bakes side by side: each must give the bytes it gives alone, whatever its
// thread count.
TEST(BakeApi, TwoBakesAtOnceGiveTheBytesOfEachAlone) {
    const ImportedScene room = import_generated(make_cornell_box(), "room");
    const ImportedScene furnished = import_generated(room_for_a_test(), "furnished");
    Expected<HierarchyHandle> h1 = prepare_hierarchy(room, {}, nullptr);
    Expected<HierarchyHandle> h2 = prepare_hierarchy(furnished, {}, nullptr);
    ASSERT_TRUE(h1 && h2);
    BakeSettings one_thread = coarse();
    one_thread.eps = 0.3;  // a second or two each
    one_thread.threads = 1;
    BakeSettings two_threads = one_thread;
    two_threads.threads = 2;
    // The furnished room's vertex gathers under a sky would take most of the time: the room's
    // output is fitted, the Cornell box's gathered.
    BakeSettings furnished_one = one_thread, furnished_two = two_threads;
    furnished_one.vertex_values = furnished_two.vertex_values = BakeSettings::VertexValues::kFit;
    Lighting sky;
    sky.sky = Vec3f(0.2f, 0.3f, 0.5f);
    Expected<BakeResult> alone1 = bake(room, **h1, Lighting{}, one_thread);
    Expected<BakeResult> alone2 = bake(furnished, **h2, sky, furnished_two);
    ASSERT_TRUE(alone1 && alone2);
    Expected<BakeResult> together1 = Status(StatusCode::kInternal, "not run");
    Expected<BakeResult> together2 = Status(StatusCode::kInternal, "not run");
    std::thread a([&] { together1 = bake(room, **h1, Lighting{}, two_threads); });
    std::thread b([&] { together2 = bake(furnished, **h2, sky, furnished_one); });
    a.join();
    b.join();
    ASSERT_TRUE(together1 && together2);
    EXPECT_TRUE(alone1->glb == together1->glb) << "the Cornell box differs beside another bake";
    EXPECT_TRUE(alone2->glb == together2->glb) << "the furnished room differs beside another bake";
}

TEST(BakeApi, OptionsJsonNamesTheFailingKey) {
    Expected<BakeOptions> ok = parse_bake_options(
        R"({"eps": 0.1, "oracle": "bf", "mesh": "original", "sky": [1, 2, 3],
            "emission": {"Light": [17, 12, 4]}, "threads": 2, "probes": [[0, 1, 0, 0, 2, 0]],
            "output_refinement": false})");
    ASSERT_TRUE(ok) << ok.status().to_string();
    EXPECT_EQ(ok->settings.eps, 0.1);
    EXPECT_FALSE(ok->settings.output_refinement);
    EXPECT_EQ(ok->settings.oracle, BakeSettings::Oracle::kBf);
    EXPECT_EQ(ok->settings.mesh, BakeSettings::Mesh::kOriginal);
    EXPECT_EQ(ok->settings.threads, 2u);
    ASSERT_TRUE(ok->lighting.sky.has_value());
    EXPECT_EQ(*ok->lighting.sky, Vec3f(1, 2, 3));
    ASSERT_EQ(ok->lighting.emission.size(), 1u);
    EXPECT_EQ(ok->lighting.emission[0].material, "Light");
    ASSERT_EQ(ok->settings.probes.size(), 1u);
    EXPECT_EQ(ok->settings.probes[0].normal.y, 1.0) << "the normal is normalised";

    struct Case {
        const char* json;
        const char* names;
    };
    const Case bad[] = {
        {R"({"epsilon": 0.1})", "epsilon"},
        {R"({"eps": "fine"})", "eps"},
        {R"({"eps": 0})", "eps"},
        {R"({"eps": 2})", "eps"},
        {R"({"oracle": "magic"})", "oracle"},
        {R"({"sky": [1, 2]})", "sky"},
        {R"({"sky": [1, -2, 3]})", "sky"},
        {R"({"threads": 1.5})", "threads"},
        {R"({"emission": {"Light": "bright"}})", "Light"},
        {R"({"probes": [[0, 0, 0, 0, 0, 0]]})", "probes[0]"},
        {R"({"sharp": 1})", "sharp"},
        {R"({"output_refinement": "no"})", "output_refinement"},
        {R"([1, 2])", "options"},
        {R"({"eps": 0.1)", "JSON"},
    };
    for (const Case& c : bad) {
        SCOPED_TRACE(c.json);
        Expected<BakeOptions> r = parse_bake_options(c.json);
        ASSERT_FALSE(r);
        EXPECT_EQ(r.status().code(), StatusCode::kInvalidInput);
        EXPECT_NE(r.status().message().find(c.names), std::string::npos) << r.status().message();
    }
    // Every key the table lists is one the parser takes.
    for (const SettingKey& key : bake_setting_keys()) {
        const std::string probe = "{\"" + std::string(key.key) + "\": null}";
        Expected<BakeOptions> r = parse_bake_options(probe);
        ASSERT_FALSE(r) << key.key;  // null is the wrong type for every key
        EXPECT_EQ(r.status().message().find("unknown option"), std::string::npos) << key.key;
    }
}

TEST(BakeApi, LightingHasOneRuleForAnyLight) {
    Scene dark = make_cornell_box();
    for (Material& m : dark.materials) m.emission = Vec3f(0.0f);
    const ImportedScene scene = import_generated(dark);
    const Status none = validate(Lighting{}, scene.scene);
    EXPECT_EQ(none.code(), StatusCode::kNothingToBake);
    EXPECT_NE(none.message().find("no light"), std::string::npos) << none.message();
    Lighting sky;
    sky.sky = Vec3f(1.0f);
    EXPECT_TRUE(validate(sky, scene.scene));
    Lighting zero_sky;
    zero_sky.sky = Vec3f(0.0f);
    EXPECT_FALSE(validate(zero_sky, scene.scene)) << "a black sky is no light";
    Lighting unknown;
    unknown.emission.push_back({"no such material", Vec3f(1.0f)});
    const Status named = validate(unknown, scene.scene);
    EXPECT_NE(named.message().find("no such material"), std::string::npos) << named.message();
    // The bake applies the same rule before any work.
    Expected<HierarchyHandle> hierarchy = prepare_hierarchy(scene, {}, nullptr);
    ASSERT_TRUE(hierarchy);
    Expected<BakeResult> baked = bake(scene, **hierarchy, Lighting{}, coarse());
    ASSERT_FALSE(baked);
    EXPECT_EQ(baked.status().code(), StatusCode::kNothingToBake);
}

TEST(BakeApi, StoreMissHitAndADamagedFileRebuilt) {
    TempDir dir;
    DirectoryStore store((dir.path() / "cache").string());
    const ImportedScene scene = import_generated(make_cornell_box());
    Expected<HierarchyHandle> first = prepare_hierarchy(scene, {}, &store);
    ASSERT_TRUE(first) << first.status().to_string();
    EXPECT_EQ(info(**first).cache, "miss");
    Expected<HierarchyHandle> second = prepare_hierarchy(scene, {}, &store);
    ASSERT_TRUE(second);
    EXPECT_EQ(info(**second).cache, "hit");
    EXPECT_TRUE(info(**second).warnings.empty());
    // Flip a byte in the middle of the file: detected, reported, rebuilt, rewritten.
    const std::string file = info(**second).location;
    {
        std::fstream f(file, std::ios::in | std::ios::out | std::ios::binary);
        f.seekp(std::streamoff(fs::file_size(file) / 2));
        f.put('\x5a');
    }
    Expected<HierarchyHandle> third = prepare_hierarchy(scene, {}, &store);
    ASSERT_TRUE(third) << third.status().to_string();
    EXPECT_EQ(info(**third).cache, "miss");
    ASSERT_EQ(info(**third).warnings.size(), 1u);
    EXPECT_NE(info(**third).warnings[0].find("damaged"), std::string::npos);
    Expected<HierarchyHandle> fourth = prepare_hierarchy(scene, {}, &store);
    ASSERT_TRUE(fourth);
    EXPECT_EQ(info(**fourth).cache, "hit") << "the rebuilt file was not stored again";
    // Names that would leave the directory are refused.
    EXPECT_FALSE(store.put("../escape", std::vector<uint8_t>{1}));
    EXPECT_FALSE(store.get("a/b"));
}

TEST(BakeApi, ProgressMovesForwardAndEndsDone) {
    const ImportedScene scene = import_generated(make_cornell_box());
    std::vector<ProgressSnapshot> seen;
    BakeProgress progress([&](const ProgressSnapshot& s) { seen.push_back(s); });
    Expected<HierarchyHandle> hierarchy = prepare_hierarchy(scene, {}, nullptr, &progress);
    ASSERT_TRUE(hierarchy);
    Expected<BakeResult> baked = bake(scene, **hierarchy, Lighting{}, coarse(), &progress);
    ASSERT_TRUE(baked) << baked.status().to_string();
    // Output refinement split leaves, so the vertices were gathered twice.
    EXPECT_GT(baked->report.output_splits, 0u);
    ASSERT_FALSE(seen.empty());
    double last = 0.0, last_gather = 0.0;
    bool solve_seen = false;
    // The stages in their documented order (clusterbake.h), each entered once: the bar must
    // not jump to the export's share before the vertex gathers, the larger half of a bake.
    const std::vector<std::string> order = {"hierarchy", "visibility", "solve", "gather",
                                            "export",    "probes",     "preview", "done"};
    std::vector<std::string> entered;
    for (const ProgressSnapshot& s : seen) {
        EXPECT_GE(s.fraction, last) << s.stage << "/" << s.detail;
        EXPECT_GE(s.stage_fraction, 0.0);
        EXPECT_LE(s.stage_fraction, 1.0);
        last = s.fraction;
        solve_seen |= s.stage == "solve" && s.stage_fraction > 0.0;
        // Each gather pass reports its own share of the stage, never from 0 again.
        if (s.stage == "gather") {
            EXPECT_GE(s.stage_fraction, last_gather) << s.detail;
            last_gather = s.stage_fraction;
        }
        if (entered.empty() || entered.back() != s.stage) {
            entered.push_back(s.stage);
            if (s.stage == "gather") {
                EXPECT_LT(s.fraction, 0.6) << "the gathers began at";
            }
        }
    }
    EXPECT_TRUE(solve_seen) << "the solve never reported";
    size_t next = 0;
    for (const std::string& stage : entered) {
        while (next < order.size() && order[next] != stage) ++next;
        EXPECT_LT(next, order.size()) << "stage " << stage << " out of order";
        if (next < order.size()) ++next;
    }
    EXPECT_NE(std::find(entered.begin(), entered.end(), "gather"), entered.end());
    EXPECT_EQ(progress.snapshot().stage, "done");
    EXPECT_EQ(progress.snapshot().fraction, 1.0);
    EXPECT_EQ(progress.snapshot().eta_seconds, 0.0);
}

TEST(BakeApi, ACancelStopsTheBakeWithinASecond) {
    const ImportedScene scene = import_generated(make_furnished_room(4));
    Expected<HierarchyHandle> hierarchy = prepare_hierarchy(scene, {}, nullptr);
    ASSERT_TRUE(hierarchy);
    BakeProgress progress;
    BakeSettings fine;  // the default eps: tens of seconds on this room
    Expected<BakeResult> result = Status(StatusCode::kInternal, "not run");
    std::atomic<bool> running{true};
    std::thread worker([&] {
        result = bake(scene, **hierarchy, Lighting{}, fine, &progress);
        running = false;
    });
    // Cancel once the solve is under way, then time how long the bake takes to return.
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
    while (progress.snapshot().stage != "solve" && running &&
           std::chrono::steady_clock::now() < deadline)
        std::this_thread::sleep_for(std::chrono::milliseconds(5));
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    const auto cancel_time = std::chrono::steady_clock::now();
    progress.cancel();
    worker.join();
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - cancel_time).count();
    ASSERT_FALSE(result) << "the bake finished before the cancel";
    EXPECT_EQ(result.status().code(), StatusCode::kCancelled);
#ifdef CLUSTERBAKE_SANITIZED
    constexpr double kLimit = 5.0;  // the sanitizers run the work between polls ~10x slower
#else
    constexpr double kLimit = 1.0;
#endif
    EXPECT_LT(seconds, kLimit) << "the bake took " << seconds << " s to stop";
    EXPECT_TRUE(progress.snapshot().cancelled);
}

TEST(BakeApi, AnAnytimeBakeOutOfTimeFitsItsVertexValues) {
    // max_seconds bounds the refinement; the vertex gathers after it would take as long again,
    // so a bake whose time ran out in the solve fits its vertex values, and says so.
    const ImportedScene scene = import_generated(make_cornell_box());
    Expected<HierarchyHandle> hierarchy = prepare_hierarchy(scene, {}, nullptr);
    ASSERT_TRUE(hierarchy);
    BakeSettings settings;  // the default eps: far more than 0.05 s of refinement
    settings.max_seconds = 0.05;
    Expected<BakeResult> r = bake(scene, **hierarchy, Lighting{}, settings);
    ASSERT_TRUE(r) << r.status().to_string();
    EXPECT_TRUE(r->report.cut_short);
    EXPECT_EQ(r->report.vertex_rays, 0u);
    bool warned = false;
    for (const std::string& w : r->report.warnings)
        warned |= w.find("the vertex values are fitted, not gathered") != std::string::npos;
    EXPECT_TRUE(warned);
}

TEST(BakeApi, AnAnytimeBakeEndsWithinItsMaxSeconds) {
    // The refinement stops when the pairs queued and the closing solve, at the rates measured so
    // far, would end after the solve's share; the gathers stop (and the values are fitted) as
    // soon as their rate says they would end after max_seconds. So the bake ends within 10% of
    // max_seconds (from the solve's start) plus the export, whose time the report states. Unlimited, this building bakes
    // for about a minute in a release build.
    const ImportedScene scene = import_generated(make_architectural_scene(20'000, 3));
    Expected<HierarchyHandle> hierarchy = prepare_hierarchy(scene, {}, nullptr);
    ASSERT_TRUE(hierarchy);
#ifdef CLUSTERBAKE_SANITIZED
    // Under the sanitizers, with another test beside it (ctest -j2), a solve's rate varies more
    // between rounds: 20% (measured: 22.3 s from the solve's start for 20 s, fitted values).
    constexpr double kMaxSeconds = 20.0, kSlack = 1.2;
#else
    constexpr double kMaxSeconds = 4.0, kSlack = 1.1;
#endif
    for (const BakeSettings::VertexValues values :
         {BakeSettings::VertexValues::kGather, BakeSettings::VertexValues::kFit}) {
        BakeSettings settings;
        settings.max_seconds = kMaxSeconds;
        settings.vertex_values = values;
        const auto start = std::chrono::steady_clock::now();
        Expected<BakeResult> r = bake(scene, **hierarchy, Lighting{}, settings);
        const double seconds =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
        ASSERT_TRUE(r) << r.status().to_string();
        EXPECT_TRUE(r->report.cut_short) << "the limit did not bind";
        // max_seconds counts from the solve's start: the Embree scene, built in bake() before
        // it, is not part of it (the import and hierarchy stages ran before bake()).
        double export_seconds = -1.0, before_solve = -1.0;
        for (const StageReport& stage : r->report.stages) {
            if (stage.name == "export") export_seconds = stage.seconds;
            if (stage.name == "visibility") before_solve = stage.seconds;
        }
        ASSERT_GE(before_solve, 0.0) << "no visibility stage in the report";
        ASSERT_GE(export_seconds, 0.0) << "no export stage in the report";
        std::printf("  vertex values %s: %.2f s for max_seconds %.0f (%.2f s before the solve, "
                    "export %.2f s)\n",
                    values == BakeSettings::VertexValues::kGather ? "gathered" : "fitted", seconds,
                    kMaxSeconds, before_solve, export_seconds);
        EXPECT_LT(seconds - before_solve, kSlack * kMaxSeconds + export_seconds)
            << "export " << export_seconds << " s, vertex values "
            << (values == BakeSettings::VertexValues::kGather ? "gathered" : "fitted");
    }
}

TEST(BakeApi, ImportRefusesAnEmptySceneAndKeepsTheBytes) {
    ImportSettings settings;
    settings.name = "upload";
    settings.untrusted = true;
    Expected<ImportedScene> garbage = import_scene({'n', 'o', 'p', 'e'}, settings);
    ASSERT_FALSE(garbage);
    EXPECT_EQ(garbage.status().code(), StatusCode::kInvalidInput);
    Expected<std::vector<uint8_t>> glb = scene_to_glb(make_cornell_box());
    ASSERT_TRUE(glb);
    Expected<ImportedScene> scene = import_scene(*glb, settings);
    ASSERT_TRUE(scene);
    ASSERT_TRUE(scene->original);
    EXPECT_TRUE(*scene->original == *glb);
    settings.max_bytes = glb->size() - 1;
    Expected<ImportedScene> big = import_scene(*glb, settings);
    ASSERT_FALSE(big);
    EXPECT_EQ(big.status().code(), StatusCode::kTooLarge);
}

}  // namespace
}  // namespace clusterbake

namespace clusterbake {
namespace {

std::vector<Probe> probes_over(const Scene& scene, size_t count) {
    std::vector<Probe> out;
    const size_t step = std::max<size_t>(1, scene.triangle_count() / count);
    for (size_t t = 0; t < scene.triangle_count() && out.size() < count; t += step) {
        const Vec3f c = (scene.p0[t] + scene.p1[t] + scene.p2[t]) * (1.0f / 3.0f);
        const Vec3f n = scene.normal[t];
        out.push_back({Vec3d{c.x, c.y, c.z}, Vec3d{n.x, n.y, n.z}});
    }
    return out;
}

double largest_relative_difference(const std::vector<Vec3f>& a, const std::vector<Vec3f>& b,
                                   double floor) {
    double worst = 0.0;
    for (size_t i = 0; i < a.size() && i < b.size(); ++i)
        for (int c = 0; c < 3; ++c) {
            if (std::isnan(a[i][c]) && std::isnan(b[i][c])) continue;
            worst = std::max(worst, std::abs(double(a[i][c]) - b[i][c]) /
                                        std::max(std::abs(double(b[i][c])), floor));
        }
    return worst;
}

double mean_sum(const std::vector<Vec3f>& v) {
    double sum = 0.0;
    size_t n = 0;
    for (const Vec3f& x : v)
        if (!std::isnan(x.x)) {
            sum += double(x.x) + x.y + x.z;
            ++n;
        }
    return n ? sum / double(n) : 0.0;
}

// Re-lighting starts from the links of an earlier bake: with the same light it gives the cold
// bake's values; with other light it solves again over the same links and refines further
// where that light asks for it.
TEST(BakeApi, RelightStartsFromTheLinksOfAnEarlierBake) {
    const ImportedScene scene = import_generated(room_for_a_test(), "room");
    Expected<HierarchyHandle> hierarchy = prepare_hierarchy(scene, {}, nullptr);
    ASSERT_TRUE(hierarchy);
    BakeSettings settings;
    settings.eps = 0.3;
    settings.probes = probes_over(scene.scene, 200);
    // What is re-used is the solve's; the output's vertex gathers would take most of the time
    // of these four bakes (and are tested in vertex_gather_test.cpp).
    settings.vertex_values = BakeSettings::VertexValues::kFit;
    Relight first;
    Expected<BakeResult> cold = bake(scene, **hierarchy, Lighting{}, settings, nullptr, &first);
    ASSERT_TRUE(cold) << cold.status().to_string();
    ASSERT_TRUE(first.solved);
    EXPECT_FALSE(cold->report.links_reused);

    // The same light again, from those links.
    Relight again{first.solved, nullptr};
    Expected<BakeResult> same = bake(scene, **hierarchy, Lighting{}, settings, nullptr, &again);
    ASSERT_TRUE(same) << same.status().to_string();
    EXPECT_TRUE(same->report.links_reused) << same->report.relight_why;
    EXPECT_EQ(same->report.reused_links, cold->report.links);
    EXPECT_EQ(same->report.links, cold->report.links) << "the same light refined further";
    // Relative to the value or, for probes darker than the mean, to the mean: within 1e-2. The
    // re-lit solve starts at the cold one's B and sweeps at least once more; a solve stops when
    // a sweep changes B by less than 1e-4 of the largest B (the lamps', far above the walls'),
    // so one more sweep still moves the walls: measured 5.9e-3 here, 2.0e-3 at eps 0.1.
    const double floor = mean_sum(cold->probe_irradiance) / 3.0;
    EXPECT_LT(largest_relative_difference(same->probe_irradiance, cold->probe_irradiance, floor),
              1e-2);

    // Other light: the lamps dimmer and bluer; against a cold bake of it.
    Lighting other;
    other.emission_scale = Vec3f(0.5f, 0.6f, 0.9f);
    Relight relit{first.solved, nullptr};
    const auto t0 = std::chrono::steady_clock::now();
    Expected<BakeResult> warm = bake(scene, **hierarchy, other, settings, nullptr, &relit);
    const auto t1 = std::chrono::steady_clock::now();
    Expected<BakeResult> reference = bake(scene, **hierarchy, other, settings);
    const auto t2 = std::chrono::steady_clock::now();
    ASSERT_TRUE(warm && reference);
    EXPECT_TRUE(warm->report.links_reused);
    const double mean_warm = mean_sum(warm->probe_irradiance);
    const double mean_cold = mean_sum(reference->probe_irradiance);
    // Two link structures refined to the same eps: their means agree to the discretisation.
    EXPECT_NEAR(mean_warm / mean_cold, 1.0, 0.02);
    std::printf("  relight %.2f s, cold %.2f s; %zu links reused, %zu after, %zu cold\n",
                std::chrono::duration<double>(t1 - t0).count(),
                std::chrono::duration<double>(t2 - t1).count(), warm->report.reused_links,
                warm->report.links, reference->report.links);

    // Links of another eps are not used, and the report says why.
    BakeSettings finer = settings;
    finer.eps = 0.04;
    Relight mismatch{first.solved, nullptr};
    Expected<BakeResult> other_eps = bake(scene, **hierarchy, other, finer, nullptr, &mismatch);
    ASSERT_TRUE(other_eps);
    EXPECT_FALSE(other_eps->report.links_reused);
    EXPECT_NE(other_eps->report.relight_why.find("eps"), std::string::npos)
        << other_eps->report.relight_why;
}

}  // namespace
}  // namespace clusterbake
