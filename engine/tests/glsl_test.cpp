// Run-time GLSL compilation (relit/glsl.hpp): valid SPIR-V out, and every refusal naming the
// file and line it is about.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "relit/error.hpp"
#include "relit/glsl.hpp"

using namespace relit;
using ::testing::HasSubstr;
using ::testing::Not;

namespace {

const char* kShader = R"(#version 450
#extension GL_GOOGLE_include_directive : require
#include "lib.glsl"
layout(local_size_x = 8, local_size_y = 8) in;
layout(std430, binding = 0) writeonly buffer Out { float v[]; };
void main() {
    v[gl_GlobalInvocationID.x] = twice(float(gl_GlobalInvocationID.x));
}
)";

GlslOptions lib(const std::string& text = "float twice(float x) { return 2.0 * x; }\n") {
    GlslOptions o;
    o.includes["lib.glsl"] = text;
    return o;
}

// The message compile_glsl refuses `text` with (Format errors only).
std::string refusal(const std::string& text, const GlslOptions& options) {
    try {
        compile_glsl({"lights/test.comp", text}, options);
    } catch (const Error& e) {
        EXPECT_EQ(e.kind(), ErrorKind::Format) << e.what();
        return e.what();
    }
    ADD_FAILURE() << "accepted";
    return "";
}

}  // namespace

TEST(Glsl, CompilesToValidSpirv) {
    const auto words = compile_glsl({"lights/test.comp", kShader}, lib());
    ASSERT_GT(words.size(), 5u);
    EXPECT_EQ(words[0], 0x07230203u);  // the SPIR-V magic number
    EXPECT_EQ(words[1], 0x00010500u);  // SPIR-V 1.5, what Vulkan 1.2 takes
}

TEST(Glsl, ASyntaxErrorNamesTheFileAndLine) {
    std::string bad = kShader;
    bad.replace(bad.find("float(gl_GlobalInvocationID.x)"), 5, "flaot");
    const std::string m = refusal(bad, lib());
    EXPECT_THAT(m, HasSubstr("lights/test.comp:7:")) << m;
    EXPECT_THAT(m, HasSubstr("flaot")) << m;
    EXPECT_THAT(m, Not(HasSubstr("ERROR:"))) << m;
    EXPECT_THAT(m, Not(HasSubstr("compilation errors"))) << m;
}

TEST(Glsl, AnErrorInAnIncludedFileNamesThatFile) {
    const std::string m = refusal(kShader, lib("float twice(float x) {\n    return 2.0 * y;\n}\n"));
    EXPECT_THAT(m, HasSubstr("lib.glsl:2:")) << m;
}

TEST(Glsl, OnlyTheGivenFilesCanBeIncluded) {
    const std::string m = refusal(kShader, GlslOptions{});
    EXPECT_THAT(m, HasSubstr("lights/test.comp:3:")) << m;
    EXPECT_THAT(m, HasSubstr("lib.glsl")) << m;
}

TEST(Glsl, AShaderWithoutMainIsRefusedByName) {
    const std::string m = refusal("#version 450\nlayout(local_size_x = 1) in;\nvoid other() {}\n", {});
    EXPECT_THAT(m, HasSubstr("lights/test.comp")) << m;
    EXPECT_THAT(m, HasSubstr("entry point")) << m;
}

TEST(Glsl, LoopsCountInTheNamedVariableOrTheCompileFails) {
    const char* looping = R"(#version 450
layout(local_size_x = 1) in;
layout(std430, binding = 0) buffer Out { float v[]; };
uint counted = 0u;
void main() {
    float x = 0.0;
    while (x >= 0.0) { x += 1.0; }
    v[0] = x + float(counted);
}
)";
    GlslOptions o;
    o.loop_counter = "counted";
    o.loop_limit = 100;
    const auto words = compile_glsl({"loop.comp", looping}, o);  // validated after the rewrite
    const auto plain = compile_glsl({"loop.comp", looping}, {});
    EXPECT_GT(words.size(), plain.size()) << "the loop header gained its count";
    o.loop_counter = "missing";
    try {
        compile_glsl({"loop.comp", looping}, o);
        ADD_FAILURE() << "accepted without the counter";
    } catch (const Error& e) {
        EXPECT_EQ(e.kind(), ErrorKind::Internal);
        EXPECT_THAT(std::string(e.what()), HasSubstr("missing")) << e.what();
    }
}
