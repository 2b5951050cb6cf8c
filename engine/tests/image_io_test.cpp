// Frame / light-group EXR writing and RGB image reading.
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>

#include <Imath/half.h>

#include <ImfInputFile.h>
#include <ImfStandardAttributes.h>

#include "relit/error.hpp"
#include "relit/image_io.hpp"
#include "test_util.hpp"

TEST(ImageIo, FloatLayersRoundTripExactlyAndHalfRounds) {
    relit::test::TempDir dir;
    std::vector<float> r = {0.1f, 2.5f, -1.0f, 1e-3f, 7.0f, 0.0f}, g(6, 0.25f), b(6, 3.0f);
    relit::write_exr(dir.file("f.exr"), 3, 2, {{"R", r.data()}, {"G", g.data()}, {"B", b.data()}}, false);
    const relit::RgbImage f = relit::read_exr_rgb(dir.file("f.exr"));
    ASSERT_EQ(f.width, 3);
    ASSERT_EQ(f.height, 2);
    for (int i = 0; i < 6; ++i) {
        EXPECT_EQ(f.rgb[size_t(3 * i)], r[size_t(i)]);
        EXPECT_EQ(f.rgb[size_t(3 * i + 1)], 0.25f);
        EXPECT_EQ(f.rgb[size_t(3 * i + 2)], 3.0f);
    }
    relit::write_exr(dir.file("h.exr"), 3, 2, {{"R", r.data()}, {"G", g.data()}, {"B", b.data()}, {"key.R", r.data()}}, true);
    const relit::RgbImage h = relit::read_exr_rgb(dir.file("h.exr"));
    EXPECT_EQ(h.rgb[0], float(half(0.1f)));
}

TEST(ImageIo, RefusesDuplicateChannelsAndBadFiles) {
    relit::test::TempDir dir;
    std::vector<float> v(4, 1.0f);
    try {
        relit::write_exr(dir.file("d.exr"), 2, 2, {{"R", v.data()}, {"R", v.data()}}, false);
        ADD_FAILURE();
    } catch (const relit::Error& e) {
        EXPECT_NE(std::string(e.what()).find("channel R given twice"), std::string::npos) << e.what();
    }
    EXPECT_FALSE(std::filesystem::exists(dir.file("d.exr")));
    std::ofstream(dir.file("x.exr")) << "nope";
    try {
        relit::read_exr_rgb(dir.file("x.exr"));
        ADD_FAILURE();
    } catch (const relit::Error& e) {
        EXPECT_NE(std::string(e.what()).find("not an OpenEXR file"), std::string::npos) << e.what();
    }
    relit::write_exr(dir.file("a.exr"), 2, 2, {{"A", v.data()}}, false);
    try {
        relit::read_exr_rgb(dir.file("a.exr"));
        ADD_FAILURE();
    } catch (const relit::Error& e) {
        EXPECT_NE(std::string(e.what()).find("no R, G, B"), std::string::npos) << e.what();
    }
}

// Images name their colour space: Rec. 709 primaries and a D65 white point (the working space),
// in the standard `chromaticities` attribute, exactly.
TEST(ImageIo, ImagesCarryTheWorkingSpaceChromaticities) {
    relit::test::TempDir dir;
    const std::vector<float> v(4, 0.5f);
    const std::string path = dir.file("c.exr");
    relit::write_exr(path, 2, 2, {{"R", v.data()}, {"G", v.data()}, {"B", v.data()}}, true);
    Imf::InputFile in(path.c_str());
    ASSERT_TRUE(Imf::hasChromaticities(in.header()));
    const Imf::Chromaticities& c = Imf::chromaticities(in.header());
    EXPECT_EQ(c.red, Imath::V2f(0.64f, 0.33f));
    EXPECT_EQ(c.green, Imath::V2f(0.30f, 0.60f));
    EXPECT_EQ(c.blue, Imath::V2f(0.15f, 0.06f));
    EXPECT_EQ(c.white, Imath::V2f(0.3127f, 0.3290f));
}

// A frame written with its camera carries OpenEXR's worldToCamera and worldToNDC, the cache
// header's matrices element for element (column-major m[col * 4 + row] = Imath x[col][row]).
TEST(ImageIo, FramesCarryTheirCameraMatrices) {
    relit::test::TempDir dir;
    const std::vector<float> v(4, 0.25f);
    relit::ExrCamera cam{};
    for (int k = 0; k < 16; ++k) {
        cam.world_to_camera[k] = float(k) + 0.5f;
        cam.world_to_ndc[k] = -float(k);
    }
    const std::string with = dir.file("with.exr"), without = dir.file("without.exr");
    relit::write_exr(with, 2, 2, {{"R", v.data()}}, false, &cam);
    relit::write_exr(without, 2, 2, {{"R", v.data()}}, false);
    Imf::InputFile in(with.c_str());
    ASSERT_TRUE(Imf::hasWorldToCamera(in.header()) && Imf::hasWorldToNDC(in.header()));
    for (int c = 0; c < 4; ++c)
        for (int r = 0; r < 4; ++r) {
            EXPECT_EQ(Imf::worldToCamera(in.header())[c][r], cam.world_to_camera[c * 4 + r]);
            EXPECT_EQ(Imf::worldToNDC(in.header())[c][r], cam.world_to_ndc[c * 4 + r]);
        }
    Imf::InputFile plain(without.c_str());
    EXPECT_FALSE(Imf::hasWorldToCamera(plain.header()));
}
