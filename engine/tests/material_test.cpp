// Layer combination (Lpics' CombineLayerParameters): over and add, checked against numbers
// worked out by hand.
#include <gtest/gtest.h>

#include "relit/material.hpp"

using namespace relit;

namespace {

Layer constant_layer(const char* name, SurfaceParams p, float mask, LayerBlend blend = LayerBlend::Over) {
    return Layer{name, blend, [p](const ShadingPoint&) { return p; }, [mask](const ShadingPoint&) { return mask; }};
}

// Exact in binary floating point within a few ulps; 1e-6 leaves room for fused multiply-adds.
constexpr float kTol = 1e-6f;

}  // namespace

TEST(Layers, OverMatchesHandComputedValues) {
    SurfaceParams paint{{0.8f, 0.2f, 0.1f}, {0.04f, 0.04f, 0.04f}, 0.3f, {0.02f, 0.02f, 0.02f}, {0, 0, 0}};
    SurfaceParams rust{{0.1f, 0.5f, 0.9f}, {0.0f, 0.0f, 0.0f}, 0.9f, {0.0f, 0.0f, 0.0f}, {1, 0, 0}};
    Material m{"rusty", {constant_layer("paint", paint, 1.0f), constant_layer("rust", rust, 0.25f)}};
    const SurfaceParams p = combine_layers(m, ShadingPoint{});
    // Kd = 0.25 * rust + 0.75 * paint
    EXPECT_NEAR(p.Kd.r, 0.625f, kTol);  // 0.025 + 0.6
    EXPECT_NEAR(p.Kd.g, 0.275f, kTol);  // 0.125 + 0.15
    EXPECT_NEAR(p.Kd.b, 0.300f, kTol);  // 0.225 + 0.075
    EXPECT_NEAR(p.Ks.r, 0.030f, kTol);  // 0.75 * 0.04
    EXPECT_NEAR(p.rough, 0.450f, kTol); // 0.25 * 0.9 + 0.75 * 0.3
    EXPECT_NEAR(p.Kr.g, 0.015f, kTol);  // 0.75 * 0.02
    EXPECT_NEAR(p.Ke.r, 0.250f, kTol);  // 0.25 * 1
}

TEST(Layers, BottomLayerGoesOverBlack) {
    SurfaceParams base{{1.0f, 1.0f, 1.0f}, {0.5f, 0.5f, 0.5f}, 0.2f, {}, {}};
    Material m{"half", {constant_layer("base", base, 0.5f)}};
    const SurfaceParams p = combine_layers(m, ShadingPoint{});
    EXPECT_NEAR(p.Kd.g, 0.5f, kTol);
    EXPECT_NEAR(p.Ks.g, 0.25f, kTol);
    EXPECT_NEAR(p.rough, 0.6f, kTol);  // 0.5 * 0.2 + 0.5 * 1 (black's roughness is 1)
}

TEST(Layers, ThreeLayersFoldBottomUp) {
    SurfaceParams a{{1, 0, 0}, {}, 1.0f, {}, {}}, b{{0, 1, 0}, {}, 1.0f, {}, {}}, c{{0, 0, 1}, {}, 1.0f, {}, {}};
    Material m{"abc", {constant_layer("a", a, 1.0f), constant_layer("b", b, 0.5f), constant_layer("c", c, 0.5f)}};
    const SurfaceParams p = combine_layers(m, ShadingPoint{});
    // ((a over) b at 0.5) = (0.5, 0.5, 0); then c at 0.5 = (0.25, 0.25, 0.5)
    EXPECT_NEAR(p.Kd.r, 0.25f, kTol);
    EXPECT_NEAR(p.Kd.g, 0.25f, kTol);
    EXPECT_NEAR(p.Kd.b, 0.5f, kTol);
}

TEST(Layers, AddLayerSumsColoursAndWeightsRoughnessBySpecular) {
    SurfaceParams matte{{0.5f, 0.5f, 0.5f}, {0.1f, 0.1f, 0.1f}, 0.8f, {}, {}};
    SurfaceParams coat{{0, 0, 0}, {0.3f, 0.3f, 0.3f}, 0.1f, {0.2f, 0.2f, 0.2f}, {}};
    Material m{"coated", {constant_layer("matte", matte, 1.0f), constant_layer("coat", coat, 0.5f, LayerBlend::Add)}};
    const SurfaceParams p = combine_layers(m, ShadingPoint{});
    EXPECT_NEAR(p.Kd.r, 0.5f, kTol);    // coat adds no diffuse
    EXPECT_NEAR(p.Ks.r, 0.25f, kTol);   // 0.1 + 0.5 * 0.3
    EXPECT_NEAR(p.Kr.b, 0.1f, kTol);    // 0 + 0.5 * 0.2
    // (0.1 * 0.8 + 0.15 * 0.1) / (0.1 + 0.15) = 0.095 / 0.25
    EXPECT_NEAR(p.rough, 0.38f, 1e-5f);  // luminance weights sum to 1 only to ~1e-7 per channel
}

TEST(Layers, ZeroMaskSkipsThePattern) {
    int calls = 0;
    Layer never{"never", LayerBlend::Over,
                [&calls](const ShadingPoint&) {
                    ++calls;
                    return SurfaceParams{};
                },
                [](const ShadingPoint&) { return 0.0f; }};
    Material m{"m", {constant_layer("base", SurfaceParams{{0.3f, 0.3f, 0.3f}, {}, 1.0f, {}, {}}, 1.0f), never}};
    EXPECT_NEAR(combine_layers(m, ShadingPoint{}).Kd.r, 0.3f, kTol);
    EXPECT_EQ(calls, 0);
}
