// Bake benchmark: time and primary rays/s for the demo scene at the Lpics paper's 720x301
// and at 1920x1080, and fragment caches (v2) at 1, 4 and 16 spp next to flat ones (v1) of the
// same samples baked in the same run, and a textured glTF scene (16 PNG textures of 2048x2048)
// next to the same scene with its textures removed. Prints figures; never passes or fails on time.
#include <algorithm>
#include <chrono>
#include <filesystem>
#include <cstdio>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include <unistd.h>

#include <nlohmann/json.hpp>

#include "relit/bake.hpp"
#include "relit/cache.hpp"
#include "relit/scene.hpp"
#include "relit/texture.hpp"

namespace {

std::string cpu_name() {
    std::ifstream f("/proc/cpuinfo");
    for (std::string line; std::getline(f, line);)
        if (line.rfind("model name", 0) == 0) return line.substr(line.find(':') + 2);
    return "unknown CPU";
}

double median(std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
}

double seconds_since(std::chrono::steady_clock::time_point t0) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// A texture of 2048x2048 that does not compress to nothing: a checker of 64-texel squares, a
// gradient, and hash noise in the low bits (`seed` varies it per texture).
relit::Image8 bench_image(int seed, bool normal_map) {
    relit::Image8 img;
    img.width = img.height = 2048;
    img.rgba.resize(size_t(2048) * 2048 * 4);
    for (int y = 0; y < 2048; ++y)
        for (int x = 0; x < 2048; ++x) {
            uint32_t h = uint32_t(x) * 73856093u ^ uint32_t(y) * 19349663u ^ uint32_t(seed) * 83492791u;
            h ^= h >> 13;
            h *= 0x5bd1e995u;
            uint8_t* p = &img.rgba[(size_t(y) * 2048 + size_t(x)) * 4];
            const bool square = ((x >> 6) + (y >> 6) + seed) & 1;
            if (normal_map) {
                p[0] = uint8_t(128 + (square ? 20 : -20) + int(h & 7));
                p[1] = uint8_t(128 + int((h >> 3) & 7));
                p[2] = 240;
            } else {
                p[0] = uint8_t((square ? 180 : 60) + int(h & 15));
                p[1] = uint8_t((x >> 3) ^ seed);
                p[2] = uint8_t((y >> 3) + int((h >> 4) & 15));
            }
            p[3] = 255;
        }
    return img;
}

// Four UV spheres (128 x 64 segments) in a row, each with its own material of
// four 2048x2048 PNG textures (baseColor, metallicRoughness, normal, emissive): 16 textures.
// `textured` false writes the same scene with factors only. Returns the .gltf's path.
std::string write_textured_scene(const std::filesystem::path& dir, bool textured) {
    using json = nlohmann::json;
    std::vector<float> pos, nrm, uv;
    std::vector<uint32_t> idx;
    const int seg = 128, rings = 64;
    for (int r = 0; r <= rings; ++r)
        for (int s = 0; s <= seg; ++s) {
            const double th = M_PI * r / rings, ph = 2.0 * M_PI * s / seg;
            const float n[3] = {float(std::sin(th) * std::cos(ph)), float(std::cos(th)), float(std::sin(th) * std::sin(ph))};
            for (int k = 0; k < 3; ++k) {
                pos.push_back(n[k]);
                nrm.push_back(n[k]);
            }
            uv.push_back(float(s) / seg * 4.0f);  // the texture repeats 4 times around
            uv.push_back(float(r) / rings * 2.0f);
        }
    for (int r = 0; r < rings; ++r)
        for (int s = 0; s < seg; ++s) {
            const uint32_t a = uint32_t(r * (seg + 1) + s), b = a + uint32_t(seg + 1);
            for (uint32_t v : {a, a + 1, b, a + 1, b + 1, b}) idx.push_back(v);
        }
    std::vector<uint8_t> bin;
    auto append = [&](const void* p, size_t n) {
        const size_t at = bin.size();
        bin.insert(bin.end(), static_cast<const uint8_t*>(p), static_cast<const uint8_t*>(p) + n);
        return at;
    };
    const size_t vcount = pos.size() / 3;
    json doc = {{"asset", {{"version", "2.0"}}}, {"scene", 0}};
    const size_t o_pos = append(pos.data(), pos.size() * 4), o_nrm = append(nrm.data(), nrm.size() * 4);
    const size_t o_uv = append(uv.data(), uv.size() * 4), o_idx = append(idx.data(), idx.size() * 4);
    doc["bufferViews"] = {{{"buffer", 0}, {"byteOffset", o_pos}, {"byteLength", pos.size() * 4}},
                          {{"buffer", 0}, {"byteOffset", o_nrm}, {"byteLength", nrm.size() * 4}},
                          {{"buffer", 0}, {"byteOffset", o_uv}, {"byteLength", uv.size() * 4}},
                          {{"buffer", 0}, {"byteOffset", o_idx}, {"byteLength", idx.size() * 4}}};
    doc["accessors"] = {{{"bufferView", 0}, {"componentType", 5126}, {"count", vcount}, {"type", "VEC3"},
                         {"min", {-1, -1, -1}}, {"max", {1, 1, 1}}},
                        {{"bufferView", 1}, {"componentType", 5126}, {"count", vcount}, {"type", "VEC3"}},
                        {{"bufferView", 2}, {"componentType", 5126}, {"count", vcount}, {"type", "VEC2"}},
                        {{"bufferView", 3}, {"componentType", 5125}, {"count", idx.size()}, {"type", "SCALAR"}}};
    std::ofstream(dir / "spheres.bin", std::ios::binary).write(reinterpret_cast<const char*>(bin.data()), std::streamsize(bin.size()));
    doc["buffers"] = {{{"uri", "spheres.bin"}, {"byteLength", bin.size()}}};
    doc["images"] = json::array();
    doc["textures"] = json::array();
    doc["materials"] = json::array();
    doc["meshes"] = json::array();
    doc["nodes"] = json::array();
    json roots = json::array();
    for (int m = 0; m < 4; ++m) {
        json mat = {{"name", "sphere" + std::to_string(m)},
                    {"pbrMetallicRoughness", {{"baseColorFactor", {0.9, 0.8, 0.7, 1.0}}, {"metallicFactor", 0.5}}},
                    {"emissiveFactor", {0.2, 0.2, 0.2}}};
        if (textured) {
            auto add = [&](const char* kind, int k, bool normal_map) {
                const std::string name = "tex" + std::to_string(m) + "_" + kind + ".png";
                if (!std::filesystem::exists(dir / name)) {
                    const std::vector<uint8_t> png = relit::encode_png(bench_image(m * 4 + k, normal_map));
                    std::ofstream(dir / name, std::ios::binary).write(reinterpret_cast<const char*>(png.data()), std::streamsize(png.size()));
                }
                doc["images"].push_back({{"uri", name}});
                doc["textures"].push_back({{"source", doc["images"].size() - 1}});
                return json{{"index", doc["textures"].size() - 1}};
            };
            mat["pbrMetallicRoughness"]["baseColorTexture"] = add("base", 0, false);
            mat["pbrMetallicRoughness"]["metallicRoughnessTexture"] = add("mr", 1, false);
            mat["normalTexture"] = add("normal", 2, true);
            mat["emissiveTexture"] = add("emissive", 3, false);
        }
        doc["materials"].push_back(mat);
        const json prim = {{"attributes", {{"POSITION", 0}, {"NORMAL", 1}, {"TEXCOORD_0", 2}}}, {"indices", 3}, {"material", m}};
        doc["meshes"].push_back({{"primitives", json::array({prim})}});
        doc["nodes"].push_back({{"name", "sphere" + std::to_string(m)}, {"mesh", m}, {"translation", {-3.3 + 2.2 * m, 0.0, 0.0}}});
        roots.push_back(m);
    }
    doc["cameras"] = {{{"type", "perspective"}, {"perspective", {{"yfov", 0.45}, {"znear", 0.1}}}}};
    doc["nodes"].push_back({{"name", "cam"}, {"camera", 0}, {"translation", {0.0, 0.5, 9.0}}});
    roots.push_back(4);
    doc["scenes"] = {{{"nodes", roots}}};
    const auto path = dir / (textured ? "textured.gltf" : "untextured.gltf");
    std::ofstream(path) << doc.dump(1);
    return path.string();
}

}  // namespace

int main(int argc, char** argv) {
    // bench_bake [RUNS] [demo] [fragments] [textured]: RUNS per case (3), and which sections (all).
    const int repeats = argc > 1 ? std::max(1, std::atoi(argv[1])) : 3;
    auto section = [&](const char* name) {
        if (argc <= 2) return true;
        for (int i = 2; i < argc; ++i)
            if (std::string(argv[i]) == name) return true;
        return false;
    };
    std::printf("bench_bake: device %s, %u hardware threads, %d runs each (median, min-max)\n", cpu_name().c_str(),
                std::thread::hardware_concurrency(), repeats);
    relit::Scene scene;
    if (section("demo") || section("fragments")) {
        const auto t0 = std::chrono::steady_clock::now();
        scene = relit::make_demo_scene();
        std::printf("demo scene: %zu triangles, generated in %.3f s\n", scene.triangle_count(), seconds_since(t0));
    }

    struct Case {
        int w, h, spp, ao;
    };
    if (section("demo")) {
        for (const Case c : {Case{720, 301, 1, 0}, Case{720, 301, 1, 16}, Case{1920, 1080, 1, 0}, Case{1920, 1080, 1, 16}}) {
            std::vector<double> total, trace, bvh, mrays;
            for (int r = 0; r < repeats; ++r) {
                relit::BakeOptions o;
                o.width = c.w;
                o.height = c.h;
                o.spp = c.spp;
                o.ao_samples = c.ao;
                relit::BakeStats s;
                relit::bake(scene, o, &s);
                total.push_back(s.total_seconds);
                trace.push_back(s.trace_seconds);
                bvh.push_back(s.bvh_seconds);
                mrays.push_back(double(s.primary_rays) / s.trace_seconds / 1e6);
            }
            std::printf("%4dx%-4d spp %d ao %2d: bake %.3f s (%.3f-%.3f), BVH %.3f s, trace+shade %.3f s, "
                        "%.2f M primary rays/s (incl. shading%s)\n",
                        c.w, c.h, c.spp, c.ao, median(total), *std::min_element(total.begin(), total.end()),
                        *std::max_element(total.begin(), total.end()), median(bvh), median(trace), median(mrays),
                        c.ao ? " and AO" : "");
        }
    }

    // Fragment caches against flat ones of the same samples, baked alternately in this run.
    const auto dir = std::filesystem::temp_directory_path() / ("relit-bench-bake-" + std::to_string(::getpid()));
    std::filesystem::create_directories(dir);
    if (section("fragments")) {
        std::printf("fragments (720x301, ao 0; flat = the v1 cache of the same samples, same run):\n");
        for (const int spp : {1, 4, 16}) {
            std::vector<double> frag_s, flat_s;
            relit::Cache frag, flat;
            for (int r = 0; r < repeats; ++r)
                for (const bool is_flat : {r % 2 == 1, r % 2 == 0}) {  // alternating which goes first
                    relit::BakeOptions o;
                    o.width = 720;
                    o.height = 301;
                    o.spp = spp;
                    o.ao_samples = 0;
                    o.flat = is_flat;
                    relit::BakeStats st;
                    (is_flat ? flat : frag) = relit::bake(scene, o, &st);
                    (is_flat ? flat_s : frag_s).push_back(st.total_seconds);
                }
            const auto fp = dir / "frag.exr", lp = dir / "flat.exr";
            relit::write_cache(frag, fp.string());
            relit::write_cache(flat, lp.string());
            const relit::CacheProbe probe = relit::probe_cache(fp.string());
            size_t covered = 0;
            uint32_t most = 0;
            for (uint32_t c : frag.fragments.counts) {
                covered += c > 0;
                most = std::max(most, c);
            }
            std::printf("  spp %2d: %.3f fragments per covered pixel (max %u); bake %.3f s vs flat %.3f s (%.2fx); "
                        "file %.2f MB vs flat %.2f MB (%.2fx); host read %.1f MB; device: the flattened planes, as flat\n",
                        spp, double(frag.fragments.total()) / double(std::max<size_t>(covered, 1)), most, median(frag_s),
                        median(flat_s), median(frag_s) / median(flat_s), double(std::filesystem::file_size(fp)) / 1e6,
                        double(std::filesystem::file_size(lp)) / 1e6,
                        double(std::filesystem::file_size(fp)) / double(std::filesystem::file_size(lp)),
                        double(probe.read_bytes) / 1e6);
        }
    }

    if (section("textured")) {
        // The textured scene, loaded (decoding and mip-mapping 16 textures) and baked, next to the
        // same geometry with factors only, alternating which goes first.
        const auto t_write = std::chrono::steady_clock::now();
        const std::string textured = write_textured_scene(dir, true), plain = write_textured_scene(dir, false);
        std::printf("textured scene: 4 spheres of 16k triangles, 16 PNG textures of 2048x2048 (%.1f MB of PNG), written in %.1f s\n",
                    [&] {
                        double mb = 0;
                        for (const auto& e : std::filesystem::directory_iterator(dir))
                            if (e.path().extension() == ".png") mb += double(e.file_size()) / 1e6;
                        return mb;
                    }(),
                    seconds_since(t_write));
        std::vector<double> load_tex, load_plain;
        relit::Scene tex_scene, plain_scene;
        for (int r = 0; r < repeats; ++r) {
            auto t = std::chrono::steady_clock::now();
            tex_scene = relit::load_scene(textured);
            load_tex.push_back(seconds_since(t));
            t = std::chrono::steady_clock::now();
            plain_scene = relit::load_scene(plain);
            load_plain.push_back(seconds_since(t));
        }
        std::printf("  load: %.3f s with textures (decode + mip pyramids) vs %.3f s without\n", median(load_tex), median(load_plain));
        for (const Case c : {Case{720, 301, 1, 0}, Case{720, 301, 4, 0}, Case{1920, 1080, 1, 0}, Case{1920, 1080, 4, 0}}) {
            std::vector<double> with, without;
            for (int r = 0; r < repeats; ++r)
                for (const bool t : {r % 2 == 0, r % 2 == 1}) {
                    relit::BakeOptions o;
                    o.width = c.w;
                    o.height = c.h;
                    o.spp = c.spp;
                    o.ao_samples = c.ao;
                    relit::BakeStats st;
                    relit::bake(t ? tex_scene : plain_scene, o, &st);
                    (t ? with : without).push_back(st.total_seconds);
                }
            std::printf("  %4dx%-4d spp %d: bake %.3f s textured vs %.3f s factors only (%.2fx)\n", c.w, c.h, c.spp, median(with),
                        median(without), median(with) / median(without));
        }
    }
    std::filesystem::remove_all(dir);
    return 0;
}
