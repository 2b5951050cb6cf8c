# The C++ engine: scene loading, Embree BVH, the cache baker, OpenEXR cache I/O, the C ABI.
find_package(embree 3 REQUIRED)
find_package(OpenEXR 3 REQUIRED)
find_package(Imath REQUIRED)
find_package(TBB REQUIRED)
find_package(glm REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(GTest REQUIRED)
find_package(Threads REQUIRED)
# Run-time GLSL -> SPIR-V for light shaders (src/glsl.cpp): glslang and SPIRV-Tools as libraries
# (Debian's glslang-dev and spirv-tools, static).
find_package(glslang 12 CONFIG REQUIRED)
find_package(SPIRV-Tools CONFIG REQUIRED)
# Texture images: libspng (PNG) and libjpeg-turbo's TurboJPEG API (JPEG), both with plain error
# codes (no setjmp) and image-size limits; Debian's libspng-dev and libturbojpeg0-dev.
find_package(PkgConfig REQUIRED)
pkg_check_modules(SPNG REQUIRED IMPORTED_TARGET spng)
pkg_check_modules(TURBOJPEG REQUIRED IMPORTED_TARGET libturbojpeg)

file(GLOB RELIT_ENGINE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
list(FILTER RELIT_ENGINE_SOURCES EXCLUDE REGEX ".*/capi\\.cpp$")

# Everything but the C ABI, linked statically into the tests and the shared library.
add_library(relit_engine_core STATIC ${RELIT_ENGINE_SOURCES})
target_include_directories(relit_engine_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(relit_engine_core
  PUBLIC glm::glm OpenEXR::OpenEXR Imath::Imath
  PRIVATE OpenEXR::OpenEXRCore embree TBB::tbb nlohmann_json::nlohmann_json Threads::Threads
          PkgConfig::SPNG PkgConfig::TURBOJPEG
          glslang::glslang glslang::SPIRV glslang::glslang-default-resource-limits SPIRV-Tools-static)
target_compile_options(relit_engine_core PRIVATE -Wall -Wextra -Wno-unused-parameter)
target_compile_definitions(relit_engine_core PUBLIC
  RELIT_MAPPINGS_DIR="${CMAKE_CURRENT_SOURCE_DIR}/mappings")

# The C ABI (include/relit/relit.h) as the shared library the Rust crates link.
add_library(relit_engine SHARED src/capi.cpp)
target_link_libraries(relit_engine PRIVATE relit_engine_core)
set_target_properties(relit_engine PROPERTIES C_VISIBILITY_PRESET hidden CXX_VISIBILITY_PRESET hidden)

file(GLOB RELIT_ENGINE_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/tests/*_test.cpp)
add_executable(engine_tests ${RELIT_ENGINE_TESTS})
target_link_libraries(engine_tests PRIVATE relit_engine_core embree TBB::tbb nlohmann_json::nlohmann_json GTest::gtest GTest::gmock GTest::gtest_main)
target_compile_definitions(engine_tests PRIVATE RELIT_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/tests/data")
include(GoogleTest)
gtest_discover_tests(engine_tests DISCOVERY_MODE PRE_TEST PROPERTIES LABELS "cpp")
