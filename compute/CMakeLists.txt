# compute/: the GLSL kernels, compiled to SPIR-V for the relit-compute crate.
#
# Every kernels/**/*.comp becomes ${CMAKE_BINARY_DIR}/spirv/<same path>.spv (kernels/display.comp
# -> spirv/display.spv, kernels/tests/spec_scale.comp -> spirv/tests/spec_scale.spv). The target
# relit_spirv builds them all; compute/build.rs embeds them in the crate from RELIT_SPIRV_DIR,
# which this file exports to the parent scope. Whatever drives cargo must depend on relit_spirv
# and pass RELIT_SPIRV_DIR=${RELIT_SPIRV_DIR} in cargo's environment.

find_program(GLSLANG glslangValidator REQUIRED)

set(RELIT_KERNEL_DIR ${CMAKE_CURRENT_SOURCE_DIR}/kernels)
set(RELIT_SPIRV_DIR ${CMAKE_BINARY_DIR}/spirv)

# CONFIGURE_DEPENDS: adding or removing a kernel re-runs the configure step by itself.
file(GLOB_RECURSE RELIT_KERNEL_SOURCES CONFIGURE_DEPENDS ${RELIT_KERNEL_DIR}/*.comp)
file(GLOB_RECURSE RELIT_KERNEL_INCLUDES CONFIGURE_DEPENDS ${RELIT_KERNEL_DIR}/*.glsl)

find_program(SPIRV_VAL spirv-val REQUIRED)

set(RELIT_SPIRV_FILES)
foreach(source IN LISTS RELIT_KERNEL_SOURCES)
  file(RELATIVE_PATH rel ${RELIT_KERNEL_DIR} ${source})
  string(REGEX REPLACE "\\.comp$" ".spv" rel_spv ${rel})
  set(spv ${RELIT_SPIRV_DIR}/${rel_spv})
  set(depfile ${CMAKE_CURRENT_BINARY_DIR}/depfiles/${rel_spv}.d)
  get_filename_component(spv_dir ${spv} DIRECTORY)
  get_filename_component(depfile_dir ${depfile} DIRECTORY)
  # The depfile lives outside RELIT_SPIRV_DIR, which holds only what the crate embeds.
  # glslang's depfile lists every file the kernel #includes, so editing an included .glsl
  # recompiles exactly the kernels that use it. The .glsl files are also listed as plain
  # dependencies: a kernel is then recompiled even by generators without depfile support, and
  # a change to any shared header can never be missed (kernels compile in milliseconds).
  add_custom_command(
    OUTPUT ${spv}
    COMMAND ${CMAKE_COMMAND} -E make_directory ${spv_dir} ${depfile_dir}
    # glslang, then spirv-val, then publish: see compile_kernel.sh.
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/compile_kernel.sh ${GLSLANG} ${SPIRV_VAL} ${RELIT_KERNEL_DIR}
            ${depfile} ${spv} ${source}
    MAIN_DEPENDENCY ${source}
    DEPENDS ${RELIT_KERNEL_INCLUDES} ${CMAKE_CURRENT_SOURCE_DIR}/compile_kernel.sh
    DEPFILE ${depfile}
    COMMENT "glslang kernels/${rel}"
    VERBATIM)
  list(APPEND RELIT_SPIRV_FILES ${spv})
endforeach()

add_custom_target(relit_spirv ALL DEPENDS ${RELIT_SPIRV_FILES})

set(RELIT_SPIRV_DIR ${RELIT_SPIRV_DIR} PARENT_SCOPE)
set(RELIT_SPIRV_FILES ${RELIT_SPIRV_FILES} PARENT_SCOPE)
