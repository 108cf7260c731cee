cmake_minimum_required(VERSION 3.22)
project(clusterbake VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

option(CLUSTERBAKE_WERROR "Treat warnings on our own code as errors" OFF)
option(CLUSTERBAKE_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(CLUSTERBAKE_FUZZ "Build the libFuzzer harnesses (needs clang)" OFF)
option(CLUSTERBAKE_TESTS "Build the GoogleTest suite" ON)
option(CLUSTERBAKE_BENCHMARKS "Build the benchmarks in tests/bench" ON)

find_package(embree 3 REQUIRED)
find_package(TBB REQUIRED)
find_package(TinyGLTF REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(Threads REQUIRED)
find_package(OpenEXR 3 REQUIRED)
find_path(STB_INCLUDE_DIR stb_image_write.h PATH_SUFFIXES stb REQUIRED)

# Warnings and sanitizers apply to our targets only, never to the packages we use.
add_library(clusterbake_flags INTERFACE)
target_compile_options(clusterbake_flags INTERFACE -Wall -Wextra -Wshadow
  $<$<BOOL:${CLUSTERBAKE_WERROR}>:-Werror>
  # GCC 12 reports -Wrestrict false positives inside std::string concatenation (GCC bug 105329).
  $<$<CXX_COMPILER_ID:GNU>:-Wno-restrict>)
if(CLUSTERBAKE_SANITIZE)
  target_compile_options(clusterbake_flags INTERFACE
    -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  target_link_options(clusterbake_flags INTERFACE -fsanitize=address,undefined)
  # Tests that bake whole scenes skip themselves here: 10x slower, they would not fit in CI.
  target_compile_definitions(clusterbake_flags INTERFACE CLUSTERBAKE_SANITIZED=1)
endif()

if(CLUSTERBAKE_FUZZ)
  # Coverage instrumentation for libFuzzer in everything we build; the harnesses add the driver.
  target_compile_options(clusterbake_flags INTERFACE -fsanitize=fuzzer-no-link)
endif()

# ---- engine library ------------------------------------------------------------------------
# Public: engine/include (the bake API, clusterbake.h, and the plain types it uses), all that
# the server may include. Internal: engine/internal (one header per concept of the engine), for
# the engine's own tool, the diagnostics, tests and benchmarks, through clusterbake_internal.
# The engine's file formats, a library of their own: glTF import and validation, the export
# (with the refined mesh it writes) and the hierarchy file, without the solver or Embree. The
# fuzzers link only this, so their build compiles half the engine.
set(CLUSTERBAKE_FORMAT_NAMES atomic_write check cluster_cache element_hierarchy glb_container
  gltf_export gltf_export_accessors gltf_export_attributes gltf_export_buffers gltf_export_checks
  gltf_export_document gltf_export_materials gltf_export_refined gltf_import gltf_uri gltf_validate
  hash log read_file refined_mesh scene vertex_fit)
set(CLUSTERBAKE_FORMAT_SOURCES ${CLUSTERBAKE_FORMAT_NAMES})
list(TRANSFORM CLUSTERBAKE_FORMAT_SOURCES PREPEND ${PROJECT_SOURCE_DIR}/engine/src/)
list(TRANSFORM CLUSTERBAKE_FORMAT_SOURCES APPEND .cpp)
add_library(clusterbake_formats STATIC ${CLUSTERBAKE_FORMAT_SOURCES})
target_include_directories(clusterbake_formats PUBLIC ${PROJECT_SOURCE_DIR}/engine/include
  PRIVATE ${PROJECT_SOURCE_DIR}/engine/internal ${PROJECT_SOURCE_DIR}/engine/src ${STB_INCLUDE_DIR})
target_link_libraries(clusterbake_formats
  PUBLIC clusterbake_flags TBB::tbb
  PRIVATE TinyGLTF::TinyGLTF nlohmann_json::nlohmann_json Threads::Threads)

file(GLOB CLUSTERBAKE_ENGINE_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/engine/src/*.cpp)
list(REMOVE_ITEM CLUSTERBAKE_ENGINE_SOURCES ${CLUSTERBAKE_FORMAT_SOURCES})
add_library(clusterbake_engine STATIC ${CLUSTERBAKE_ENGINE_SOURCES})
target_include_directories(clusterbake_engine PUBLIC ${PROJECT_SOURCE_DIR}/engine/include
  PRIVATE ${PROJECT_SOURCE_DIR}/engine/internal ${PROJECT_SOURCE_DIR}/engine/src ${STB_INCLUDE_DIR})
target_link_libraries(clusterbake_engine
  PUBLIC clusterbake_formats clusterbake_flags TBB::tbb
  PRIVATE embree TinyGLTF::TinyGLTF nlohmann_json::nlohmann_json Threads::Threads
  OpenEXR::OpenEXR)

add_library(clusterbake_internal INTERFACE)
target_include_directories(clusterbake_internal INTERFACE ${PROJECT_SOURCE_DIR}/engine/internal)
target_link_libraries(clusterbake_internal INTERFACE clusterbake_engine)

# ---- diagnostics -------------------------------------------------------------------------------
# What checks and shows the engine but is no part of a bake: the Monte Carlo reference, the error
# plots, generated scenes and their writer, hierarchy statistics and pictures. The CLI, tests and
# benchmarks link it; the server does not.
file(GLOB CLUSTERBAKE_DIAGNOSTICS_SOURCES CONFIGURE_DEPENDS
  ${PROJECT_SOURCE_DIR}/engine/diagnostics/src/*.cpp)
add_library(clusterbake_diagnostics STATIC ${CLUSTERBAKE_DIAGNOSTICS_SOURCES})
target_include_directories(clusterbake_diagnostics
  PUBLIC ${PROJECT_SOURCE_DIR}/engine/diagnostics/include
  PRIVATE ${PROJECT_SOURCE_DIR}/engine/src ${STB_INCLUDE_DIR})
target_link_libraries(clusterbake_diagnostics PUBLIC clusterbake_internal
  PRIVATE embree nlohmann_json::nlohmann_json Threads::Threads)

# ---- command-line tool -----------------------------------------------------------------------
file(GLOB CLUSTERBAKE_TOOL_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/engine/tools/*.cpp)
add_executable(clusterbake ${CLUSTERBAKE_TOOL_SOURCES})
target_link_libraries(clusterbake PRIVATE clusterbake_diagnostics nlohmann_json::nlohmann_json)

# ---- server ----------------------------------------------------------------------------------
# The HTTP service (DESIGN.md 7) over the engine's bake API; cpp-httplib from its pkg-config file,
# whose flags (OpenSSL, zlib, Brotli support) must match the library's build.
option(CLUSTERBAKE_SERVER "Build the HTTP server (needs libcpp-httplib-dev)" ON)
if(CLUSTERBAKE_SERVER)
  find_package(PkgConfig REQUIRED)
  pkg_check_modules(CPP_HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
  file(GLOB CLUSTERBAKE_SERVER_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/server/*.cpp)
  add_executable(clusterbake-server ${CLUSTERBAKE_SERVER_SOURCES})
  target_link_libraries(clusterbake-server PRIVATE clusterbake_engine PkgConfig::CPP_HTTPLIB
    nlohmann_json::nlohmann_json Threads::Threads)
endif()

# ---- tests -----------------------------------------------------------------------------------
if(CLUSTERBAKE_TESTS OR CLUSTERBAKE_BENCHMARKS)
  # Helpers shared by tests and benchmarks (e.g. the Embree reference BVH).
  file(GLOB CLUSTERBAKE_TEST_SUPPORT_SOURCES CONFIGURE_DEPENDS
    ${PROJECT_SOURCE_DIR}/tests/support/*.cpp)
  add_library(clusterbake_test_support STATIC ${CLUSTERBAKE_TEST_SUPPORT_SOURCES})
  target_include_directories(clusterbake_test_support PUBLIC ${PROJECT_SOURCE_DIR}/tests/support)
  target_link_libraries(clusterbake_test_support PUBLIC clusterbake_diagnostics embree)
  target_compile_definitions(clusterbake_test_support PUBLIC
    CLUSTERBAKE_SHARED_SCENES="${PROJECT_SOURCE_DIR}/../shared/scenes")
endif()

if(CLUSTERBAKE_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
  file(GLOB CLUSTERBAKE_TEST_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/tests/engine/*_test.cpp)
  add_executable(engine_tests ${CLUSTERBAKE_TEST_SOURCES})
  target_include_directories(engine_tests PRIVATE ${PROJECT_SOURCE_DIR}/engine/src)
  target_link_libraries(engine_tests PRIVATE clusterbake_test_support GTest::gtest GTest::gtest_main
    TinyGLTF::TinyGLTF nlohmann_json::nlohmann_json OpenEXR::OpenEXR)
  # The Cli* tests run the tool (tests/engine/cli_test.cpp); without this they would skip, or run
  # a stale binary, after building engine_tests alone.
  add_dependencies(engine_tests clusterbake)
  gtest_discover_tests(engine_tests DISCOVERY_TIMEOUT 60
    PROPERTIES ENVIRONMENT "CLUSTERBAKE_CLI=$<TARGET_FILE:clusterbake>")
endif()

# ---- benchmarks ------------------------------------------------------------------------------
if(CLUSTERBAKE_BENCHMARKS)
  find_package(benchmark REQUIRED)
  file(GLOB CLUSTERBAKE_BENCH_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/tests/bench/*.cpp)
  foreach(source ${CLUSTERBAKE_BENCH_SOURCES})
    get_filename_component(name ${source} NAME_WE)
    add_executable(${name} ${source})
    target_link_libraries(${name} PRIVATE clusterbake_test_support benchmark::benchmark)
  endforeach()
endif()

# ---- fuzzers ---------------------------------------------------------------------------------
if(CLUSTERBAKE_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "CLUSTERBAKE_FUZZ needs clang (libFuzzer)")
  endif()
  file(GLOB CLUSTERBAKE_FUZZ_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/engine/fuzz/*_fuzz.cpp)
  foreach(source ${CLUSTERBAKE_FUZZ_SOURCES})
    get_filename_component(name ${source} NAME_WE)
    add_executable(${name} ${source})
    target_compile_options(${name} PRIVATE -fsanitize=fuzzer)
    target_link_options(${name} PRIVATE -fsanitize=fuzzer)
    target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/engine/internal)
    target_link_libraries(${name} PRIVATE clusterbake_formats)
  endforeach()
endif()
