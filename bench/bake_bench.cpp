// Bake benchmark: time and primary rays/s for the demo scene at the Lpics paper's 720x301
// and at 1920x1080, and fragment caches (v2) at 1, 4 and 16 spp next to flat ones (v1) of the
// same samples baked in the same run. Prints figures; never passes or fails on time.
#include <algorithm>
#include <chrono>
#include <filesystem>
#include <cstdio>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include <unistd.h>

#include "relit/bake.hpp"
#include "relit/cache.hpp"
#include "relit/scene.hpp"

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

}  // namespace

int main(int argc, char** argv) {
    const int repeats = argc > 1 ? std::max(1, std::atoi(argv[1])) : 3;
    std::printf("bench_bake: device %s, %u hardware threads, %d runs each (median, min-max)\n", cpu_name().c_str(),
                std::thread::hardware_concurrency(), repeats);
    const auto t0 = std::chrono::steady_clock::now();
    const relit::Scene scene = relit::make_demo_scene();
    const double gen = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::printf("demo scene: %zu triangles, generated in %.3f s\n", scene.triangle_count(), gen);

    struct Case {
        int w, h, spp, ao;
    };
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

    // Fragment caches against flat ones of the same samples, baked alternately in this run.
    const auto dir = std::filesystem::temp_directory_path() / ("relit-bench-bake-" + std::to_string(::getpid()));
    std::filesystem::create_directories(dir);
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
    std::filesystem::remove_all(dir);
    return 0;
}
