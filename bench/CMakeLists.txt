# Benchmarks print figures and name the device; they never pass or fail on time.
# Run them with: cmake --build build --target bench
add_executable(bench_bake bake_bench.cpp)
find_package(nlohmann_json 3 REQUIRED)
target_link_libraries(bench_bake PRIVATE relit_engine_core nlohmann_json::nlohmann_json)

add_custom_target(bench
  COMMAND $<TARGET_FILE:bench_bake>
  COMMAND ${CMAKE_BINARY_DIR}/cargo/release/relit-bench
  DEPENDS bench_bake relit_cargo
  USES_TERMINAL
  COMMENT "relit benchmarks")
