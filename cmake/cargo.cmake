# The cargo workspace, driven from CMake (no Corrosion here: TOOLCHAIN.md). Cargo builds into
# the CMake build tree and gets the C++ engine library and the SPIR-V directory from it.
find_program(CARGO cargo HINTS $ENV{HOME}/.cargo/bin REQUIRED)

set(RELIT_CARGO_TARGET_DIR ${CMAKE_BINARY_DIR}/cargo)
set(RELIT_CARGO_ENV
  CARGO_TARGET_DIR=${RELIT_CARGO_TARGET_DIR}
  RELIT_ENGINE_LIB_DIR=${CMAKE_BINARY_DIR}/lib
  RELIT_SPIRV_DIR=${CMAKE_BINARY_DIR}/spirv
  RELIT_WEB_DIR=${RELIT_WEB_DIR})

# Builds the binaries and the test executables (so ctest only runs them), then puts the tool
# at build/bin/relit. Cargo decides itself what is up to date, so this always runs.
add_custom_target(relit_cargo ALL
  COMMAND ${CMAKE_COMMAND} -E env ${RELIT_CARGO_ENV} ${CARGO} build --release --workspace --bins
  COMMAND ${CMAKE_COMMAND} -E env ${RELIT_CARGO_ENV} ${CARGO} test --release --workspace --no-run --quiet
  COMMAND ${CMAKE_COMMAND} -E env ${RELIT_CARGO_ENV} ${CARGO} test --release -p relit --test golden --no-run --quiet
  COMMAND ${CMAKE_COMMAND} -E copy_if_different ${RELIT_CARGO_TARGET_DIR}/release/relit ${CMAKE_BINARY_DIR}/bin/relit
  WORKING_DIRECTORY ${CMAKE_SOURCE_DIR}
  USES_TERMINAL
  COMMENT "cargo: building the Rust workspace")
add_dependencies(relit_cargo relit_engine relit_spirv relit_web)

# The Rust tests as ctest entries: the crates' unit tests, their doc tests, and one entry per
# integration test file (CRATE/tests/*.rs; the server's start real
# servers, clusters and browsers). Each has a timeout of its own, `ctest -j` runs them side by
# side, and a failure names its suite (the single `cargo test --workspace` entry this replaces
# took 1370 s of its 1500 s on a loaded machine). Every entry selects `--workspace`, so cargo
# resolves features as the build above did and compiles nothing at test time (`-p CRATE` would
# resolve them for that crate alone and rebuild its dependencies).
# Without backtraces a failing test's message is the last thing it prints (CI keeps the tail of a
# long log); RUST_BACKTRACE=1 on a rerun gives them.
function(relit_cargo_test name timeout)
  add_test(NAME ${name}
    COMMAND ${CMAKE_COMMAND} -E env ${RELIT_CARGO_ENV} ${RELIT_TEST_ENV} RELIT_BIN=${CMAKE_BINARY_DIR}/bin/relit
            RUST_BACKTRACE=0 ${CARGO} test --release --workspace ${ARGN}
    WORKING_DIRECTORY ${CMAKE_SOURCE_DIR})
  set_tests_properties(${name} PROPERTIES LABELS "rust" TIMEOUT ${timeout})
endfunction()
relit_cargo_test(cargo_units 600 --lib --bins)
relit_cargo_test(cargo_doc 600 --doc)
# Every integration test file is a suite (CONFIGURE_DEPENDS: a new file is picked up by the next
# build); server/tests/golden.rs has `test = false` and its own entry below.
file(GLOB RELIT_CARGO_SUITES CONFIGURE_DEPENDS
  ${CMAKE_SOURCE_DIR}/*/tests/*.rs ${CMAKE_SOURCE_DIR}/engine/rust/tests/*.rs)
foreach(suite ${RELIT_CARGO_SUITES})
  get_filename_component(name ${suite} NAME_WE)
  get_filename_component(dir ${suite} DIRECTORY)
  get_filename_component(dir ${dir} DIRECTORY)
  get_filename_component(crate ${dir} NAME)
  if(NOT name STREQUAL "golden")
    relit_cargo_test(cargo_${crate}_${name} 1200 --test ${name})
  endif()
endforeach()

# The golden images (tests/golden, server/tests/golden.rs) on their own, so the nightly
# lavapipe image diffs can run just them: ctest -L golden. Their cargo target has
# `test = false` (server/Cargo.toml), so the cargo entries above do not run them a second time.
add_test(NAME golden
  COMMAND ${CMAKE_COMMAND} -E env ${RELIT_CARGO_ENV} ${RELIT_TEST_ENV}
          ${CARGO} test --release -p relit --test golden
  WORKING_DIRECTORY ${CMAKE_SOURCE_DIR})
set_tests_properties(golden PROPERTIES LABELS "golden" TIMEOUT 600)
